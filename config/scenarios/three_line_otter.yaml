# Paper 4.2.1 (three_line) with the 3-DOF Otter hull (Fossen 2021) behind usv-sim's speed and
# turn-rate PI loops, in still water: side slip in turns, thrust and moment of two propellers.
name: three_line_otter
description: Three Otter hulls form an arrowhead from random starts and follow a straight line (paper 4.2.1, otter).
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
  hull: {model: otter, mot_thst_asym: 1.79}
