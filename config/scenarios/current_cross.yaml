# three_line's geometry under a 0.5 m/s current setting east, across the northbound path
# (a quarter of top speed: a river or tidal channel).  Unicycle hull, ideal sensors.
name: current_cross
description: Three vessels form an arrowhead and follow a northbound line across a 0.5 m/s current setting east.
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
  hull: {current_east_m_s: 0.5}
