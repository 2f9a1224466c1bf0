# Issue 14: this block was declared unreachable: it went round the obstacle and then circled the
# goal, which lay inside its turning circle (the rim allows 0.03 rad/s at 1.5 m/s).  The navigator
# now slows so that the turning circle reaches the goal (turn_speed_cap).
name: block12_two_obstacles
description: "A twelve-vessel block (3 x 4, slots 6 m apart) goes past two obstacles 29 m apart that it does not fit between (issue 14)."
setting: default
duration_s: 240
seed: 0
formation:
  shapes:
    block: [[9, -6], [9, 0], [9, 6], [3, -6], [3, 0], [3, 6], [-3, -6], [-3, 0], [-3, 6], [-9, -6], [-9, 0], [-9, 6]]
  shape: block
vessels:
  count: 12
  start:
    poses: [[9, -6, 0], [9, 0, 0], [9, 6, 0], [3, -6, 0], [3, 0, 0], [3, 6, 0], [-3, -6, 0], [-3, 0, 0], [-3, 6, 0], [-9, -6, 0], [-9, 0, 0], [-9, 6, 0]]
path:
  type: goal
  start: [0, 0]
  heading_deg: 0
  goal: [100, 0]
obstacles:
  - {x_m: 50, y_m: 14.5, radius_m: 3}
  - {x_m: 50, y_m: -14.5, radius_m: 3}
