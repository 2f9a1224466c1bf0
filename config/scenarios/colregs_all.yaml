# The four encounters of the rules of the road in one mission (planner/colregs.py):
# the three-vessel arrowhead heads north to (400, 20) and meets, in turn, a boat head-on
# (rule 14), one crossing from starboard (rule 15, give way), one crossing from port
# (rule 17, stand on) and a slower boat ahead (rule 13, overtaking).  The boats keep their
# course and speed (none gives way).  Compliance is judged from the --record CSV by
# analysis/encounter_judge.py (tests/lockstep/test_colregs_record.py).
name: colregs_all
description: "Head-on, crossing from starboard, crossing from port and overtaking in one mission (COLREGs 13-17)."
setting: default
duration_s: 320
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
  goal: [400, 20]
obstacles:
  # head-on: 110 m ahead, 2 m to port, southward at 1 m/s
  - {x_m: 110, y_m: -2, radius_m: 2.0, vx_m_s: -1.0, vy_m_s: 0.0}
  # from starboard: westward at 1 m/s, on the track at x = 140 m when the fleet is (t ~ 100 s)
  - {x_m: 140, y_m: 108, radius_m: 2.0, vx_m_s: 0.0, vy_m_s: -1.0}
  # from port: eastward at 1 m/s, where the fleet is at t ~ 160 s (231, 24) after the first two
  - {x_m: 231, y_m: -136, radius_m: 2.0, vx_m_s: 0.0, vy_m_s: 1.0}
  # ahead on the fleet's track, northward at 0.5 m/s: the fleet comes up on it near (336, 22);
  # it reaches the goal (where the fleet waits) after the run ends (t = 320 s: it is at x = 381 m)
  - {x_m: 221, y_m: 23, radius_m: 2.0, vx_m_s: 0.5, vy_m_s: 0.0}
