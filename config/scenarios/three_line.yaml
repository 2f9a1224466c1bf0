# Paper 4.2.1: three USVs, arrowhead, random starts, straight line.
name: three_line
description: Three vessels form an arrowhead from random starts and follow a straight line (paper 4.2.1).
setting: default
duration_s: 200
seed: 0
formation:
  shapes:
    triangle: [[5, 0], [0, 5], [0, -5]]
  shape: triangle
  scale: 1.0
vessels:
  count: 3
  start:
    random: {x_m: [-20, 20], y_m: [-25, 25], min_spacing_m: 3.0}
path:
  type: line
  start: [0, 0]
  heading_deg: 0
params:
  reference: {cruise_speed_m_s: 1.0}
