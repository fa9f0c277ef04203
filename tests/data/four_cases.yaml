# A small two-room scene with one of each episode category's obstacles:
# a bench to fly over, a duct to fly under, a partition to fly around, a doorway.
version: 1
name: four_cases
ceiling: {height_m: 2.4}
walls:
  - {start_xy_m: [0.0, 0.0], end_xy_m: [7.0, 0.0], height_m: 2.4, thickness_m: 0.1}
  - {start_xy_m: [0.0, 4.0], end_xy_m: [7.0, 4.0], height_m: 2.4, thickness_m: 0.1}
  - {start_xy_m: [0.0, 0.0], end_xy_m: [0.0, 4.0], height_m: 2.4, thickness_m: 0.1}
  - {start_xy_m: [7.0, 0.0], end_xy_m: [7.0, 4.0], height_m: 2.4, thickness_m: 0.1}
  - start_xy_m: [3.5, 0.0]
    end_xy_m: [3.5, 4.0]
    height_m: 2.4
    thickness_m: 0.1
    doorways: [{offset_m: 0.6, width_m: 1.1, height_m: 2.1}]
  # the partition to fly around, in the right room
  - {start_xy_m: [5.2, 4.0], end_xy_m: [5.2, 1.5], height_m: 2.4, thickness_m: 0.1}
boxes:
  # a bench across the left room
  - {center_m: [1.75, 2.6, 0.35], size_m: [1.9, 0.6, 0.7], color_rgba: [0.6, 0.4, 0.2, 1.0]}
  # a duct hanging across the right room, below the ceiling
  - {center_m: [6.1, 1.6, 2.1], size_m: [1.7, 0.4, 0.6], color_rgba: [0.5, 0.5, 0.5, 1.0]}
rooms:
  - {name: left, min_xy_m: [0.05, 0.05], max_xy_m: [3.45, 3.95]}
  - {name: right, min_xy_m: [3.55, 0.05], max_xy_m: [6.95, 3.95]}
