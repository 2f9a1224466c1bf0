# Paper 4.3: four USVs in a square about its centroid, every slot 5 m from the reference point.
name: four_square
description: Four vessels form a square (slots 5 m from the reference) from random starts on a line (paper 4.3).
setting: default
duration_s: 200
seed: 0
formation:
  shapes:
    square: [[5, 0], [0, 5], [-5, 0], [0, -5]]
  shape: square
vessels:
  count: 4
  start:
    random: {x_m: [-20, 20], y_m: [-25, 25], min_spacing_m: 3.0}
path:
  type: line
  start: [0, 0]
  heading_deg: 0
params:
  leader: {r0_m: 5.0}
