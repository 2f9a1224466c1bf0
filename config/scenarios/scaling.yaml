# Paper 4.4.2: the arrowhead shrinks to 0.7 of its size and grows back (slots 5 m -> 3.5 m).
# r0 follows the scale (eq. 11 policy, config/README.md): 5 m -> 3.5 m.
name: scaling
description: Three vessels in an arrowhead scale 1 -> 0.7 -> 1 while cruising (paper 4.4.2).
setting: default
duration_s: 400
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
schedule:
  - {t_s: 150, scale: 0.7}
  - {t_s: 270, scale: 1.0}
