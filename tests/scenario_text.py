"""A minimal valid scenario file, for tests that break one thing in it."""
import textwrap

GOOD = textwrap.dedent("""\
    duration_s: 10
    formation:
      shapes:
        triangle: [[5, 0], [0, 5], [0, -5]]
    vessels:
      start:
        random: {x_m: [-20, 20], y_m: [-25, 25], min_spacing_m: 3.0}
    path: {type: line}
    """)
