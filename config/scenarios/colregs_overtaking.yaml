# COLREGs for the formation as one vessel (planner/colregs.py): the three-vessel
# arrowhead heads north to (150, 0) and meets one boat (a moving circle at constant velocity,
# which never gives way).  Compliance is judged from the --record CSV by analysis/encounter_judge.py (tests/lockstep/test_colregs_record.py).
name: colregs_overtaking
description: "Rule 13: the fleet comes up on a slower boat ahead on the same course and keeps clear of it."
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
  # 30 m ahead on the track, northward at 0.5 m/s (the fleet cruises at up to 1.5 m/s)
  - {x_m: 30, y_m: 1, radius_m: 2.0, vx_m_s: 0.5, vy_m_s: 0.0}
