# Paper 4.3: six USVs on an isosceles right triangle (hypotenuse 20 m): vertices and edge
# midpoints, the reference point on the hypotenuse's midpoint (slot 5).
name: six_triangle
description: Six vessels form an isosceles right triangle, reference on the hypotenuse midpoint (paper 4.3).
setting: default
duration_s: 240
seed: 0
formation:
  shapes:
    triangle6: [[10, 0], [5, 5], [0, 10], [5, -5], [0, 0], [0, -10]]
  shape: triangle6
vessels:
  count: 6
  start:
    random: {x_m: [-20, 20], y_m: [-25, 25], min_spacing_m: 3.0}
path:
  type: line
  start: [0, 0]
  heading_deg: 0
