# Issue 12: 12 signed vessels over one emulated telemetry radio (usv-sitl --radio sik57).
# A 3 x 4 block (slots 6 m apart) starts formed and goes to a goal 120 m ahead past an
# obstacle that stands in its lane; the planner takes it round.  The figures are in README "Radio link".
name: radio12_obstacle
description: "12 vessels in a 3 x 4 block past an obstacle to a goal, for the radio-link tests (issue 12)."
setting: default
duration_s: 200
seed: 0
formation:
  shapes:
    block: [[6.0, -9.0], [6.0, -3.0], [6.0, 3.0], [6.0, 9.0], [0.0, -9.0], [0.0, -3.0], [0.0, 3.0], [0.0, 9.0], [-6.0, -9.0], [-6.0, -3.0], [-6.0, 3.0], [-6.0, 9.0]]
  shape: block
vessels:
  count: 12
  start:
    poses: [[6.0, -9.0, 0], [6.0, -3.0, 0], [6.0, 3.0, 0], [6.0, 9.0, 0], [0.0, -9.0, 0], [0.0, -3.0, 0], [0.0, 3.0, 0], [0.0, 9.0, 0], [-6.0, -9.0, 0], [-6.0, -3.0, 0], [-6.0, 3.0, 0], [-6.0, 9.0, 0]]
path:
  type: goal
  start: [0, 0]
  heading_deg: 0
  goal: [120, 0]
obstacles:
  - {x_m: 60, y_m: 4.5, radius_m: 4}
