# The hardware flight profile of `python -m flight.fly`: edit it for your lab.
# See README "Flying a real Crazyflie". configs/sitl.yaml is the same profile pointed at
# the loopback stand-ins of `python -m sim.sitl`.
version: 1
radio:
  uri: radio://0/80/2M/E7E7E7E7E7  # cfclient's scan shows yours
  connect_timeout_s: 4.0           # an answer (and the TOCs, cached after the first) in this
  connect_attempts: 1
mocap:
  system: optitrack
  host: 192.168.1.100              # the Motive PC (an IPv4 address, not a name)
  port_command: 1510
  rigid_body: cf1                  # created in Motive with the Crazyflie facing +x, Up axis Z
camera:
  source: tcp://192.168.4.1:5000   # the AI-deck's access point; or 0 for a UVC receiver
  width_px: 324                    # the Wi-Fi image streamer's frame
  height_px: 244
  horizontal_fov_deg: 82.4         # the nominal lens (docs/aideck-camera.md): 2 atan(162 / fx)
  distortion: [-0.0856, 0.0, 0.0, 0.0, 0.0]  # and k1..k3; replace both by your calibration
  sensor: mono                     # the AI-deck 1.1's HM01B0-MNA; color for the Bayer module
  offset_m: [0.03, 0.0, 0.0]       # lens in the body frame
  pitch_deg: 0.0
geofence:                          # the volume the drone may use, well inside the nets
  min_m: [-1.5, -1.5, 0.0]         # a box; or polygon_m: [[x, y], ...] (the corners in
  max_m: [2.5, 2.0, 2.0]           # order) with floor_m and ceiling_m for other rooms
  margin_m: 0.2                    # waypoints stay this far inside its walls
vehicle:
  controller: mellinger
  firmware_params:                 # written at every connect: the vehicle's mass with its decks
    ctrlMel.mass: 0.0374           # (kg) for the Mellinger, and the PID's hover thrust in the
    posCtlPid.thrustBase: 50000    # motors' 16-bit scale (mass * 9.81 / 4 / (0.12 N / 65535))
  trajectory: upload               # plans to the high-level commander: a lost link lands it (docs/link-loss.md)
  takeoff_height_m: 1.0
  takeoff_duration_s: 2.5
perception:
  endpoint: spawn
  timeout_s: 0.5
preflight:
  battery_min_v: 3.8
  mocap_min_rate_hz: 90.0
  estimate_agreement_m: 0.05
  max_tilt_deg: 10.0
  min_link_quality: 0.9
failsafe:                          # action: warn, hold (land_after_s: then land) or land
  geofence: {action: land, lookahead_s: 0.5}         # predicted outside the fence
  mocap_lost: {action: land, after_s: 0.3, jump_m: 0.25}  # lands on the onboard estimate
  camera_stalled: {action: hold, after_s: 0.5, land_after_s: 2.0}
  perception: {action: hold, after_s: 1.0, land_after_s: 3.0}  # late, failed or NaN
  battery_low: {action: land, after_s: 1.0, below_v: 3.2}
  link_lost: {action: land, after_s: 0.3}  # the firmware's watchdogs act; then this
