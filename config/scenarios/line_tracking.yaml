# Paper 4.1(a): one vessel tracks a straight line (its slot is the reference point itself).
name: line_tracking
description: One vessel starts off the line, heading across it, and tracks it (paper 4.1, Figure 5a).
setting: default
duration_s: 150
seed: 0
formation:
  shapes:
    single: [[0, 0]]
vessels:
  count: 1
  start:
    poses: [[-5, 8, 90]]        # x_m, y_m, yaw_deg: 8 m east of the line, heading east (away)
path:
  type: line
  start: [0, 0]
  heading_deg: 45
