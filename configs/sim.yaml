# The simulated-flight profile used by `python -m sim.fly` (and its defaults).
version: 1
vehicle: cf21            # configs/vehicles/cf21.yaml
physics_hz: 500.0        # the firmware's attitude-loop rate (it must divide the 1 kHz stabilizer loop)
controller: mellinger    # the onboard controller flight.fly selects (docs/firmware-controllers.md)
direct_max_step_m: 1.0
camera:
  width_px: 128          # the shipped network's input (the paper's encoder takes 256)
  height_px: 128
  horizontal_fov_deg: 90.0
  offset_m: [0.02, 0.0, 0.015]
  pitch_deg: 0.0
  near_m: 0.02
  far_m: 30.0
camera_model: ideal      # or aideck-mono / aideck-color: the deck's frame as flight.fly sees it (sim/aideck_sensor.py)
navigation:
  setpoint_rate_hz: 100.0
  replan_period_s: 1.0   # the horizon H between decisions
  goal_tolerance_m: 0.3  # the paper's success radius
  timeout_s: 30.0
  after_arrival: hover
  hover_after_s: 1.0
  landing_speed_mps: 0.2 # mean descent speed of every landing
  segment_end: rest      # rest (safe stop at every waypoint) or free
  limits:
    max_speed_mps: 1.0
    max_accel_mps2: 2.0
    max_yaw_rate_radps: 1.5
    min_duration_s: 0.5
  view_cone:
    horizontal_fov_deg: 88.0
    vertical_fov_deg: 88.0
    min_range_m: 0.3
    max_range_m: 1.5
    camera_pitch_deg: 0.0
    turn_threshold_deg: 90.0
trajectory: stream       # as the data and reports were made; upload: as flight.fly flies (sim.fly --trajectory)
geofence_margin_m: 0.1   # a scene without its own geofence is fenced this far inside its walls
failsafe:                # the in-flight monitor (flight/failsafe.py), as on hardware
  geofence: {action: land, lookahead_s: 0.5}
  mocap_lost: {action: land, after_s: 0.3, jump_m: 0.25}
  camera_stalled: {action: hold, after_s: 0.5, land_after_s: 2.0}
  perception: {action: hold, after_s: 1.0, land_after_s: 3.0}
  battery_low: {action: land, after_s: 1.0, below_v: 3.2}
  link_lost: {action: land, after_s: 0.3}
expert:                  # the privileged expert (planning/expert.py); REFERENCE section 1
  obstacle_weight: 1.0   # l1
  progress_weight: 1.0   # l2
  heading_weight: 0.2    # l3
  cutoff_m: 0.4          # d_cutoff
  min_clearance_m: 0.15
  preferred_clearance_m: 0.3   # a wider berth where it costs little progress (null: off)
  lookahead_m: [0.5, 0.9, 1.3]
  samples_per_anchor: 48
  sample_spread_m: 0.25
  trajectory_samples: 16
  max_path_slope_deg: null     # 44: follow paths no steeper than the view cone (planning/slope_paths.py)
  field_coarsening: 2          # goal fields marched on a 0.1 m grid (1: the 0.05 m planning grid)
  path_method: descent         # the path ahead down the goal field (astar: searched on the planning grid)
