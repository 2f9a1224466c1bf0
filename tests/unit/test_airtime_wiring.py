"""Airtime wired in: the ground station and an onboard process on loopback, with a declared link capacity.

Both sides compute the same allocation; the onboard sends its USV_STATE at the allocated rate and
takes neighbours as stale only after two of its periods; the ground station announces at its
allocated rate, measures its airtime and reports it (and the cut rates) in its status line and in
`usv-gs status` (text and --json).
"""
from __future__ import annotations

import os
import socket
import threading
import time
from typing import Any

import pytest

from groundstation import control as ctl
from groundstation.airtime_report import AirtimeReport, parse_airtime_chunks
from usv_cli.operator_commands import airtime_lines
from groundstation.process import ANNOUNCE_PERIOD_S, GroundStation
from groundstation.scenario import load_scenario
from usv_common.airtime import neighbour_stale_s
from usv_common.errors import ConfigError
from usv_common.mavlink import dialect
from usv_common.mavlink.fleet_link import FleetSocket

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
KEY = bytes(range(32))
CAPACITY = "4000"      # B/s: three unsigned vessels on point-to-point links fit only with their states cut


class ManualClock:
    def __init__(self) -> None:
        self.t_s = 0.0

    def now(self) -> float:
        return self.t_s

    def sleep(self, seconds: float) -> None:
        self.t_s += seconds


def _udp() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    return s


def _scenario() -> Any:
    return load_scenario(os.path.join(ROOT, "config", "scenarios", "three_line.yaml"))


def test_without_a_capacity_nothing_changes() -> None:
    sc = _scenario()
    fleet = FleetSocket("udpin:127.0.0.1:0")
    try:
        gs = GroundStation(sc, fleet, ManualClock(), sc.origin, None)
        assert gs.airtime.allocation is None and gs.announce_period_s == ANNOUNCE_PERIOD_S
        assert gs.airtime.brief() == "" and airtime_lines(None) == []
    finally:
        fleet.close()


def test_a_bad_capacity_is_refused() -> None:
    sc = _scenario()
    fleet = FleetSocket("udpin:127.0.0.1:0")
    try:
        with pytest.raises(ConfigError):
            GroundStation(sc, fleet, ManualClock(), sc.origin, None, link_capacity="-1")
    finally:
        fleet.close()


def test_ground_station_and_onboard_share_the_allocation_and_report_it(tmp_path: Any) -> None:
    import yaml

    from onboard.config import load_onboard
    from onboard.process import Onboard
    from onboard.vehicle import VehicleLink

    sc = _scenario()
    gs_fleet = FleetSocket("udpin:127.0.0.1:0")
    control = FleetSocket("udpin:127.0.0.1:0", key=KEY)
    clock = ManualClock()
    gs = GroundStation(sc, gs_fleet, clock, sc.origin, None, control=control, link_capacity=CAPACITY)
    a = gs.airtime.allocation
    assert a is not None and a.verdict == "cut" and {c.name for c in a.cuts} >= {"state", "announce"}
    assert gs.announce_period_s == pytest.approx(1.0 / a.rates_hz["announce"])
    autopilot = _udp()          # an autopilot that never answers: the vessel has no fix and publishes anyway
    link = VehicleLink(f"udpout:127.0.0.1:{autopilot.getsockname()[1]}", 1)
    fleet = FleetSocket(gs_fleet.address.replace("udpin", "udpout"))
    doc = sc.onboard_document(0, link.connection, fleet.address)
    doc["params"].setdefault("link", {})["capacity"] = CAPACITY     # the same declaration on the vessel
    cfg_path = tmp_path / "onboard.yaml"
    cfg_path.write_text(yaml.safe_dump(doc))
    cfg = load_onboard(str(cfg_path))
    from usv_common.mavlink.budget import settings_of
    ob = Onboard(cfg.node, link, fleet, clock, cfg.link.state_rate_hz, cfg.link.telemetry_rate_hz,
                 cfg.link.gcs_rate_hz, cfg.link.gcs_status_rate_hz, airtime=settings_of(cfg.link, cfg.source))
    assert ob.state_period_s == pytest.approx(1.0 / cfg.link.state_rate_hz)   # before the formation is known
    replies: dict[str, Any] = {}
    try:
        t, dt = 0.0, 0.05
        states_at: dict[float, int] = {}
        while t < 40.0:
            t = round(t + dt, 6)
            clock.t_s = t
            ob.tick(t)
            time.sleep(0.002)
            gs.tick(t)
            if ob.allocation is not None and not states_at:
                states_at[t] = ob.counters.states_sent
        # the vessel learnt the fleet's size from the shape and computed what the ground station did
        assert ob.allocation is not None
        assert ob.allocation.rates_hz == a.rates_hz and ob.allocation.verdict == a.verdict
        state_hz = a.rates_hz["state"]
        assert ob.state_period_s == pytest.approx(1.0 / state_hz)
        (t0, n0), = states_at.items()
        sent_hz = (ob.counters.states_sent - n0) / (t - t0)
        assert sent_hz == pytest.approx(state_hz, rel=0.1)
        assert sent_hz < 0.75 * cfg.link.state_rate_hz
        # a neighbour at this rate is not stale between two of its states
        assert ob.cfg.node.neighbour_stale_s == pytest.approx(neighbour_stale_s(1.0, state_hz))
        assert ob.cfg.node.neighbour_stale_s > 1.0 / state_hz
        assert "airtime cut" in ob.status_line()
        if a.rates_hz["gcs_heartbeat"] == 0.0:                 # the GCS relay cut off, its heartbeat too
            assert ob.gcs_period_s == ob.gcs_status_period_s == ob.gcs_heartbeat_period_s == float("inf")
        # the ground station measured what went over its link and says what was cut
        line = gs.status_line(t)
        assert "airtime: sent" in line and "% of 4000 B/s" in line and "airtime cut: state 2 -> " in line
        assert gs.airtime.meter.windows >= 5 and gs.airtime.meter.heard_b_s > 0 and gs.airtime.meter.sent_b_s > 0

        # `usv-gs status`: the operator's client asks on the control port while the ground station runs
        def ask() -> None:
            replies["r"] = ctl.send_command(int(control.address.rsplit(":", 1)[1]), ctl.CMD_STATUS,
                                            timeout_s=5.0, key=KEY)

        th = threading.Thread(target=ask, daemon=True)
        th.start()
        deadline = time.monotonic() + 8.0
        while th.is_alive() and time.monotonic() < deadline:
            t = round(t + dt, 6)
            clock.t_s = t
            ob.tick(t)
            gs.tick(t)
            time.sleep(0.01)
        th.join(1.0)
    finally:
        for s in (gs_fleet, control, fleet):
            s.close()
        link.close()
        autopilot.close()
    r = replies["r"]
    assert "airtime" in r.text and "(CUT)" in r.text
    doc_rx = r.status["airtime"]
    assert doc_rx["capacity"] == "4000 B/s" and doc_rx["verdict"] == "cut"
    assert doc_rx["cut"]["state"][1] == pytest.approx(a.rates_hz["state"])
    assert 0.0 < doc_rx["measured"] < 2.0 and doc_rx["sent_b_s"] > 0
    text = "\n".join(airtime_lines(doc_rx))
    assert "measured" in text and "airtime cut: " in text and "state 2 -> " in text


def test_status_document_round_trips_through_statustext_chunks() -> None:
    sc = _scenario()
    fleet = FleetSocket("udpin:127.0.0.1:0", key=KEY)
    try:
        rep = AirtimeReport.of(sc, fleet, 30, "2000")
    finally:
        fleet.close()
    assert rep.allocation is not None and rep.allocation.verdict == "overload"
    mod = dialect.load()
    msgs = rep.status_messages(mod, 1234)
    assert len(msgs) > 1 and all(len(m.text) <= 50 for m in msgs)
    doc = parse_airtime_chunks({m.chunk_seq: m.text for m in msgs})
    assert doc is not None and doc["verdict"] == "overload" and "state" in doc["cut"]
    assert "OVERLOAD" in "\n".join(airtime_lines(doc))
    assert parse_airtime_chunks({0: msgs[0].text}) is None          # incomplete: no document, no crash
    assert parse_airtime_chunks({1: "x"}) is None and parse_airtime_chunks({}) is None


def test_gcs_is_told_once_when_rates_are_cut() -> None:
    from groundstation.gcs_link import GcsLink
    sc = _scenario()
    gcs_peer = _udp()
    fleet = FleetSocket("udpin:127.0.0.1:0")
    gcs = GcsLink(FleetSocket(f"udpout:127.0.0.1:{gcs_peer.getsockname()[1]}"))
    clock = ManualClock()
    try:
        gs = GroundStation(sc, fleet, clock, sc.origin, None, gcs=gcs, link_capacity=CAPACITY)
        for k in range(40):
            clock.t_s = 0.1 * k
            gs.tick(clock.t_s)
        time.sleep(0.05)
        mod = dialect.load()
        rx = mod.MAVLink(None)
        rx.robust_parsing = True
        texts = []
        while True:
            try:
                data = gcs_peer.recv(65535)
            except BlockingIOError:
                break
            texts += [m.text for m in rx.parse_buffer(data) or [] if m.get_type() == "STATUSTEXT"]
        joined = "".join(texts)
        assert joined.startswith("airtime cut: ") and "state 2 -> " in joined
        assert joined.count("airtime cut") == 1
    finally:
        fleet.close()
        gcs.close()
        gcs_peer.close()


def test_onboard_slows_down_on_a_full_radio_buffer_and_back_within_its_floors() -> None:
    """A SiK radio's RADIO_STATUS (txbuf low) slows the state and GCS relay, never below their floors."""
    from types import SimpleNamespace

    from onboard.node import NodeConfig
    from onboard.process import Onboard
    from onboard.vehicle import VehicleLink
    from usv_common.airtime import STATE_FLOOR_HZ, bytes_capacity
    from usv_common.mavlink.budget import AirtimeSettings
    from usv_common.messages import MissionState, ShapeAnnouncement, StructureBroadcast
    from usv_common.virtual_structure import Shape, StructureFrame

    autopilot = _udp()
    link = VehicleLink(f"udpout:127.0.0.1:{autopilot.getsockname()[1]}", 1)
    fleet = FleetSocket("udpout:127.0.0.1:9")
    try:
        ob = Onboard(NodeConfig(0), link, fleet, ManualClock(), 2.0,
                     airtime=AirtimeSettings(bytes_capacity(1e6)))          # plenty: nothing cut
        frame = StructureFrame(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
        ob.inbox.broadcast = StructureBroadcast(0.0, MissionState.IDLE, 7, frame)
        ob.inbox.assembler.done[7] = ShapeAnnouncement(7, Shape("line", ((0.0, 0.0), (0.0, 6.0), (0.0, 12.0))),
                                                       (0, 1, 2))
        ob._apply_airtime(0.0)
        assert ob.allocation is not None and ob.allocation.verdict == "fits"
        assert ob.state_period_s == pytest.approx(0.5) and ob.cfg.node.neighbour_stale_s == pytest.approx(1.0)
        fleet.radio_status = None  # type: ignore[attr-defined]   # a serial radio, no report yet
        fleet.reports_radio_status = True  # type: ignore[misc]
        ob._apply_airtime(0.0)
        assert ob.state_period_s == pytest.approx(0.5)
        # any vessel on it may be slowed to the floor: neighbours stale only after two floor periods
        assert ob.cfg.node.neighbour_stale_s == pytest.approx(2.0 / STATE_FLOOR_HZ)
        periods = []
        for k in range(60):                                   # the radio's buffer nearly full
            fleet.radio_status = SimpleNamespace(txbuf_pct=10, rx_s=float(k))  # type: ignore[attr-defined]
            ob._apply_airtime(float(k))
            periods.append(ob.state_period_s)
        assert periods[0] > 0.5 and all(b >= a for a, b in zip(periods, periods[1:]))
        assert ob.state_period_s == pytest.approx(1.0 / STATE_FLOOR_HZ)      # at the floor, not below
        # with a radio that may slow them, neighbours are stale only after two periods of the floor
        assert ob.cfg.node.neighbour_stale_s == pytest.approx(2.0 / STATE_FLOOR_HZ)
        same = fleet.radio_status  # type: ignore[attr-defined]
        ob._apply_airtime(61.0)                               # the same report again: counted once
        assert ob.flow.reports == 60 and fleet.radio_status is same  # type: ignore[attr-defined]
        n_up = 0
        while ob.state_period_s > 0.5 + 1e-9 and n_up < 1000:   # the buffer empties: back, slowly
            fleet.radio_status = SimpleNamespace(txbuf_pct=100)  # type: ignore[attr-defined]
            ob._apply_airtime(100.0 + n_up)
            n_up += 1
        assert ob.state_period_s == pytest.approx(0.5) and n_up > 30
    finally:
        fleet.close()
        link.close()
        autopilot.close()


def test_structure_broadcast_keeps_its_allocated_rate_on_a_faster_tick() -> None:
    """A structure rate cut below the 10 Hz tick: broadcasts on a fixed schedule, the allocated rate on average."""
    sc = _scenario()
    fleet = FleetSocket("udpin:127.0.0.1:0")
    try:
        rep = AirtimeReport.of(sc, fleet, 12, "2000")         # 12 vessels on 2000 B/s: the structure is cut
        none = AirtimeReport.of(sc, fleet, 3, None)
    finally:
        fleet.close()
    assert rep.allocation is not None
    hz = rep.allocation.rates_hz["structure"]
    assert 5.0 <= hz < 10.0
    sent = sum(rep.broadcast_due(0.1 * k, 0.1) for k in range(1000))   # 100 s of ticks
    assert sent / 100.0 == pytest.approx(hz, rel=0.02)
    assert all(none.broadcast_due(0.1 * k, 0.1) for k in range(20))    # no capacity: every tick


def test_onboard_relays_fewer_autopilot_heartbeats_when_the_allocation_says_so() -> None:
    from onboard.node import NodeConfig
    from onboard.process import Onboard
    from onboard.vehicle import VehicleLink

    autopilot = _udp()
    link = VehicleLink(f"udpout:127.0.0.1:{autopilot.getsockname()[1]}", 1)
    gs_end = _udp()
    fleet = FleetSocket(f"udpout:127.0.0.1:{gs_end.getsockname()[1]}")
    try:
        ob = Onboard(NodeConfig(0), link, fleet, ManualClock())
        link.view.sysid, link.view.compid = 1, 1
        mod = dialect.load()
        ap = mod.MAVLink(None, srcSystem=1, srcComponent=1)

        def heartbeats(t0: float, n: int) -> int:
            before = fleet.counters.tx_datagrams
            for k in range(n):                               # the autopilot's 1 Hz heartbeat
                hb = mod.MAVLink_heartbeat_message(11, 3, 129, 15, 4, 3)
                hb.pack(ap)
                ob._relay_to_gcs(t0 + k, [hb])
            return fleet.counters.tx_datagrams - before

        assert heartbeats(0.0, 10) == 10                     # today: every one
        ob.gcs_heartbeat_period_s = 5.0
        assert heartbeats(100.0, 20) == 4                    # one in five seconds
        ob.gcs_heartbeat_period_s = float("inf")
        assert heartbeats(200.0, 10) == 0                    # cut off
    finally:
        fleet.close()
        gs_end.close()
        link.close()
        autopilot.close()


@pytest.mark.parametrize("as_json", [False, True])
def test_usv_gs_status_prints_the_airtime(monkeypatch: Any, capsys: Any, as_json: bool) -> None:
    import argparse
    import json

    from usv_cli import operator_commands as cli

    doc = {"capacity": "sik57", "sent_b_s": 812.0, "heard_b_s": 3050.5, "measured": 0.71, "peak": 0.75,
           "target": 0.8, "verdict": "cut", "planned": 0.8, "planned_default": 2.37, "slowdown_s": 0.0,
           "rates_hz": {"state": 1.78}, "cut": {"state": [2.0, 1.78], "gcs_fast": [2.0, 0.0]}}
    reply = ctl.Reply(True, "running, mission running, airtime 71 % of sik57 (CUT)",
                      {"vessels": {}, "links": {}, "mission": {}, "airtime": doc})
    monkeypatch.setattr(cli, "_ask", lambda args, cmd: ({"name": "gs"}, reply))
    args = argparse.Namespace(json=as_json, watch=None, gs=None, command="status", timeout=3.0)
    assert cli.cmd_status(args) == 0
    out = capsys.readouterr().out
    if as_json:
        assert json.loads(out)["airtime"] == doc
    else:
        assert "airtime: sent 812 B/s, heard 3050 B/s, measured 71 % of sik57 (planned 80 %, target 80 %, cut)" in out
        assert "airtime cut: state 2 -> 1.78 Hz, gcs_fast 2 -> 0 Hz" in out


def test_use_well_above_the_plan_is_reported(caplog: Any) -> None:
    """A vessel without the capacity declared sends at today's rates: the ground station sees it and says so."""
    from types import SimpleNamespace

    sc = _scenario()
    fleet = FleetSocket("udpin:127.0.0.1:0")
    try:
        rep = AirtimeReport.of(sc, fleet, 3, CAPACITY)
    finally:
        fleet.close()
    assert rep.allocation is not None
    cap_b_s = float(CAPACITY)
    counters = SimpleNamespace(tx_datagrams=0, tx_bytes=0, rx_datagrams=0, rx_bytes=0)
    link = SimpleNamespace(counters=counters)
    for k in range(8):                                  # 5 s windows at 0.75 of the capacity: as planned
        counters.tx_datagrams, counters.tx_bytes = 100 * k, int(0.75 * cap_b_s * 5 * k)
        rep.tick(5.0 * k, link, None, 0.5, None)
    assert rep.over_plan_windows == 0 and not rep.warned_over_plan
    for k in range(8, 16):                              # then 1.5 x the capacity
        counters.tx_datagrams = 800 + 100 * (k - 8)
        counters.tx_bytes = int(0.75 * cap_b_s * 40 + 1.5 * cap_b_s * 5 * (k - 7))
        rep.tick(5.0 * k, link, None, 0.5, None)
    assert rep.warned_over_plan and rep.doc()["over_plan"]
    assert "ABOVE PLAN" in "\n".join(rep.status_lines()) and "ABOVE PLAN" in "\n".join(airtime_lines(rep.doc()))
    assert sum("does every vessel declare" in r.getMessage() for r in caplog.records) == 1
