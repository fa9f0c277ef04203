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
  # The stand-in renders at the network's own size, so a rehearsal flies the network on the
  # images it was trained on. 324 x 324 rehearses the AI-deck's full frame: the network's
  # view then area-downsamples it, and the shipped model flies worse on the softer image.
  width_px: 128
  height_px: 128
  horizontal_fov_deg: 90.0
  sensor: color                    # the stand-in's raw frames are a Bayer mosaic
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
