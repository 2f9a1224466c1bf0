# Paper 4.4.1: triangle, then line, then triangle again (forming 0-100 s, cruising 100-200 s,
# switching after 200 s).  The line is abreast, 7 m apart (eq. 11: no two slots nearer than r0).
name: shape_change
description: Three vessels switch triangle -> line abreast -> triangle while cruising (paper 4.4.1).
setting: default
duration_s: 420
seed: 0
formation:
  shapes:
    triangle: [[5, 0], [0, 5], [0, -5]]
    line: [[0, 0], [0, 7], [0, -7]]
  shape: triangle
vessels:
  count: 3
  start:
    random: {x_m: [-20, 20], y_m: [-25, 25], min_spacing_m: 3.0}
path:
  type: line
  start: [0, 0]
  heading_deg: 0
schedule:
  - {t_s: 200, shape: line}
  - {t_s: 300, shape: triangle}
