# COLREGs for the formation as one vessel (planner/colregs.py): the three-vessel
# arrowhead heads north to (150, 0) and meets one boat (a moving circle at constant velocity,
# which never gives way).  Compliance is judged from the --record CSV by analysis/encounter_judge.py (tests/lockstep/test_colregs_record.py).
name: colregs_crossing_port
description: "Rule 17: a boat crosses from port on a collision course and does not give way; the fleet stands on, then acts (to starboard) when the boat has not."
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
  # 55 m ahead, 40 m to port, eastward at 1 m/s: on the track when the fleet is
  - {x_m: 55, y_m: -40, radius_m: 2.0, vx_m_s: 0.0, vy_m_s: 1.0}
