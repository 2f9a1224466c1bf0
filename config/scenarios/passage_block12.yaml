# The block's body: farthest slot 10.8 m + hull + margin = 11.8 m, so two obstacles of radius 4 m
# 29 m apart (21 m between edges) do not let it pass as it is; scaled to 0.6 (body 7.5 m) it
# passes.  Straight line through the passage: 150 m.
name: passage_block12
description: "A twelve-vessel block (3 x 4, slots 6 m apart) passes between two obstacles 29 m apart by scaling down, among more obstacles."
setting: default
duration_s: 260
seed: 0
formation:
  shapes:
    block: [[9, -6], [9, 0], [9, 6], [3, -6], [3, 0], [3, 6], [-3, -6], [-3, 0], [-3, 6], [-9, -6], [-9, 0], [-9, 6]]
  shape: block
  adapt: {scale_min: 0.6}
vessels:
  count: 12
  start:
    poses: [[9, -6, 0], [9, 0, 0], [9, 6, 0], [3, -6, 0], [3, 0, 0], [3, 6, 0], [-3, -6, 0], [-3, 0, 0], [-3, 6, 0], [-9, -6, 0], [-9, 0, 0], [-9, 6, 0]]
path:
  type: goal
  start: [0, 0]
  heading_deg: 0
  goal: [150, 0]
obstacles:
  - {x_m: 50, y_m: 14.5, radius_m: 4.0}
  - {x_m: 50, y_m: -14.5, radius_m: 4.0}
  - {x_m: 85, y_m: 22, radius_m: 4.0}
  - {x_m: 95, y_m: -20, radius_m: 4.0}
  - {x_m: 120, y_m: 8, radius_m: 3.0}
