# The flight profile for the loopback stand-ins of `python -m sim.sitl`: the same keys as
# configs/flight.yaml, pointed at 127.0.0.1. sim.sitl reads this file too and serves what it
# names (the radio port, the mocap command port and rigid body, the camera port and size).
version: 1
radio:
  uri: udp://127.0.0.1:19850       # cflib's UDP link: one CRTP packet per datagram
mocap:
  system: optitrack                # NatNet 3.0, as libmotioncapture 1.1 speaks it
  host: 127.0.0.1
  port_command: 1510               # data frames go to port 1511
  rigid_body: cf1
camera:
  source: tcp://127.0.0.1:5000     # the AI-deck's CPX over TCP (its Wi-Fi port)
  width_px: 324
  height_px: 324
  horizontal_fov_deg: 90.0
