"""PyBullet simulation of the Crazyflie: vehicle model, firmware-like controller and commander."""
