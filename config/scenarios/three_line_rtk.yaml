# three_line with RTK-fixed receivers (~0.013 m rms horizontal: white 5 mm + Gauss-Markov bias
# 8 mm per axis, tau 2 min) and dual-antenna GNSS heading (0.1 deg + 0.15 deg bias).
name: three_line_rtk
description: Three vessels form an arrowhead and follow a straight line with RTK receivers (paper 4.2.1, rtk).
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
  hull: {gnss: rtk, compass: dual_antenna}
