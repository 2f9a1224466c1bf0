"""The airtime allocation (usv_common.airtime): priorities, floors, verdicts, determinism, flow control."""
from __future__ import annotations

import math

import pytest
from numpy.testing import assert_allclose

from tests.helpers import radio_model_standin as rm
from usv_common.airtime import (ANNOUNCE_FLOOR_HZ, STATE_FLOOR_HZ, STRUCTURE_FLOOR_HZ, AirtimeMeter, DefaultRates,
                                FlowControl, Stream,
                                Tier, allocate, bytes_capacity, fleet_streams, flow_control_step, neighbour_stale_s,
                                parse_capacity, slowed_rate_hz)
from usv_common.errors import ConfigError
from usv_common.mavlink.budget import packet_sizes

KEPT = ("gs_heartbeat", "heartbeat")
GCS = {"gcs_fast", "gcs_status"}
ALL_CUT = {"structure", "state", "gcs_heartbeat", "gcs_fast", "gcs_status", "announce"}


def plan(n: int, cap_b_s: float, signed: bool = True, target: float = 0.8, copies: int = 0, gs_copies: int = 1):
    streams = fleet_streams(packet_sizes(n, signed), n, DefaultRates(), state_copies=copies, gs_copies=gs_copies)
    return streams, allocate(streams, bytes_capacity(cap_b_s), target)


def test_sizes_are_full_frames() -> None:
    s, u = packet_sizes(12, True), packet_sizes(12, False)
    assert s.state - u.state == 13 and s.structure - u.structure == 13      # the signature
    assert u.heartbeat == 10 + 9 + 2                                        # header + payload + CRC
    assert packet_sizes(13, True).shape_chunks == 2 and s.shape_chunks == 1


@pytest.mark.parametrize("n, cap_b_s, verdict, cut", [
    (3, 1e6, "fits", set()),                                   # plenty: nothing cut
    (3, 5760, "fits", set()),
    (12, 5760, "cut", {"announce"} | GCS),                      # the GCS relay and announcements go first
    (24, 5760, "cut", {"announce", "gcs_heartbeat", "state"} | GCS),
    (30, 5760, "cut", {"announce", "gcs_heartbeat", "state"} | GCS),
    (40, 5760, "overload", ALL_CUT),                           # the structure is cut last, to its floor
    (12, 1000, "overload", ALL_CUT),
])
def test_verdict_and_what_is_cut(n: int, cap_b_s: float, verdict: str, cut: set[str]) -> None:
    streams, a = plan(n, cap_b_s)
    assert a.verdict == verdict
    assert {c.name for c in a.cuts} == cut
    for name in KEPT:
        assert a.rates_hz[name] == next(s.default_hz for s in streams if s.name == name)   # never cut
    if verdict != "overload":
        assert a.utilisation <= a.target + 1e-12
    else:
        assert a.utilisation > a.target
    assert a.utilisation_default >= a.utilisation


@pytest.mark.parametrize("n, cap_b_s", [(12, 5760), (24, 5760), (30, 5760), (40, 5760), (12, 1000), (24, 20000),
                                       (6, 3000)])
def test_priority_order_and_floors(n: int, cap_b_s: float) -> None:
    streams, a = plan(n, cap_b_s)
    by = {s.name: s for s in streams}
    for s in streams:
        assert min(s.floor_hz, s.default_hz) <= a.rates_hz[s.name] <= s.default_hz
    # a tier is cut only once every lower-priority tier is at its floors
    for hi in (Tier.STRUCTURE, Tier.STATE, Tier.GCS_HEARTBEAT, Tier.GCS):
        if any(a.rates_hz[s.name] < s.default_hz for s in streams if s.tier == hi):
            for s in streams:
                if s.tier > hi:
                    assert a.rates_hz[s.name] == pytest.approx(min(s.floor_hz, s.default_hz)), s.name
    assert a.rates_hz["state"] >= STATE_FLOOR_HZ
    assert a.rates_hz["announce"] >= ANNOUNCE_FLOOR_HZ
    assert a.rates_hz["structure"] >= STRUCTURE_FLOOR_HZ
    if a.rates_hz["structure"] < by["structure"].default_hz:
        assert a.rates_hz["state"] == STATE_FLOOR_HZ          # the structure only once the states are at the floor


def test_a_tier_is_cut_only_as_far_as_needed() -> None:
    _, a = plan(24, 5760)
    assert STATE_FLOOR_HZ < a.rates_hz["state"] < 2.0
    assert a.utilisation == pytest.approx(0.8, abs=0.002)     # the bisection lands on the target
    _, b = plan(12, 5760)
    assert 0.0 < b.rates_hz["gcs_fast"] < 2.0 and b.rates_hz["state"] == 2.0


def test_more_vessels_never_get_faster_states() -> None:
    rates = [plan(n, 5760)[1].rates_hz["state"] for n in range(1, 40)]
    assert all(b <= a for a, b in zip(rates, rates[1:]))


def test_forwarding_costs_more_than_a_shared_medium() -> None:
    _, shared = plan(12, 8000)
    _, forwarded = plan(12, 8000, copies=11)
    assert forwarded.utilisation_default > shared.utilisation_default
    assert forwarded.rates_hz["state"] <= shared.rates_hz["state"]
    _, unicast = plan(12, 8000, copies=11, gs_copies=12)       # and the ground station's packets once per vessel
    assert unicast.utilisation_default > forwarded.utilisation_default


def test_deterministic() -> None:
    a1 = plan(24, 5760)[1]
    a2 = plan(24, 5760)[1]
    assert a1 == a2
    assert a1.cut_text() == a2.cut_text() and "state 2 -> " in a1.cut_text()


@pytest.mark.parametrize("target", [0.0, -0.1, 1.5, math.nan])
def test_bad_target_refused(target: float) -> None:
    streams = fleet_streams(packet_sizes(3, False), 3)
    with pytest.raises(ValueError):
        allocate(streams, bytes_capacity(5760), target)


def test_bad_streams_refused() -> None:
    s = Stream("x", Tier.STATE, (("v0", 10),), 1.0, 0.5)
    with pytest.raises(ValueError):
        allocate([s, s], bytes_capacity(100))
    with pytest.raises(ValueError):
        allocate([Stream("y", Tier.STATE, (("v0", 10),), math.inf, 0.5)], bytes_capacity(100))
    with pytest.raises(ValueError):
        fleet_streams(packet_sizes(1, False), 0)


@pytest.mark.parametrize("text, label", [(None, None), ("none", None), ("", None), ("5760", "5760 B/s"),
                                         (5760, "5760 B/s"), (1234.5, "1234.5 B/s"), ("sik57", "sik57"),
                                         ("mesh", "mesh")])
def test_parse_capacity(text, label) -> None:
    cap = parse_capacity(text, presets=rm)
    assert (cap.label if cap is not None else None) == label


@pytest.mark.parametrize("text", ["-5", "0", "nan", "inf", True, "sik999", [1]])
def test_parse_capacity_refuses(text) -> None:
    with pytest.raises(ConfigError):
        parse_capacity(text, "cfg.yaml", "params.link.capacity", presets=rm)


def test_preset_capacity_uses_the_model_accounting() -> None:
    cap = parse_capacity("sik57", presets=rm)
    assert cap is not None
    streams = fleet_streams(packet_sizes(12, True), 12)
    a = allocate(streams, cap)
    flows = [rm.Flow(f.sender, f.size_b, f.rate_hz) for s in streams for f in s.flows(a.rates_hz[s.name])]
    assert_allclose(a.utilisation, rm.predict_utilisation(rm.PRESETS["sik57"], flows))
    assert_allclose(cap.air_time_s(100), rm.packet_air_time_s(rm.PRESETS["sik57"], 100))


@pytest.mark.parametrize("configured, hz, want", [(1.0, 2.0, 1.0), (1.0, 1.0, 2.0), (1.0, 0.5, 4.0), (5.0, 0.5, 5.0),
                                                  (1.0, 0.0, 1.0)])
def test_stale_timeout_follows_the_slowest_state(configured: float, hz: float, want: float) -> None:
    assert neighbour_stale_s(configured, hz) == pytest.approx(want)


@pytest.mark.parametrize("txbufs, slowdown_s", [
    ([100], 0.0),                    # free buffer, nothing to undo
    ([10], 0.06), ([30], 0.02),      # very low / a bit low
    ([10, 10, 30], 0.14),
    ([10, 96], 0.04),                # under 0.2 s of slowdown the big step does not apply: -20 ms
    ([10] * 10 + [96], 0.56),        # above 0.2 s: -40 ms
    ([10, 70], 0.06),                # between 50 % and 90 %: held
    ([10] * 100, 2.04),              # bounded near 2 s
    ([10, 91, 91, 91, 91], 0.0),     # never below zero
    ([10, math.nan], 0.06),          # a report without a number changes nothing
])
def test_flow_control_like_ardupilot(txbufs: list[float], slowdown_s: float) -> None:
    fc = FlowControl()
    for t in txbufs:
        fc = flow_control_step(fc, t)
    assert fc.slowdown_s == pytest.approx(slowdown_s)


def test_flow_control_slows_fast_and_recovers_slowly() -> None:
    fc = FlowControl()
    n_down = 0
    while fc.slowdown_s < 1.0:
        fc, n_down = flow_control_step(fc, 5), n_down + 1
    n_up = 0
    while fc.slowdown_s > 0.0:
        fc, n_up = flow_control_step(fc, 92), n_up + 1
    assert n_up > 2 * n_down


@pytest.mark.parametrize("rate, floor, slowdown, want", [(2.0, 0.5, 0.0, 2.0), (2.0, 0.5, 0.5, 1.0),
                                                         (2.0, 0.5, 2.0, 0.5), (0.0, 0.0, 1.0, 0.0),
                                                         (0.3, 0.5, 1.0, 0.3), (2.0, 0.0, 1.5, 0.5)])
def test_slowed_rate_bounded_by_floor(rate: float, floor: float, slowdown: float, want: float) -> None:
    assert slowed_rate_hz(rate, floor, slowdown) == pytest.approx(want)


def test_meter_measures_per_window() -> None:
    m = AirtimeMeter(bytes_capacity(1000).utilisation, window_s=2.0)
    assert not m.update(0.0, 5, 500, 0, 0)                 # the totals before the first window do not count
    assert not m.update(1.0, 10, 1000, 10, 500) and math.isnan(m.utilisation)
    assert m.update(2.0, 15, 1500, 20, 1000)
    assert m.sent_b_s == pytest.approx(500.0) and m.heard_b_s == pytest.approx(500.0)
    assert m.utilisation == pytest.approx(1.0)
    assert m.update(4.0, 15, 1500, 20, 1000) and m.utilisation == 0.0 and m.peak_utilisation == pytest.approx(1.0)


def test_meter_uses_the_capacity_accounting_and_needs_none() -> None:
    cap = parse_capacity("sik57", presets=rm)
    assert cap is not None
    m = AirtimeMeter(cap.utilisation, window_s=1.0)
    m.update(0.0, 0, 0, 0, 0)
    m.update(1.0, 10, 1000, 5, 250)
    p = rm.PRESETS["sik57"]
    want = 10 * rm.packet_air_time_s(p, 100) + 5 * rm.packet_air_time_s(p, 50) + 2 * 5 * p.turnaround_s
    assert m.utilisation == pytest.approx(want)
    assert cap.air_time_s(600) == pytest.approx(rm.packet_air_time_s(p, 600))   # longer than one frame
    bare = AirtimeMeter(None, window_s=1.0)
    bare.update(0.0, 0, 0, 0, 0)
    assert bare.update(1.0, 3, 300, 0, 0) and math.isnan(bare.utilisation) and bare.sent_b_s == 300.0


def test_link_budget_benchmark_rows_hold_to_the_plan(tmp_path) -> None:
    """bench_link_budget: the real encoded sizes never make the predicted use exceed the allocation's plan."""
    import json
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    import bench_link_budget as bench

    rows = bench.preset_rows(True)
    assert {(r["preset"], r["vessels"]) for r in rows} == {(p, n) for p in bench.PRESET_NAMES
                                                           for n in bench.PRESET_SIZES}
    for r in rows:
        assert r["predicted_utilisation_running"] <= r["predicted_utilisation_announcing"] <= \
            r["planned_utilisation"] + 1e-9
        if r["fits"]:
            assert r["planned_utilisation"] <= r["target"] + 1e-9
        assert r["rates_hz"]["state"] >= STATE_FLOOR_HZ
    out = tmp_path / "lb.json"
    assert bench.main(["--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert len(doc["rows"]) == len(rows) and doc["radio_model"]


def test_with_the_real_radio_model() -> None:
    """Once usv_common.radio_model (the emulator's accounting) is in the tree: presets resolve through it."""
    real = pytest.importorskip("usv_common.radio_model")
    for name in real.PRESETS:
        cap = parse_capacity(name)
        assert cap is not None and cap.label == name
        streams = fleet_streams(packet_sizes(24, True), 24)
        a = allocate(streams, cap)
        flows = [real.Flow(f.sender, f.size_b, f.rate_hz) for s in streams for f in s.flows(a.rates_hz[s.name])]
        assert a.utilisation == pytest.approx(real.predict_utilisation(real.PRESETS[name], flows))
        assert cap.air_time_s(300) == pytest.approx(real.packet_air_time_s(real.PRESETS[name], 300))
