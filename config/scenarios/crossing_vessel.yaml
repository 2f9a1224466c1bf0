# Another boat crosses the fleet's path at 1 m/s (a moving circular obstacle, predicted
# at constant velocity over the DWA's horizon).
name: crossing_vessel
description: Three vessels in an arrowhead head north to (80, 0) while a boat crosses from the east at 1 m/s.
setting: default
duration_s: 150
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
  # starts 40 m north and 30 m east, crossing westward at 1 m/s: on the fleet's track at about t = 30 s
  - {x_m: 40, y_m: 30, radius_m: 2.0, vx_m_s: 0.0, vy_m_s: -1.0}
