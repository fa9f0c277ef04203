# Crazyflie 2.1 (brushed motors) for the PyBullet simulation; loaded by sim.vehicle_params.
# Sources: REFERENCE section 6; "drone-models" = utiasDSL/drone-models, identified model cf2x_L250
# (data/params.toml, data/cf2x_L250.xml); "gym-pybullet-drones" = its cf2x.urdf; "firmware" =
# bitcraze crazyflie-firmware (power_distribution_quadrotor.c, controller_mellinger.c).
version: 1
# The numbers below are REFERENCE section 6's; the drone-models params.toml read here (a later
# revision) differs in places, noted per line.
mass_kg: 0.0319  # drone-models cf2x_L250 identified mass (params.toml now: 0.033)
# drone-models places the motors at (+-0.0325, +-0.0325) m (cf2x_L250.xml, L = 0.03253), so the
# centre-to-motor distance is 0.03253 * sqrt(2) = 0.046 m, the firmware's armLength of the CF2.
arm_length_m: 0.046
inertia_kgm2: [16.8e-6, 16.8e-6, 29.8e-6]  # drone-models cf2x_L250 J diagonal
max_thrust_per_motor_n: 0.12  # drone-models cf2x_L250 limit, T/W ~1.5 (params.toml: 0.1125)
# drone-models identified first-order spin-up time constant (params.toml: 0.138 s for cf2x_P250;
# its cf2x_L250 entry, 0.03 s, is marked there as a placeholder).
motor_time_constant_s: 0.14
torque_per_thrust_m: 0.025127  # km/kf = 7.94e-12 / 3.16e-10, gym-pybullet-drones cf2x.urdf
drag_coeffs_n_per_mps: [-0.0147, -0.0147, -0.0128]  # drone-models cf2x_L250 linear drag
# Collision cylinder (our choice from the geometry): radius = arm 0.046 m + propeller radius
# 0.0235 m (drone-models prop_radius 23.55e-3), rounded up; height = the 2 x 0.02 m box of
# drone-models cf2x_L250.xml.
body_radius_m: 0.07
body_height_m: 0.04
gains:
  # All gains are our choice (SI, mass/inertia-normalised; the firmware's Mellinger gains are in
  # PWM units and do not transfer), tuned on a linear model (double integrator behind the
  # attitude loop behind the compensated motor lag) and checked in tests/unit/test_controller.py.
  # Position loop (integral off): dominant poles -3.4 +- 2.8j (|p| 4.4 rad/s, zeta 0.77), -3.9;
  # a 1 m step settles to 5 % in ~1.8 s without overshoot.
  position_kp_per_s2: [5.0, 5.0, 5.0]
  position_kd_per_s: [3.5, 3.5, 3.5]
  # A slow trim (pole near -ki/kp = -0.2 1/s) for mass or thrust errors; it cannot remove a
  # bias larger than ki * limit (0.3 m/s^2 horizontally, 0.4 m/s^2 vertically).
  position_ki_per_s3: [1.0, 1.0, 1.0]
  position_integral_limit_m_s: [0.3, 0.3, 0.4]
  position_integral_band_m: 0.1
  # Attitude loop with the 0.02 s compensated motor lag below: roll/pitch poles
  # -13.3 +- 10.1j (|p| 16.7 rad/s, zeta 0.80) and -23.4 (a PD loop on the raw 0.14 s motors
  # would need kR < kw / 0.14 and could not get past ~2.4 rad/s well damped). Yaw is softer, its
  # reaction torque being small: poles -3.2 +- 3.6j (zeta 0.66) and -43.7.
  attitude_kr_per_s2: [130.0, 130.0, 20.0]
  attitude_kw_per_s: [18.0, 18.0, 6.0]
  # The controller's motor-lag compensation makes the 0.14 s motors respond like 0.02 s ones
  # while they do not saturate (see sim/controller.py); a faster target saturates them more.
  compensated_motor_time_constant_s: 0.02
