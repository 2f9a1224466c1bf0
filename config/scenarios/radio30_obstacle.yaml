# Issue 12: 30 signed vessels over one emulated telemetry radio (usv-sitl --radio sik57).
# A 5 x 6 block (slots 6 m apart) starts formed and goes to a goal 120 m ahead past an
# obstacle that stands in its lane; the planner takes it round.  The figures are in README "Radio link".
name: radio30_obstacle
description: "30 vessels in a 5 x 6 block past an obstacle to a goal, for the radio-link tests (issue 12)."
setting: default
duration_s: 200
seed: 0
formation:
  shapes:
    block: [[12.0, -15.0], [12.0, -9.0], [12.0, -3.0], [12.0, 3.0], [12.0, 9.0], [12.0, 15.0], [6.0, -15.0], [6.0, -9.0], [6.0, -3.0], [6.0, 3.0], [6.0, 9.0], [6.0, 15.0], [0.0, -15.0], [0.0, -9.0], [0.0, -3.0], [0.0, 3.0], [0.0, 9.0], [0.0, 15.0], [-6.0, -15.0], [-6.0, -9.0], [-6.0, -3.0], [-6.0, 3.0], [-6.0, 9.0], [-6.0, 15.0], [-12.0, -15.0], [-12.0, -9.0], [-12.0, -3.0], [-12.0, 3.0], [-12.0, 9.0], [-12.0, 15.0]]
  shape: block
vessels:
  count: 30
  start:
    poses: [[12.0, -15.0, 0], [12.0, -9.0, 0], [12.0, -3.0, 0], [12.0, 3.0, 0], [12.0, 9.0, 0], [12.0, 15.0, 0], [6.0, -15.0, 0], [6.0, -9.0, 0], [6.0, -3.0, 0], [6.0, 3.0, 0], [6.0, 9.0, 0], [6.0, 15.0, 0], [0.0, -15.0, 0], [0.0, -9.0, 0], [0.0, -3.0, 0], [0.0, 3.0, 0], [0.0, 9.0, 0], [0.0, 15.0, 0], [-6.0, -15.0, 0], [-6.0, -9.0, 0], [-6.0, -3.0, 0], [-6.0, 3.0, 0], [-6.0, 9.0, 0], [-6.0, 15.0, 0], [-12.0, -15.0, 0], [-12.0, -9.0, 0], [-12.0, -3.0, 0], [-12.0, 3.0, 0], [-12.0, 9.0, 0], [-12.0, 15.0, 0]]
path:
  type: goal
  start: [0, 0]
  heading_deg: 0
  goal: [120, 0]
obstacles:
  - {x_m: 60, y_m: 7.5, radius_m: 4}
