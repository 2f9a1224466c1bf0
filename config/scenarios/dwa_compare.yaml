# Paper 4.5: one vessel, the same start, goal and obstacles for the original (eq. 20) and the
# improved (eq. 21) evaluation function.  `usv-gs simulate` reports both side by side, and over
# random obstacle fields with --seeds A-B (default 0-19).
name: dwa_compare
description: One vessel from (0, 0) to (50, 50) through six circles, original vs improved DWA evaluation (paper 4.5).
setting: default
duration_s: 200
seed: 0
formation:
  shapes:
    single: [[0, 0]]
vessels:
  count: 1
  start:
    poses: [[0, 0, 45]]
path:
  type: goal
  start: [0, 0]
  heading_deg: 45
  goal: [50, 50]
obstacles:
  - {x_m: 12, y_m: 10, radius_m: 2.0}
  - {x_m: 20, y_m: 22, radius_m: 3.0}
  - {x_m: 30, y_m: 26, radius_m: 2.0}
  - {x_m: 26, y_m: 38, radius_m: 2.5}
  - {x_m: 38, y_m: 40, radius_m: 2.0}
  - {x_m: 42, y_m: 30, radius_m: 1.5}
compare:
  use_route: false          # the paper's comparison: the bare DWA, no global route
  field_count: 15
  radius_min_m: 1.0
  radius_max_m: 3.0
