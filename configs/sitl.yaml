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
  # The stand-in streams the AI-deck's own frames (sim.sitl --camera-model aideck): the
  # monochrome sensor's whole array binned 2 x 2 (the Himax HALF format, 162 x 162, what
  # NanoCockpit streams by default) through the nominal lens, as greyscale JPEG. flight.fly
  # undistorts and reprojects it to the network's view as it does a real deck's frame
  # (docs/aideck-camera.md, "Which frame to stream").
  width_px: 162
  height_px: 162
  horizontal_fov_deg: 82.4         # the nominal lens: 2 atan(162 / fx) on the whole array
  distortion: [-0.0856, 0.0, 0.0, 0.0, 0.0]
  sensor: mono
geofence:                          # the lab scene (sim.sitl's default), 0.1 m inside its walls
  min_m: [-1.35, -1.85, 0.0]         # and ceiling, as in-process flights in it are fenced
  max_m: [4.35, 2.85, 2.5]
  margin_m: 0.1
vehicle:
  controller: mellinger
  firmware_params:                 # written at every connect: the vehicle's mass with its decks
    ctrlMel.mass: 0.0374           # (kg) for the Mellinger, and the PID's hover thrust in the
    posCtlPid.thrustBase: 50000    # motors' 16-bit scale (mass * 9.81 / 4 / (0.12 N / 65535))
  trajectory: upload               # plans to the high-level commander: a lost link lands it (docs/link-loss.md)
  takeoff_height_m: 1.0
perception:
  endpoint: spawn                  # a worker process on this machine
  timeout_s: 0.5
