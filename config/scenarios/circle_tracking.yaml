# Paper 4.1(b): one vessel tracks a circle of 20 m radius at 1 m/s.
name: circle_tracking
description: One vessel starts inside the circle and tracks it (paper 4.1, Figure 5b).
setting: default
duration_s: 200
seed: 0
formation:
  shapes:
    single: [[0, 0]]
vessels:
  count: 1
  start:
    poses: [[-5, 0, 0]]
path:
  type: circle
  centre: [0, 0]
  radius_m: 20
  direction: clockwise
  start_bearing_deg: 180       # start due south of the centre, heading west... (clockwise)
