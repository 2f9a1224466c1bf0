# 15+ obstacles of mixed size between start and goal; four vessels (a square, slots 5 m out).
name: obstacle_field
description: Four vessels in a square cross a field of 16 obstacles of mixed size to (90, 60).
setting: default
duration_s: 240
seed: 0
formation:
  shapes:
    square: [[5, 0], [0, 5], [-5, 0], [0, -5]]
  shape: square
vessels:
  count: 4
  start:
    # the square about (0, 0), heading north
    poses: [[5, 0, 0], [0, 5, 0], [-5, 0, 0], [0, -5, 0]]
path:
  type: goal
  start: [0, 0]
  heading_deg: 0
  goal: [90, 60]
obstacles:
  - {x_m: 25, y_m: 5, radius_m: 2.0}
  - {x_m: 30, y_m: 28, radius_m: 3.0}
  - {x_m: 18, y_m: 40, radius_m: 1.5}
  - {x_m: 42, y_m: 12, radius_m: 2.5}
  - {x_m: 48, y_m: 45, radius_m: 4.0}
  - {x_m: 55, y_m: -10, radius_m: 1.0}
  - {x_m: 60, y_m: 25, radius_m: 2.0}
  - {x_m: 38, y_m: 62, radius_m: 3.0}
  - {x_m: 70, y_m: 5, radius_m: 3.5}
  - {x_m: 72, y_m: 40, radius_m: 1.5}
  - {x_m: 65, y_m: 70, radius_m: 2.0}
  - {x_m: 82, y_m: 22, radius_m: 2.5}
  - {x_m: 10, y_m: 25, radius_m: 1.0}
  - {x_m: 85, y_m: 80, radius_m: 3.0}
  - {x_m: 95, y_m: 40, radius_m: 2.0}
  - {x_m: 20, y_m: -20, radius_m: 2.5}
