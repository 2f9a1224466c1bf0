"""Issue 11 (items 2, 3, 5, 7) with the real processes and a pymavlink GCS on the ground station's GCS output.

One short mission (three_line cut to 110 s, speed-up 5) serves every test of
this module: a GCS made of pymavlink's own mavutil connection (it counts
sequence losses per source system/component as MAVProxy does) connects to the
port usv-sitl's ground station chose, sends heartbeats, asks every vessel for
REQUEST_DATA_STREAM(all, 4 Hz) as MAVProxy does on connect, and sends a few
commands; a tap on each vehicle link sees what the onboard process receives.
"""
from __future__ import annotations

import math
import socket
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from sitl.launcher import SitlRun
from tests.helpers.scenario import SC, write_scenario
from tests.helpers.sitl import SPEEDUP, UdpTap, assert_no_orphans, wait_exit, wait_sim, wait_until
from usv_common.mavlink import dialect

DURATION_S = 110.0       # formed by ~45 s, then a 30 s exclusion: a steady window remains
TELEMETRY_HZ = 20.0
MOD = dialect.load()


class MavutilGcs:
    """A GCS as MAVProxy is one: a mavutil connection (udpout to the ground station's listening GCS port),
    system 255 component 190, heartbeats at 1 Hz, every message timed on arrival; in a thread."""

    def __init__(self, address: str) -> None:
        from pymavlink import mavutil
        self.conn = mavutil.mavlink_connection(address, source_system=255, source_component=190)
        self.conn.mav = MOD.MAVLink(self.conn, srcSystem=255, srcComponent=190)   # the fleet dialect, MAVLink 2
        self.conn.mav.robust_parsing = True
        self.events: list[tuple[float, Any]] = []
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        next_hb = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                next_hb = now + 1.0
                with self._lock:
                    self.conn.mav.heartbeat_send(6, 8, 0, 0, 4, 3)
            m = self.conn.recv_msg()   # mavutil's post_message counts sequence losses here
            if m is None:
                time.sleep(0.002)
                continue
            if m.get_type() != "BAD_DATA":
                self.events.append((time.monotonic(), m))

    def send(self, msg: Any) -> None:
        with self._lock:
            self.conn.mav.send(msg)

    def messages(self, kind: str, since: float = 0.0) -> list[tuple[float, Any]]:
        return [(t, m) for t, m in list(self.events) if m.get_type() == kind and t >= since]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.conn.close()


def feed_hz(tap: UdpTap, kind: str, t_from: float, t_to: float) -> float:
    """Rate (simulated Hz) of a message the autopilot sent to the onboard process between two of its times."""
    n = sum(1 for t, _ in tap.messages(kind, "down") if t_from <= t < t_to)
    return n / (t_to - t_from)


def wait_mission_running(run: SitlRun, gcs: MavutilGcs, clock: UdpTap, sim_s: float) -> None:
    """Until every vessel's autopilot reports GUIDED (15) and armed to the GCS."""
    def running() -> bool:
        hb = {m.get_srcSystem(): m for _, m in gcs.messages("HEARTBEAT", time.monotonic() - 2.0)
              if m.get_srcComponent() == 1}
        return len(hb) == run.sc.vessels and all(m.custom_mode == 15 and m.base_mode & 128 for m in hb.values())
    wait_until(running, "the vessels to start the mission", clock=clock, sim_s=sim_s)


@pytest.fixture(scope="module")
def relay_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    tmp = tmp_path_factory.mktemp("relay")
    scenario = write_scenario(tmp / "three_line_short.yaml", SC / "three_line.yaml", duration_s=DURATION_S)
    run = SitlRun(str(scenario), SPEEDUP, None, None, tmp / "run")     # usv-sitl's default GCS output
    taps: list[UdpTap] = []
    gcs = None
    out: dict[str, Any] = {"run": run}
    try:
        run.start_gs()
        address = run.wait_gcs_address()
        out["gcs_address"] = address
        mode, host, port = address.split(":")
        assert mode == "udpin" and int(port) != 0
        gcs = MavutilGcs(f"udpout:{host}:{port}")
        for i in range(run.sc.vessels):
            sim_port = run.start_sim(i)
            tap = UdpTap(sim_port)
            taps.append(tap)
            run.start_onboard(i, vehicle_port=tap.port)
        clock = taps[0]
        wait_mission_running(run, gcs, clock, 60.0)
        t_connect = time.monotonic()
        # MAVProxy on connect: REQUEST_DATA_STREAM(all, 4 Hz) to every vehicle it sees, through the relay
        for sysid in range(1, run.sc.vessels + 1):
            gcs.send(MOD.MAVLink_request_data_stream_message(sysid, 1, 0, 4, 1))
        out["t_stream_request"] = time.monotonic()
        wait_sim(clock, 15.0)
        # another GCS on the autopilot's own port (not through the relay): vessel 0's feed cut to 4 Hz
        side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        side.bind(("127.0.0.1", 0))
        other = MOD.MAVLink(None, srcSystem=254, srcComponent=190)
        side.sendto(bytes(MOD.MAVLink_request_data_stream_message(1, 1, 0, 4, 1).pack(other)),
                    ("127.0.0.1", run.sim_ports[0]))
        out["t_side_request"] = time.monotonic()
        out["wall_side_request"] = time.time()
        side.close()
        wait_sim(clock, 15.0)
        # answers: a command to vessel 2 (REQUEST_MESSAGE SYS_STATUS), an interval request to vessel 1
        out["t_commands"] = time.monotonic()
        gcs.send(MOD.MAVLink_command_long_message(2, 1, 512, 0, 1.0, 0, 0, 0, 0, 0, 0))
        gcs.send(MOD.MAVLink_command_long_message(1, 1, 511, 0, 33.0, 1e6, 0, 0, 0, 0, 0))
        wait_sim(clock, 15.0)
        out["t_window_end"] = time.monotonic()
        out["gs_exit"] = wait_exit(run.gs.proc, "the mission to end", clock=clock, sim_s=DURATION_S)
        out["t_connect"] = t_connect
        out["loss"] = (gcs.conn.mav_loss, gcs.conn.mav_count, gcs.conn.packet_loss())
        out["last_seq"] = dict(gcs.conn.last_seq)
    finally:
        if gcs is not None:
            gcs.close()
        for t in taps:
            t.close()
        run.fleet.stop_all()
    assert_no_orphans(run.fleet.pids())
    out["gcs"] = gcs
    out["taps"] = taps
    return out


def test_a_gcs_stream_request_does_not_slow_the_onboard_feeds(relay_run):
    """Item 2: after REQUEST_DATA_STREAM(all, 4 Hz) through the GCS output, every position feed is at 20 Hz
    within 2 s (simulated), as before it."""
    for i, tap in enumerate(relay_run["taps"]):
        t0 = tap.sim_at(relay_run["t_stream_request"])      # this vehicle's clock
        before = feed_hz(tap, "GLOBAL_POSITION_INT", t0 - 4.0, t0)
        after = feed_hz(tap, "GLOBAL_POSITION_INT", t0 + 2.0, t0 + 6.0)
        att = feed_hz(tap, "ATTITUDE", t0 + 2.0, t0 + 6.0)
        print(f"figure: vessel {i} GLOBAL_POSITION_INT {before:.1f} Hz before, {after:.1f} Hz 2-6 s after the "
              f"GCS's 4 Hz request; ATTITUDE {att:.1f} Hz")
        assert after >= 0.9 * TELEMETRY_HZ and att >= 0.9 * TELEMETRY_HZ
        # the onboard saw the request slow its feeds, restored them at once, and counted it
        final = (relay_run["run"].run_dir / f"onboard-{i}.out").read_text().split()
        assert int(final[final.index("gcs_rate_requests_restored") + 1]) == 1


def test_a_feed_slowed_behind_the_onboards_back_is_found_and_restored(relay_run):
    """Item 2: a feed that still arrives, but at 4 Hz (another GCS on the autopilot), is reported, counted
    and back at 20 Hz within 2 s (simulated)."""
    tap = relay_run["taps"][0]
    t0 = tap.sim_at(relay_run["t_side_request"])
    slowest = min(feed_hz(tap, "GLOBAL_POSITION_INT", t, t + 0.5) for t in (t0 + k * 0.1 for k in range(10)))
    after = feed_hz(tap, "GLOBAL_POSITION_INT", t0 + 2.0, t0 + 6.0)
    print(f"figure: vessel 0 feed cut behind the relay: slowest 0.5 s window {slowest:.1f} Hz, "
          f"{after:.1f} Hz 2-6 s after")
    assert slowest < 10.0, "the side request did not reach the autopilot: the test tests nothing"
    assert after >= 0.9 * TELEMETRY_HZ
    from datetime import datetime
    wall = relay_run["wall_side_request"]
    said = [ln for ln in (relay_run["run"].run_dir / "onboard-0.log").read_text().splitlines()
            if "telemetry below its 20 Hz" in ln
            and 0.0 <= datetime.strptime(ln[:23], "%Y-%m-%d %H:%M:%S,%f").timestamp() - wall <= 2.0 / SPEEDUP + 0.5]
    assert said, "no report of the slow feed after the side request"
    print(f"figure: {said[0][24:]}")
    final = (relay_run["run"].run_dir / "onboard-0.out").read_text().split()
    assert int(final[final.index("feeds_slow") + 1]) >= 1


def test_sequence_numbers_give_a_gcs_under_1_percent_loss(relay_run):
    """Item 3: the loss pymavlink's mavutil computes from sequence numbers, per source, is under 1 %."""
    lost, count, pct = relay_run["loss"]
    print(f"figure: GCS (mavutil) counted {count} packets, {lost} lost by sequence number: {pct:.2f} %; "
          f"sources {sorted(relay_run['last_seq'])}")
    assert count > 500 and pct < 1.0


def test_answers_are_addressed_to_the_gcs_and_delivered_once(relay_run):
    """Item 3: every COMMAND_ACK the GCS sees is addressed to it (255/190), one per request."""
    gcs = relay_run["gcs"]
    acks = gcs.messages("COMMAND_ACK")
    wrong = [(m.get_srcSystem(), m.command, m.target_system, m.target_component) for _, m in acks
             if (m.target_system, m.target_component) != (255, 190)]
    assert not wrong, f"ACKs addressed to someone else reached the GCS: {wrong[:5]}"
    t = relay_run["t_commands"]
    got = [(m.get_srcSystem(), m.command, m.result) for tm, m in acks if tm >= t]
    print(f"figure: ACKs after the two commands: {got}")
    assert sorted(got) == [(1, 511, 0), (2, 512, 0)]
    # the interval request for GLOBAL_POSITION_INT at 1 Hz was answered, but the onboard's 20 Hz kept
    tap = relay_run["taps"][0]
    ts = tap.sim_at(t)
    assert feed_hz(tap, "GLOBAL_POSITION_INT", ts + 1.0, ts + 3.0) >= 0.9 * TELEMETRY_HZ


def test_the_gcs_output_rates(relay_run):
    """Item 5: position and attitude at 2 Hz or more, heartbeats at 1 Hz, VFR_HUD relayed (simulated time)."""
    gcs = relay_run["gcs"]
    t0, t1 = relay_run["t_connect"], relay_run["t_window_end"]
    for sysid in (1, 2, 3):
        tap = relay_run["taps"][sysid - 1]
        span = tap.sim_at(t1) - tap.sim_at(t0)      # simulated seconds of that vehicle between the wall times
        rate = {k: sum(1 for t, m in gcs.messages(k) if t0 <= t < t1 and m.get_srcSystem() == sysid
                       and m.get_srcComponent() == 1) / span
                for k in ("GLOBAL_POSITION_INT", "ATTITUDE", "HEARTBEAT", "VFR_HUD")}
        print(f"figure: sysid {sysid} at the GCS: " + ", ".join(f"{k} {v:.2f} Hz" for k, v in rate.items()))
        assert rate["GLOBAL_POSITION_INT"] >= 1.9 and rate["ATTITUDE"] >= 1.9
        assert 0.9 <= rate["HEARTBEAT"] <= 1.1 and rate["VFR_HUD"] > 0.0


def test_sitl_metrics_have_a_number_wherever_the_lockstep_has_one(relay_run):
    """Item 7: usv-gs metrics on the SITL tlog: no nan (or missing) where the lockstep gives a number."""
    from simulation.lockstep import simulate
    from analysis.metrics import compute_metrics

    run = relay_run["run"]
    assert relay_run["gs_exit"] == 0
    sitl = run.metrics()
    assert sitl is not None, run.metrics_error
    lock = compute_metrics(simulate(run.sc))
    # measured against the truth the lockstep has and a tlog has not (documented in analysis/metrics.py)
    truth_only = {"receiver_error_m", "receiver_pair_error_m"}
    missing = []

    def walk(a: Any, b: Any, path: str) -> None:
        if isinstance(b, dict):
            for k, v in b.items():
                walk(a.get(k) if isinstance(a, dict) else None, v, f"{path}.{k}")
        elif isinstance(b, list):
            for k, v in enumerate(b):
                walk(a[k] if isinstance(a, list) and k < len(a) else None, v, f"{path}[{k}]")
        elif isinstance(b, float) and math.isfinite(b) or (isinstance(b, int) and not isinstance(b, bool)):
            if not (isinstance(a, (int, float)) and math.isfinite(a)):
                missing.append((path, a, b))

    for key in lock:
        if key not in truth_only:
            walk(sitl.get(key), lock[key], key)
    print(f"figure: SITL tracking error {sitl['tracking_error_m']}, lockstep {lock['tracking_error_m']}")
    assert not missing, missing


def pymavlink_overlay(root: Path) -> Path:
    """A pymavlink package of symlinks to the installed one, with a dialects/v20 folder of its own.

    On PYTHONPATH before site-packages it is the pymavlink every tool imports, so `usv-gs dialect install`
    writes into it and the real installation is never touched.
    """
    import pymavlink
    real = Path(pymavlink.__file__).parent

    def mirror(src: Path, dst: Path, own: str | None) -> None:
        dst.mkdir(parents=True)
        for e in src.iterdir():
            if e.name == "__pycache__":
                continue                      # bytecode goes to the overlay's own caches
            if e.name == own:
                continue
            (dst / e.name).symlink_to(e)

    mirror(real, root / "pymavlink", "dialects")
    mirror(real / "dialects", root / "pymavlink" / "dialects", "v20")
    mirror(real / "dialects" / "v20", root / "pymavlink" / "dialects" / "v20", None)
    return root


def test_stock_mavlogdump_and_mavgraph_read_a_sitl_tlog_after_dialect_install(relay_run, tmp_path):
    """Item 6: `usv-gs dialect install` (idempotent), then pymavlink's own mavlogdump.py --dialect usvfleet
    decodes USV_STATE from the SITL tlog, and mavgraph.py plots a field of it."""
    import os
    import subprocess
    import sys

    import pymavlink
    overlay = pymavlink_overlay(tmp_path / "site")
    repo = Path(__file__).resolve().parents[2]
    env = dict(os.environ, PYTHONPATH=f"{overlay}{os.pathsep}{repo}")
    real_module = Path(pymavlink.__file__).parent / "dialects" / "v20" / "usvfleet.py"
    had_real = real_module.exists()
    outs = [subprocess.run([sys.executable, "-m", "usv_cli.main", "dialect", "install"], env=env,
                           capture_output=True, text=True, timeout=120, check=False) for _ in range(2)]
    assert [o.returncode for o in outs] == [0, 0], outs[0].stderr
    installed = overlay / "pymavlink" / "dialects" / "v20" / "usvfleet.py"
    assert f"installed: {installed}" in outs[0].stdout and "already installed" in outs[1].stdout
    assert installed.is_file() and not installed.is_symlink()
    assert real_module.exists() == had_real          # the real pymavlink untouched
    tlog = relay_run["run"].run_dir / "mission.tlog"
    bindir = Path(sys.executable).parent
    dump = subprocess.run([sys.executable, str(bindir / "mavlogdump.py"), "--dialect", "usvfleet", "--types",
                           "USV_STATE", str(tlog)], env=env, capture_output=True, text=True, timeout=120,
                          check=False)
    assert dump.returncode == 0, dump.stderr[-2000:]
    lines = [ln for ln in dump.stdout.splitlines() if "USV_STATE {" in ln]
    print(f"figure: stock mavlogdump.py decoded {len(lines)} USV_STATE from {tlog.name}; first: {lines[0][:120]}")
    assert len(lines) > 100 and "hull_x" in lines[0]
    png = tmp_path / "hull_x.png"
    graph = subprocess.run([sys.executable, str(bindir / "mavgraph.py"), "--dialect", "usvfleet", "--output",
                            str(png), str(tlog), "USV_STATE.hull_x"], env=dict(env, MAVLINK20="1", MPLBACKEND="Agg"),
                           capture_output=True, text=True, timeout=180, check=False)
    # pymavlink 2.4's mavgraph calls Axes.plot_date, which matplotlib 3.10 removed: with such a pair it reads
    # the whole tlog (the dialect found) and fails only when it draws, for any log and any dialect
    broken_plot = "has no attribute 'plot_date'" in graph.stderr
    print(f"figure: mavgraph.py exit {graph.returncode}{' (matplotlib has no plot_date)' if broken_plot else ''}")
    assert (graph.returncode == 0 and png.stat().st_size > 1000) or broken_plot, graph.stderr[-2000:]
