# A 6 m x 6 m lab room with 2.7 m walls (no ceiling), a few boxes on the floor.
version: 1
name: room
walls:
  - {start_xy_m: [-1.55, -2.55], end_xy_m: [4.55, -2.55], height_m: 2.7}
  - {start_xy_m: [4.55, -2.55], end_xy_m: [4.55, 3.55], height_m: 2.7}
  - {start_xy_m: [4.55, 3.55], end_xy_m: [-1.55, 3.55], height_m: 2.7}
  - {start_xy_m: [-1.55, 3.55], end_xy_m: [-1.55, -2.55], height_m: 2.7}
boxes:
  - center_m: [1.2, 0.0, 0.5]
    size_m: [0.4, 0.6, 1.0]
    color_rgba: [0.8, 0.35, 0.2, 1.0]
  - center_m: [2.0, 2.2, 0.4]
    size_m: [0.8, 0.5, 0.8]
    color_rgba: [0.2, 0.5, 0.8, 1.0]
  - center_m: [3.4, -1.0, 0.75]
    size_m: [0.5, 0.5, 1.5]
    color_rgba: [0.3, 0.7, 0.3, 1.0]
  - center_m: [0.0, -1.8, 0.3]
    size_m: [1.0, 0.4, 0.6]
    color_rgba: [0.7, 0.7, 0.2, 1.0]
rooms:
  - {name: lab, min_xy_m: [-1.5, -2.5], max_xy_m: [4.5, 3.5]}
