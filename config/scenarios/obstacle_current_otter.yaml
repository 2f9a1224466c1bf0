# Paper 4.6 with Otter hulls and a 0.4 m/s current setting north-east, along the track toward
# the obstacle: the current sets the fleet onto the obstacle while it approaches and passes it.
name: obstacle_current_otter
description: Three Otter hulls go to (50, 50) around an obstacle at (20, 20) with a 0.4 m/s current setting onto it (paper 4.6).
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
    poses: [[3.536, 3.536, 45], [-3.536, 3.536, 45], [3.536, -3.536, 45]]
path:
  type: goal
  start: [0, 0]
  heading_deg: 45
  goal: [50, 50]
obstacles:
  - {x_m: 20, y_m: 20, radius_m: 4}
params:
  # the autopilot's skid mixer knows the Otter's astern thrust is 13.6 of 24.4 kgf (MOT_THST_ASYM), so a
  # pivot does not creep ahead.  The hull turns at about 0.3 rad/s at most; the vessel limit stays 0.5
  # (the station-keeping law turns at 0.3 by itself): measured, 0.3 here also slows the ground
  # station's reference and the starts get closer (three_line_otter seed 28: 2.32 m against 2.67 m)
  hull: {model: otter, mot_thst_asym: 1.79, current_north_m_s: 0.2828, current_east_m_s: 0.2828}
