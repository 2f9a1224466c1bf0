# A slowly varying current: 0.3 m/s setting west of north plus a bounded random walk of up to
# 0.15 m/s (correlation 5 min), the same water for every hull; Otter hulls.
name: current_varying_otter
description: Three Otter hulls follow a northbound line in a current of 0.3 m/s varying by up to 0.15 m/s.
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
  # the autopilot's skid mixer knows the Otter's astern thrust is 13.6 of 24.4 kgf (MOT_THST_ASYM), so a
  # pivot does not creep ahead.  The hull turns at about 0.3 rad/s at most; the vessel limit stays 0.5
  # (the station-keeping law turns at 0.3 by itself): measured, 0.3 here also slows the ground
  # station's reference and the starts get closer (three_line_otter seed 28: 2.32 m against 2.67 m)
  reference: {cruise_speed_m_s: 1.0}
  hull: {model: otter, mot_thst_asym: 1.79, current_north_m_s: 0.15, current_east_m_s: -0.26, current_variation_m_s: 0.15,
         current_correlation_s: 300, current_seed: 7}
