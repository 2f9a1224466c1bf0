# three_line with SBAS receivers (~0.6 m rms horizontal: white 0.15 m + Gauss-Markov bias 0.4 m
# per axis, tau 5 min, independent per vessel) and magnetic compasses (0.5 deg + 2 deg bias).
name: three_line_sbas
description: Three vessels form an arrowhead and follow a straight line with SBAS receivers (paper 4.2.1, sbas).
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
  hull: {gnss: sbas, compass: magnetic}
