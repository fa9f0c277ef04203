"""Perception: the learned waypoint network (torch only here)."""
