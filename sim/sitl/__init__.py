"""Sim-in-the-loop: a simulated Crazyflie, OptiTrack and AI-deck over their real protocols."""
