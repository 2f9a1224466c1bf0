# A wall of circles across the track at x = 50 m, 120 m long, with one gap 14 m wide between
# obstacle edges.  The pentagon's body (farthest slot 6 m + hull + margin = 7 m) needs more;
# scaled to 0.6 (the eq. 11 floor with r0 = 5 m, r0_min = 3 m) it needs 2 x (4.6 + inflation 1 +
# route margin 0.5) = 12.2 m.  Straight line through the passage: 100 m.
name: passage_wall_gap
description: "A five-vessel pentagon (radius 6 m) passes a 14 m gap in a long wall by scaling down to 0.6, then restores its scale."
setting: default
duration_s: 200
seed: 0
formation:
  shapes:
    pentagon: [[6.0, 0.0], [1.854, 5.706], [-4.854, 3.527], [-4.854, -3.527], [1.854, -5.706]]
  shape: pentagon
  adapt: {scale_min: 0.6}
vessels:
  count: 5
  start:
    poses: [[6.0, 0.0, 0], [1.854, 5.706, 0], [-4.854, 3.527, 0], [-4.854, -3.527, 0], [1.854, -5.706, 0]]
path:
  type: goal
  start: [0, 0]
  heading_deg: 0
  goal: [100, 0]
obstacles:
  - {x_m: 50, y_m: -60.0, radius_m: 2.0}
  - {x_m: 50, y_m: -57.0, radius_m: 2.0}
  - {x_m: 50, y_m: -54.0, radius_m: 2.0}
  - {x_m: 50, y_m: -51.0, radius_m: 2.0}
  - {x_m: 50, y_m: -48.0, radius_m: 2.0}
  - {x_m: 50, y_m: -45.0, radius_m: 2.0}
  - {x_m: 50, y_m: -42.0, radius_m: 2.0}
  - {x_m: 50, y_m: -39.0, radius_m: 2.0}
  - {x_m: 50, y_m: -36.0, radius_m: 2.0}
  - {x_m: 50, y_m: -33.0, radius_m: 2.0}
  - {x_m: 50, y_m: -30.0, radius_m: 2.0}
  - {x_m: 50, y_m: -27.0, radius_m: 2.0}
  - {x_m: 50, y_m: -24.0, radius_m: 2.0}
  - {x_m: 50, y_m: -21.0, radius_m: 2.0}
  - {x_m: 50, y_m: -18.0, radius_m: 2.0}
  - {x_m: 50, y_m: -15.0, radius_m: 2.0}
  - {x_m: 50, y_m: -12.0, radius_m: 2.0}
  - {x_m: 50, y_m: -9.0, radius_m: 2.0}
  - {x_m: 50, y_m: 9.0, radius_m: 2.0}
  - {x_m: 50, y_m: 12.0, radius_m: 2.0}
  - {x_m: 50, y_m: 15.0, radius_m: 2.0}
  - {x_m: 50, y_m: 18.0, radius_m: 2.0}
  - {x_m: 50, y_m: 21.0, radius_m: 2.0}
  - {x_m: 50, y_m: 24.0, radius_m: 2.0}
  - {x_m: 50, y_m: 27.0, radius_m: 2.0}
  - {x_m: 50, y_m: 30.0, radius_m: 2.0}
  - {x_m: 50, y_m: 33.0, radius_m: 2.0}
  - {x_m: 50, y_m: 36.0, radius_m: 2.0}
  - {x_m: 50, y_m: 39.0, radius_m: 2.0}
  - {x_m: 50, y_m: 42.0, radius_m: 2.0}
  - {x_m: 50, y_m: 45.0, radius_m: 2.0}
  - {x_m: 50, y_m: 48.0, radius_m: 2.0}
  - {x_m: 50, y_m: 51.0, radius_m: 2.0}
  - {x_m: 50, y_m: 54.0, radius_m: 2.0}
  - {x_m: 50, y_m: 57.0, radius_m: 2.0}
  - {x_m: 50, y_m: 60.0, radius_m: 2.0}
