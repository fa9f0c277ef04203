# A mocap lab for the loopback stand-ins (sim.sitl's default scene): a 6 m x 5 m room with
# 2.6 m walls, furniture along the walls, a pillar and a coat rack; the vehicle starts at the
# origin and the way to (2, 1, 1), the flight of the README, is open.
version: 1
name: lab
floor:
  color_rgba: [0.55, 0.5, 0.45, 1.0]
  texture: procedural:wood:3
walls:
  - {start_xy_m: [-1.5, -2.0], end_xy_m: [4.5, -2.0], height_m: 2.6, color_rgba: [0.85, 0.85, 0.8, 1.0]}
  - {start_xy_m: [4.5, -2.0], end_xy_m: [4.5, 3.0], height_m: 2.6, color_rgba: [0.75, 0.8, 0.85, 1.0]}
  - {start_xy_m: [4.5, 3.0], end_xy_m: [-1.5, 3.0], height_m: 2.6, color_rgba: [0.85, 0.85, 0.8, 1.0]}
  - {start_xy_m: [-1.5, 3.0], end_xy_m: [-1.5, -2.0], height_m: 2.6, color_rgba: [0.8, 0.75, 0.7, 1.0]}
boxes:
  - {center_m: [-0.8, 1.9, 0.4], size_m: [0.8, 0.6, 0.8], color_rgba: [0.75, 0.35, 0.2, 1.0]}
  - {center_m: [2.8, -1.4, 0.5], size_m: [0.6, 0.6, 1.0], color_rgba: [0.25, 0.5, 0.8, 1.0]}
  - {center_m: [1.0, 2.6, 0.6], size_m: [1.2, 0.4, 1.2], color_rgba: [0.3, 0.65, 0.35, 1.0]}
tables:
  - {center_xy_m: [3.4, 1.9], size_m: [1.4, 0.8, 0.75], color_rgba: [0.55, 0.4, 0.25, 1.0]}
pillars:
  - {center_xy_m: [1.0, -0.9], radius_m: 0.2, height_m: 2.6, color_rgba: [0.8, 0.8, 0.78, 1.0]}
poles:
  - {base_xy_m: [3.1, 0.1], height_m: 1.8, arm_count: 4, color_rgba: [0.2, 0.2, 0.2, 1.0]}
rooms:
  - {name: lab, min_xy_m: [-1.45, -1.95], max_xy_m: [4.45, 2.95]}
