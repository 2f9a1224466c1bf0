# Paper 4.6: the formation as one larger vessel avoids one circular obstacle with the
# improved DWA on its reference point.  Goal (50, 50), obstacle centred (20, 20), radius 4 m,
# three vessels 5 m from the reference point (the arrowhead), starting in formation.
name: obstacle_avoidance
description: Three vessels in an arrowhead go to (50, 50) around an obstacle of radius 4 m at (20, 20) (paper 4.6).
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
    # the arrowhead about (0, 0), heading 45 deg (toward the goal): slots turned by 45 deg
    poses: [[3.536, 3.536, 45], [-3.536, 3.536, 45], [3.536, -3.536, 45]]
path:
  type: goal
  start: [0, 0]
  heading_deg: 45
  goal: [50, 50]
obstacles:
  - {x_m: 20, y_m: 20, radius_m: 4}
