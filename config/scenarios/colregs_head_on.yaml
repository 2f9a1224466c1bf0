# COLREGs for the formation as one vessel (planner/colregs.py): the three-vessel
# arrowhead heads north to (150, 0) and meets one boat (a moving circle at constant velocity,
# which never gives way).  Compliance is judged from the --record CSV by analysis/encounter_judge.py (tests/lockstep/test_colregs_record.py).
name: colregs_head_on
description: "Rule 14: a boat comes head-on (nearly reciprocal course, slightly to starboard of the track); the fleet alters to starboard and passes port to port."
setting: default
duration_s: 200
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
  goal: [150, 0]
obstacles:
  # 110 m ahead, 1.5 m to starboard, southward at 1 m/s: a reciprocal course
  - {x_m: 110, y_m: 1.5, radius_m: 2.0, vx_m_s: -1.0, vy_m_s: 0.0}
