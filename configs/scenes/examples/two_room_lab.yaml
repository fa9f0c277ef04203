# A lab brought in as one URDF (configs/scenes/README.md, "Bringing a lab in"): no walls
# or rooms here; the flyable box, the ceiling and the free space come from the geometry.
version: 1
name: two_room_lab
floor:
  visible: false                 # the URDF has its own floor: hide the ground plane under it
assets:
  - path: two_room_lab.urdf
    position_m: [0.0, 0.0, 0.0]
