# Issue 12: 24 signed vessels over one emulated telemetry radio (usv-sitl --radio sik57).
# A 4 x 6 block (slots 6 m apart) starts formed and goes to a goal 120 m ahead past an
# obstacle that stands in its lane; the planner takes it round.  The figures are in README "Radio link".
name: radio24_obstacle
description: "24 vessels in a 4 x 6 block past an obstacle to a goal, for the radio-link tests (issue 12)."
setting: default
duration_s: 200
seed: 0
formation:
  shapes:
    block: [[9.0, -15.0], [9.0, -9.0], [9.0, -3.0], [9.0, 3.0], [9.0, 9.0], [9.0, 15.0], [3.0, -15.0], [3.0, -9.0], [3.0, -3.0], [3.0, 3.0], [3.0, 9.0], [3.0, 15.0], [-3.0, -15.0], [-3.0, -9.0], [-3.0, -3.0], [-3.0, 3.0], [-3.0, 9.0], [-3.0, 15.0], [-9.0, -15.0], [-9.0, -9.0], [-9.0, -3.0], [-9.0, 3.0], [-9.0, 9.0], [-9.0, 15.0]]
  shape: block
vessels:
  count: 24
  start:
    poses: [[9.0, -15.0, 0], [9.0, -9.0, 0], [9.0, -3.0, 0], [9.0, 3.0, 0], [9.0, 9.0, 0], [9.0, 15.0, 0], [3.0, -15.0, 0], [3.0, -9.0, 0], [3.0, -3.0, 0], [3.0, 3.0, 0], [3.0, 9.0, 0], [3.0, 15.0, 0], [-3.0, -15.0, 0], [-3.0, -9.0, 0], [-3.0, -3.0, 0], [-3.0, 3.0, 0], [-3.0, 9.0, 0], [-3.0, 15.0, 0], [-9.0, -15.0, 0], [-9.0, -9.0, 0], [-9.0, -3.0, 0], [-9.0, 3.0, 0], [-9.0, 9.0, 0], [-9.0, 15.0, 0]]
path:
  type: goal
  start: [0, 0]
  heading_deg: 0
  goal: [120, 0]
obstacles:
  - {x_m: 60, y_m: 7.5, radius_m: 4}
