# Paper 4.2.2: three USVs, arrowhead, random starts in the smaller area, curved path.
name: three_curve
description: Three vessels form an arrowhead and follow a 30 m radius circle (paper 4.2.2).
setting: default
duration_s: 240
seed: 0
formation:
  shapes:
    triangle: [[5, 0], [0, 5], [0, -5]]
  shape: triangle
vessels:
  count: 3
  start:
    random: {x_m: [-10, 10], y_m: [-20, 20], min_spacing_m: 3.0}
path:
  type: circle
  centre: [0, 30]
  radius_m: 30
  direction: clockwise
  start_bearing_deg: 270     # start at the origin heading north, turning east
params:
  reference: {cruise_speed_m_s: 1.0}
