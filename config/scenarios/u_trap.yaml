# A U of obstacles opening away from the goal, in the straight path: a local DWA alone
# oscillates in its pocket; the global route leads around it.
name: u_trap
description: Three vessels head for (80, 0) through a U-shaped trap that opens toward them.
setting: default
duration_s: 240
seed: 0
formation:
  shapes:
    triangle: [[5, 0], [0, 5], [0, -5]]
  shape: triangle
vessels:
  count: 3
  start:
    poses: [[5, 0, 0], [0, 5, 0], [0, -5, 0]]
path:
  type: goal
  start: [0, 0]
  heading_deg: 0
  goal: [80, 0]
obstacles:
  # the bottom of the U, across the track at x = 40
  - {x_m: 40, y_m: -12, radius_m: 3}
  - {x_m: 40, y_m: -6, radius_m: 3}
  - {x_m: 40, y_m: 0, radius_m: 3}
  - {x_m: 40, y_m: 6, radius_m: 3}
  - {x_m: 40, y_m: 12, radius_m: 3}
  # the arms, reaching back toward the start
  - {x_m: 34, y_m: 15, radius_m: 3}
  - {x_m: 28, y_m: 15, radius_m: 3}
  - {x_m: 22, y_m: 15, radius_m: 3}
  - {x_m: 34, y_m: -15, radius_m: 3}
  - {x_m: 28, y_m: -15, radius_m: 3}
  - {x_m: 22, y_m: -15, radius_m: 3}
