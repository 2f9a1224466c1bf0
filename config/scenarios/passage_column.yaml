# A wall of circles across the track at x = 50 m with one gap 8 m wide between obstacle edges.
# Scaled to 0.6 the pentagon needs 12.2 m; a column (slots 5 m apart, end on: half-width
# hull 0.5 + margin 0.5 = 1 m) needs 2 x (1 + 1 + 0.5) = 5 m.  Start, gap and goal are on one
# line, so the column passes end on.  Straight line through the passage: 100 m.
name: passage_column
description: "A five-vessel pentagon passes an 8 m gap in a wall only as a column, then restores its shape."
setting: default
duration_s: 200
seed: 0
formation:
  shapes:
    pentagon: [[6.0, 0.0], [1.854, 5.706], [-4.854, 3.527], [-4.854, -3.527], [1.854, -5.706]]
    column: [[10, 0], [5, 0], [0, 0], [-5, 0], [-10, 0]]
  shape: pentagon
  adapt: {shapes: [column], scale_min: 0.6}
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
  - {x_m: 50, y_m: -6.0, radius_m: 2.0}
  - {x_m: 50, y_m: 6.0, radius_m: 2.0}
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
