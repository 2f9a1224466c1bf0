"""The formation's reshaping for narrow water (groundstation/adapt.py) and the passages it opens."""
from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.adapt import (
    AdaptSpec,
    adapt_decide,
    adapt_init,
    configurations,
    fits,
    note,
)
from planner.dwa import DwaParams, DwaState
from planner.navigator import nav_init
from groundstation.reference import GoalPath
from groundstation.config import GsConfig
from usv_common.virtual_structure import Shape

PENTAGON = Shape("pentagon", tuple((6.0 * math.cos(a), 6.0 * math.sin(a)) for a in np.radians(np.arange(0, 360, 72))))
COLUMN = Shape("column", ((10.0, 0.0), (5.0, 0.0), (0.0, 0.0), (-5.0, 0.0), (-10.0, 0.0)))


_SPEC = AdaptSpec(("column",), 0.6)


def cfg(spec: AdaptSpec | None = _SPEC) -> GsConfig:
    return GsConfig({"pentagon": PENTAGON, "column": COLUMN}, GoalPath((0.0, 0.0), 0.0, (100.0, 0.0)),
                    dwa=DwaParams(), adapt=spec)


def wall(half_gap_edge_m: float, r: float = 2.0) -> np.ndarray:
    ys = np.arange(half_gap_edge_m + r, 60.0, 3.0)
    return np.array([[50.0, s * y, r, 0.0, 0.0] for y in ys for s in (1.0, -1.0)])


def test_configurations_in_preference_order():
    cs = configurations(cfg(), cfg().adapt, "pentagon", 1.0)
    assert [(c.shape, c.scale) for c in cs] == [("pentagon", 1.0), ("pentagon", 0.6), ("column", 1.0), ("column", 0.6)]
    assert cs[0].body_m == pytest.approx(7.0) and cs[1].body_m == pytest.approx(4.6)
    assert cs[2].body_m == pytest.approx(1.0) and cs[2].disk_m == pytest.approx(11.0)   # end on: its half-width
    assert configurations(cfg(None), None, "pentagon", 1.0) == cs[:1]


def test_a_scale_below_the_eq11_floor_is_not_offered():
    cs = configurations(cfg(AdaptSpec((), 0.5)), AdaptSpec((), 0.5), "pentagon", 1.0)   # r0 x 0.5 < r0_min 3 m
    assert [c.scale for c in cs] == [1.0]


@pytest.mark.parametrize("half_gap_m, x_m, expected", [
    (7.0, 0.0, ("pentagon", 1.0)),     # the wall beyond the look-ahead: as it is
    (7.0, 10.0, ("pentagon", 0.6)),    # a 14 m gap ahead: scaled down
    (4.0, 10.0, ("column", 1.0)),      # an 8 m gap ahead: only the column
    (1.0, 10.0, ("column", 1.0)),      # a 2 m gap fits nothing: the smallest body, the DWA stops short
])
def test_shrink_to_what_the_passage_ahead_allows(half_gap_m, x_m, expected):
    c = cfg()
    cs = configurations(c, c.adapt, "pentagon", 1.0)
    st, why = adapt_decide(adapt_init(cs), cs, (x_m, 0.0), [(100.0, 0.0)], wall(half_gap_m), 1.0, 45.0, 10.0, 5.0)
    assert (st.active.shape, st.active.scale) == expected
    assert bool(why) == (expected != ("pentagon", 1.0))


def test_restore_waits_for_the_hold_and_for_the_column_tail_to_clear():
    c = cfg()
    cs = configurations(c, c.adapt, "pentagon", 1.0)
    obs = wall(4.0)
    st, _ = adapt_decide(adapt_init(cs), cs, (10.0, 0.0), [(100.0, 0.0)], obs, 1.0, 45.0, 10.0, 0.0)
    assert st.active.shape == "column"
    # just through the gap: the column's tail is still in it
    st2, why = adapt_decide(st, cs, (55.0, 0.0), [(100.0, 0.0)], obs, 1.0, 45.0, 10.0, 30.0)
    assert st2 == st and why == ""
    # clear of the wall by the column's length, but within the hold: stays
    st3, _ = adapt_decide(st, cs, (70.0, 0.0), [(100.0, 0.0)], obs, 1.0, 45.0, 10.0, 5.0)
    assert st3.active.shape == "column"
    st4, why = adapt_decide(st, cs, (70.0, 0.0), [(100.0, 0.0)], obs, 1.0, 45.0, 10.0, 30.0)
    assert (st4.active.shape, st4.active.scale) == ("pentagon", 1.0) and "restored" in why
    assert note(st4, cs) == "" and note(st, cs).startswith("adapted: column")


def test_fits_is_exact_about_the_margin():
    obs = np.array([[10.0, 5.0, 2.0, 0.0, 0.0]])
    assert fits(2.0, [(0.0, 0.0), (20.0, 0.0)], obs, 0.99)      # 5 >= 2 + 2 + 0.99
    assert not fits(2.0, [(0.0, 0.0), (20.0, 0.0)], obs, 1.01)


def test_unreachable_only_when_no_configuration_has_a_route():
    p = DwaParams()
    start = DwaState(0.0, 0.0, 0.0, 0.0, 0.0)
    nav = nav_init(start, (100.0, 0.0), wall(4.0), 7.0, p, (7.0, 4.6, 1.0), 20.0)
    assert nav.status == "moving" and nav.route_body_m == 1.0
    # a goal enclosed by a ring: no body has a route, and the reason names each
    ring = np.array([[100.0 + 8 * math.cos(a), 8 * math.sin(a), 2.0, 0.0, 0.0]
                     for a in np.linspace(0, 2 * math.pi, 24)])
    nav = nav_init(start, (100.0, 0.0), ring, 7.0, p, (7.0, 4.6, 1.0), 20.0)
    assert nav.status == "unreachable"
    assert nav.reason.startswith("no route for any allowed configuration") and nav.reason.count("body ") == 3


def test_a_resumed_mission_keeps_the_declared_shape_as_the_original():
    from groundstation.station import gs_resume
    c = cfg(AdaptSpec(("column",), 0.6, "pentagon", 1.0))
    st = gs_resume(c, "column", 1.0, 40.0, 0.0, 0.0, 0, 40.0)
    assert st.adapt_configs[0].shape == "pentagon" and st.adapt.active.shape == "column"
    assert note(st.adapt, st.adapt_configs).startswith("adapted: column")
