"""Onboard CPU per tick of the real loop code, against the pymavlink codec floor.

Run: .venv/bin/python benchmarks/bench_onboard.py [--ticks 2000] [--paced-ticks 160] [--real-s 6]

Part 1 (in this process, sim time): an onboard.process.Onboard with its real
VehicleLink (pymavlink udpout) and FleetSocket (udpout), talking to a fake
autopilot and a fake ground station on 127.0.0.1 sockets driven by this
thread.  Before each tick the fakes send what would have arrived in the last
50 ms: GLOBAL_POSITION_INT and ATTITUDE (20 Hz) and HEARTBEAT (1 Hz, GUIDED,
armed) from the autopilot; USV_STRUCTURE (10 Hz, mission RUNNING) and the
N-1 neighbours' USV_STATE (5 Hz each, staggered) from the ground station.
Only Onboard.tick(now) is timed (time.thread_time_ns): receive + decode on
both links, the inbox, node_step (virtual leader, tracking, hull safety),
encoding and sending SET_POSITION_TARGET_LOCAL_NED and the vessel's USV_STATE
(5 Hz) and HEARTBEATs.  The vessel is the one nearest the centre of a 6 m grid,
so it has the most neighbours in reach.  The first 2 s (shape announcement,
link set-up) are not counted.

The floor, in the same run: exactly the datagrams that reached the onboard
decoded with a bare pymavlink parser (parse_buffer), and exactly the messages
it sent constructed and packed (pymavlink message class + pack), per tick.

Two pacings: "hot" runs the ticks back to back (warm caches: a lower bound);
"paced" runs them at 20 Hz of wall time with the floor of each tick half a
period later, so both start from an idle CPU as the real loop does (on this
VM that costs several times the hot figure).  The targets are judged on the
paced figures.  "signed" runs turn MAVLink 2 signing on for the fleet link
(the onboard's FleetSocket with a key checks every packet and its codec signs;
the floor then uses pymavlink's own signing and checking), as usv-sitl does
by default.

Part 2 (a real `usv-onboard` process, wall clock): the same feed at 20 Hz in
real time for --real-s seconds; its CPU (utime + stime from /proc) over the
window, its own loop counters (the final stdout line) and its resident
memory, as this machine runs it and with the dialect's bytecode cached.
Targets (issue 7): <= 1 % of a core for 3 vessels, <= 5 % for 50, <= 3x the
codec floor, RSS < 80 MB.
"""
from __future__ import annotations

import argparse
import gc
import importlib.metadata
import importlib.util
import logging
import math
import os
import py_compile
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _fleet  # noqa: E402

import yaml  # noqa: E402

from onboard.node import NodeConfig  # noqa: E402
from onboard.process import Onboard  # noqa: E402
from onboard.vehicle import VehicleLink  # noqa: E402
from usv_common.geo import Origin  # noqa: E402
from usv_common.mavlink import dialect  # noqa: E402
from usv_common.mavlink.codec import FleetCodec  # noqa: E402
from usv_common.mavlink.fleet_link import FleetSocket  # noqa: E402
from usv_common.mavlink.ids import (COMPANION_COMPONENT, GS_COMPONENT, GS_SYSID,  # noqa: E402
                                    HEARTBEAT_MAVLINK_VERSION, MODE_GUIDED)
from usv_common.mavlink.parser import reset_parser  # noqa: E402
from usv_common.mavlink.signing import enable_signing, signing_timestamp  # noqa: E402
from usv_common.messages import MissionState, ShapeAnnouncement, StructureBroadcast, VesselState  # noqa: E402
from usv_common.virtual_structure import Shape, StructureFrame  # noqa: E402

SIZES = (3, 12, 50)
RATE_HZ = 20.0
DT_S = 1.0 / RATE_HZ
WARMUP_TICKS = 40
SPEED_M_S = 1.0
ORIGIN = Origin(-35.363261, 149.165230, 584.0)
GS_COMP = GS_COMPONENT


def pct(values: list[float], q: float) -> float:
    v = sorted(values)
    return v[min(len(v) - 1, int(q * len(v)))]


class Feed:
    """The fake autopilot and ground station of one onboard vessel (this thread, 127.0.0.1)."""

    def __init__(self, n: int, mod: Any, key: bytes | None = None) -> None:
        self.n = n
        self.mod = mod
        self.slots = _fleet.grid_slots(n)
        self.me = _fleet.centre_slot(self.slots)
        self.veh = self._sock()
        self.gs = self._sock()
        self.veh_peer: tuple[str, int] | None = None
        self.gs_peer: tuple[str, int] | None = None
        self.veh_mav = mod.MAVLink(None, srcSystem=self.me + 1, srcComponent=1)
        self.gs_codec = FleetCodec(GS_SYSID, GS_COMP, mod)
        self.nb_codecs = {j: FleetCodec(j + 1, COMPANION_COMPONENT, mod) for j in range(n) if j != self.me}
        if key is not None:   # every sender on the fleet link signs (its own stream: link 0, its ids)
            for c in [self.gs_codec, *self.nb_codecs.values()]:
                enable_signing(c.mav, key)
        self.ann = ShapeAnnouncement(1, Shape("grid", tuple(self.slots)), tuple(range(n)))
        self.acked = False
        self.next_announce = 0.0
        self.fed: list[tuple[str, bytes]] = []    # (link, datagram) sent to the onboard since the last take()
        self.sent: list[tuple[str, bytes]] = []   # (link, datagram) the onboard sent since the last take()

    @staticmethod
    def _sock() -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
        return s

    def ports(self) -> tuple[int, int]:
        return self.veh.getsockname()[1], self.gs.getsockname()[1]

    def frame(self, t: float) -> StructureFrame:
        return StructureFrame(SPEED_M_S * t, 0.0, SPEED_M_S, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)

    def slot_xy(self, j: int, t: float) -> tuple[float, float]:
        return SPEED_M_S * t + self.slots[j][0], self.slots[j][1]

    def _to_veh(self, msg: Any) -> None:
        data = bytes(msg.pack(self.veh_mav))
        if self.veh_peer is not None:
            self.veh.sendto(data, self.veh_peer)
            self.fed.append(("veh", data))

    def _to_fleet(self, data: bytes) -> None:
        if self.gs_peer is not None:
            self.gs.sendto(data, self.gs_peer)
            self.fed.append(("gs", data))

    def feed(self, k: int, t: float, t_boot_ms: int) -> None:
        """What arrives at the onboard during the 50 ms before tick k (sim time t)."""
        x, y = self.slot_xy(self.me, t)
        lat, lon = ORIGIN.to_global(x, y)
        m = self.mod
        if k % int(RATE_HZ) == 0:
            self._to_veh(m.MAVLink_heartbeat_message(                          # GUIDED, armed
                m.MAV_TYPE_SURFACE_BOAT, m.MAV_AUTOPILOT_ARDUPILOTMEGA,
                m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | m.MAV_MODE_FLAG_SAFETY_ARMED, MODE_GUIDED,
                m.MAV_STATE_ACTIVE, HEARTBEAT_MAVLINK_VERSION))
        self._to_veh(m.MAVLink_global_position_int_message(t_boot_ms, int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                           0, 0, int(SPEED_M_S * 100), 0, 0, 0))
        self._to_veh(m.MAVLink_attitude_message(t_boot_ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        g = self.gs_codec
        if not self.acked and t >= self.next_announce:
            self.next_announce = t + 0.5
            self._to_fleet(g.pack(g.origin(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)))
            for sm in g.shape(self.ann):
                self._to_fleet(g.pack(sm))
        if k % 2 == 0:   # 10 Hz
            self._to_fleet(g.pack(g.structure(StructureBroadcast(t, MissionState.RUNNING, 1, self.frame(t)))))
        for j, c in self.nb_codecs.items():
            if (k + j) % 4 == 0:   # 5 Hz each, staggered
                hx, hy = self.slot_xy(j, t)
                vs = VesselState(t, j, j, hx, hy, SPEED_M_S, 0.0, hx, hy, 0.0, SPEED_M_S, 0, 1, hx, hy, SPEED_M_S, 0.0)
                self._to_fleet(c.pack(c.state(vs)))

    def drain(self) -> None:
        """Collect what the onboard sent; learn its addresses; note shape acks."""
        for s, which in ((self.veh, "veh"), (self.gs, "gs")):
            while True:
                try:
                    data, addr = s.recvfrom(65535)
                except (BlockingIOError, InterruptedError):
                    break
                if which == "veh":
                    self.veh_peer = addr
                else:
                    self.gs_peer = addr
                    if _fleet.msgid_of(data) == _fleet.MSG_USV_SHAPE_ACK:
                        self.acked = True
                self.sent.append((which, data))

    def take(self) -> tuple[list[tuple[str, bytes]], list[tuple[str, bytes]]]:
        fed, sent = self.fed, self.sent
        self.fed, self.sent = [], []
        return fed, sent

    def close(self) -> None:
        self.veh.close()
        self.gs.close()


class Floor:
    """The codec floor of one tick: decode the same datagrams with a bare parser, build and pack the same messages."""

    def __init__(self, mod: Any, key: bytes | None = None) -> None:
        # per link a parser and a packer; with a key, the fleet link's are pymavlink's own signing
        self.rx = {"veh": mod.MAVLink(None), "gs": mod.MAVLink(None)}
        self.tx = {"veh": mod.MAVLink(None, srcSystem=2, srcComponent=COMPANION_COMPONENT),
                   "gs": mod.MAVLink(None, srcSystem=2, srcComponent=COMPANION_COMPONENT)}
        for m in self.rx.values():
            m.robust_parsing = True
        if key is not None:
            self.rx["gs"].signing.secret_key = key
            tx = self.tx["gs"].signing
            tx.secret_key, tx.link_id, tx.sign_outgoing = key, 0, True
            tx.timestamp = signing_timestamp(time.time())
        self.decoder = mod.MAVLink(None)   # no key: reads signed packets without checking them

    def prepare(self, sent: list[tuple[str, bytes]]) -> list[tuple[str, type, list[Any]]]:
        """The messages the onboard sent, as (link, class, constructor arguments) (not timed)."""
        out = []
        for link, data in sent:
            for m in self.decoder.parse_buffer(data) or []:
                out.append((link, type(m), [getattr(m, f) for f in m.fieldnames]))
            reset_parser(self.decoder)
        return out

    def run(self, fed: list[tuple[str, bytes]], out: list[tuple[str, type, list[Any]]]) -> float:
        """CPU microseconds of decoding fed and encoding out."""
        rx, tx = self.rx, self.tx
        c0 = time.thread_time_ns()
        for link, data in fed:
            p = rx[link]
            p.parse_buffer(data)
            reset_parser(p)
        for link, cls, args in out:
            cls(*args).pack(tx[link])
        return (time.thread_time_ns() - c0) / 1e3


def run_inprocess(n: int, ticks: int, mod: Any, paced: bool, key: bytes | None = None) -> dict[str, Any]:
    """Ticks of a real Onboard against the fakes; paced: at 20 Hz wall time, the floor of each
    tick run half a period later (both after an idle gap, as in the real loop); else back to back.
    key: MAVLink 2 signing on the fleet link (as usv-onboard with a key_file), else unsigned."""
    feed = Feed(n, mod, key)
    vport, gport = feed.ports()
    clock = _fleet.ManualClock()
    vehicle = VehicleLink(f"udpout:127.0.0.1:{vport}", feed.me + 1)
    fleet = FleetSocket(f"udpout:127.0.0.1:{gport}", mod, key=key)
    ob = Onboard(NodeConfig(feed.me), vehicle, fleet, clock, 5.0, 20.0)
    if key is not None:
        fleet.sign_outgoing(ob.codec.mav)
    fl = Floor(mod, key)
    tick_us: list[float] = []
    floor_us: list[float] = []
    fed_count = 0
    gc.collect()
    w0 = time.monotonic()

    def pace(at_s: float) -> None:
        if paced:
            d = w0 + at_s - time.monotonic()
            if d > 0:
                time.sleep(d)

    for k in range(ticks):
        t = k * DT_S
        clock.t_s = t
        feed.feed(k, t, int(t * 1000))
        pace(t)
        c0 = time.thread_time_ns()
        ob.tick(t)
        c1 = time.thread_time_ns()
        feed.drain()
        fed, sent = feed.take()
        if k >= WARMUP_TICKS:
            tick_us.append((c1 - c0) / 1e3)
            out = fl.prepare(sent)
            pace(t + 0.5 * DT_S)
            floor_us.append(fl.run(fed, out))
            fed_count += len(fed)
    counters = ob.counters
    measured = ticks - WARMUP_TICKS
    vehicle.close()
    fleet.close()
    feed.close()
    return {
        "n": n, "me": feed.me, "tick_us": tick_us, "floor_us": floor_us,
        "neighbours": len(ob.inbox.neighbours), "commands_sent": counters.commands_sent,
        "states_sent": counters.states_sent, "rejected": dict(ob.inbox.rejected), "ticks": measured,
        "fed_per_tick": fed_count / measured, "active": ob.state.target_xy is not None,
        "mode_requests": counters.mode_requests,
        "signing_rejected": fleet.counters.rx_rejected_signing if key is not None else 0,
    }


# ---------------------------------------------------------------- part 2: the real process
def proc_cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as fh:
        f = fh.read().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def bytecode_cache(tmp: Path) -> dict[str, str]:
    """An environment whose USV_MAVLINK_DIR holds the generated dialect with its .pyc beside it.

    This machine sets PYTHONDONTWRITEBYTECODE=1, so every process compiles the
    1.8 MB generated module from source; with the bytecode cached (what an
    ordinary install gets after the first run) it is only unmarshalled.
    """
    src = dialect.generated_path()
    dst = tmp / "mavlink" / src.parent.name / src.name
    dst.parent.mkdir(parents=True)
    shutil.copy2(src, dst)
    py_compile.compile(str(dst), cfile=importlib.util.cache_from_source(str(dst)), doraise=True)
    env = dict(os.environ)
    env["USV_MAVLINK_DIR"] = str(tmp / "mavlink")
    return env


def run_real(n: int, seconds: float, mod: Any, tmp: Path, env: dict[str, str] | None = None) -> dict[str, Any]:
    feed = Feed(n, mod)
    vport, gport = feed.ports()
    cfg = tmp / f"onboard-{n}.yaml"
    cfg.write_text(yaml.safe_dump({"vessel": feed.me, "vehicle": f"udpout:127.0.0.1:{vport}",
                                   "fleet": f"udpout:127.0.0.1:{gport}", "setting": "default"}))
    settle_s = 2.5
    total_s = settle_s + seconds + 1.0
    proc = subprocess.Popen([sys.executable, "-m", "onboard.cli", str(cfg), "--duration", f"{total_s:.1f}", "-q"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=str(_fleet.ROOT), env=env)
    try:
        # wait until it is up (it sends its vehicle heartbeat on its first tick)
        deadline = time.monotonic() + 30.0
        while feed.veh_peer is None and time.monotonic() < deadline and proc.poll() is None:
            feed.drain()
            time.sleep(0.01)
        t0 = time.monotonic()
        k = 0
        cpu0 = cpu1 = None
        t_cpu0 = t_cpu1 = 0.0
        rss: dict[str, int] = {}
        while proc.poll() is None:
            t = k * DT_S
            now = time.monotonic() - t0
            if t > now:
                time.sleep(t - now)
            feed.feed(k, t, int(t * 1000))
            feed.drain()
            feed.take()
            if cpu0 is None and t >= settle_s:
                cpu0, t_cpu0 = proc_cpu_s(proc.pid), time.monotonic()
            if cpu1 is None and t >= settle_s + seconds:
                cpu1, t_cpu1 = proc_cpu_s(proc.pid), time.monotonic()
                rss = _fleet.vm_status_kb(proc.pid)
            k += 1
            if t > total_s + 5.0:
                break
        out, err = proc.communicate(timeout=10.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        feed.close()
    line = next((x for x in out.splitlines() if x.startswith("usv-onboard vessel")), "")
    fields = line.split()
    vals = {fields[i]: fields[i + 1] for i in range(4, len(fields) - 1, 2)} if line else {}
    res = {"n": n, "line": line, "rss_kb": rss, "err": err.strip()[-300:]}
    if cpu0 is not None and cpu1 is not None:
        res["cpu_fraction"] = (cpu1 - cpu0) / (t_cpu1 - t_cpu0)
        res["window_s"] = t_cpu1 - t_cpu0
    if vals:
        ticks = int(vals["ticks"])
        res["overrun_fraction"] = int(vals["overruns"]) / max(1, ticks)
        res["lateness_p99_ms"] = float(vals["lateness_p99_ms"])
        res["busy_fraction"] = float(vals["busy_s"]) / (ticks * DT_S) if ticks else math.nan
    return res


def report(prefix: str, r: dict[str, Any]) -> tuple[float, float]:
    mean = sum(r["tick_us"]) / len(r["tick_us"])
    fmean = sum(r["floor_us"]) / len(r["floor_us"])
    print(f"{prefix}_tick_cpu_mean_us: {mean:.0f}")
    print(f"{prefix}_tick_cpu_p99_us: {pct(r['tick_us'], 0.99):.0f}")
    print(f"{prefix}_core_fraction_at_20Hz_pct: {100 * mean * 1e-6 * RATE_HZ:.2f}")
    print(f"{prefix}_codec_floor_mean_us: {fmean:.0f}")
    print(f"{prefix}_codec_floor_p99_us: {pct(r['floor_us'], 0.99):.0f}")
    print(f"{prefix}_ratio_to_codec_floor: {mean / fmean:.2f}")
    return mean, fmean


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=2000, help="back-to-back ticks per fleet size (2 s warm-up excluded)")
    ap.add_argument("--paced-ticks", type=int, default=160, help="20 Hz wall-clock ticks per fleet size (0: skip)")
    ap.add_argument("--real-s", type=float, default=6.0, help="measured seconds of the real process per run (0: skip)")
    args = ap.parse_args()
    _fleet.print_header()
    logging.disable(logging.INFO)
    mod: Any = dialect.load()   # Any: the CRC swap below rebinds one of its functions
    try:
        fc = importlib.metadata.version("fastcrc")
    except importlib.metadata.PackageNotFoundError:
        fc = None
    print(f"fastcrc_installed: {'yes ' + fc if fc else 'no'}")
    print(f"fastcrc_used_by_dialect: {'yes' if getattr(mod, 'mcrf4xx', None) is not None else 'no (pure-Python CRC)'}")
    print(f"pymavlink_version: {importlib.metadata.version('pymavlink')}")
    print(f"PYTHONDONTWRITEBYTECODE: {os.environ.get('PYTHONDONTWRITEBYTECODE', '')!r}")
    key = bytes(range(32))
    run_inprocess(3, 100, mod, False)   # warm-up: imports, caches
    run_inprocess(3, 100, mod, False, key)
    hot = {n: run_inprocess(n, args.ticks, mod, False) for n in SIZES}
    hot_signed = {n: run_inprocess(n, args.ticks, mod, False, key) for n in SIZES}
    print(f"hot_ticks_measured_per_size: {hot[SIZES[0]]['ticks']} (back to back: warm caches, a lower bound)")
    for n in SIZES:
        r = hot[n]
        report(f"hot_vessels_{n}", r)
        print(f"hot_vessels_{n}_datagrams_in_per_tick: {r['fed_per_tick']:.2f}")
        print(f"hot_vessels_{n}_check: vessel {r['me']} neighbours_known={r['neighbours']} active={r['active']} "
              f"commands_sent={r['commands_sent']} states_sent={r['states_sent']} "
              f"mode_requests={r['mode_requests']} rejected={r['rejected'] or 0}")
    for n in SIZES:   # MAVLink 2 signing on the fleet link: the onboard checks and signs; the floor is pymavlink's
        r = hot_signed[n]
        report(f"hot_signed_vessels_{n}", r)
        print(f"hot_signed_vessels_{n}_check: neighbours_known={r['neighbours']} active={r['active']} "
              f"signing_rejected={r['signing_rejected']}")
    # the same floor with pymavlink's pure-Python CRC: what a companion computer without fastcrc pays
    if getattr(mod, "mcrf4xx", None) is not None:
        fast = mod.x25crc
        try:
            mod.x25crc = mod._x25crc_slow
            slow = run_inprocess(50, 400, mod, False)
        finally:
            mod.x25crc = fast
        print(f"hot_vessels_50_without_fastcrc_tick_cpu_mean_us: {sum(slow['tick_us']) / len(slow['tick_us']):.0f}")
        slow_floor_us = sum(slow['floor_us']) / len(slow['floor_us'])
        print(f"hot_vessels_50_without_fastcrc_codec_floor_mean_us: {slow_floor_us:.0f}")
    paced: dict[int, dict[str, Any]] = {}
    if args.paced_ticks > WARMUP_TICKS:
        paced = {n: run_inprocess(n, args.paced_ticks + WARMUP_TICKS, mod, True) for n in SIZES}
        print(f"paced_ticks_measured_per_size: {paced[SIZES[0]]['ticks']} (20 Hz wall clock, idle between ticks "
              f"as in the real loop)")
        for n in SIZES:
            report(f"paced_vessels_{n}", paced[n])
        for n in (3, 50):
            report(f"paced_signed_vessels_{n}", run_inprocess(n, args.paced_ticks + WARMUP_TICKS, mod, True, key))
    me = _fleet.vm_status_kb()
    print(f"bench_process_rss_MB: {me['VmRSS'] / 1024:.1f} "
          f"(peak {me['VmHWM'] / 1024:.1f}; this process, with the fakes)")
    real: dict[str, dict[str, Any]] = {}
    if args.real_s > 0:
        with tempfile.TemporaryDirectory(prefix="bench_onboard_") as tmp:
            pyc_env = bytecode_cache(Path(tmp))
            for label, n, env in (("3", 3, None), ("50", 50, None), ("50_bytecode_cached", 50, pyc_env)):
                r = run_real(n, args.real_s, mod, Path(tmp), env)
                real[label] = r
                if "cpu_fraction" not in r:
                    print(f"real_vessels_{label}_error: {r['err'] or 'no measurement'}")
                    continue
                print(f"real_vessels_{label}_core_fraction_pct: {100 * r['cpu_fraction']:.2f} "
                      f"(usv-onboard process, utime+stime over {r['window_s']:.1f} s wall, 10 ms clock ticks)")
                print(f"real_vessels_{label}_rss_MB: {r['rss_kb'].get('VmRSS', 0) / 1024:.1f} "
                      f"(peak {r['rss_kb'].get('VmHWM', 0) / 1024:.1f})")
                if "overrun_fraction" in r:
                    print(f"real_vessels_{label}_overrun_fraction: {r['overrun_fraction']:.4f}")
                    print(f"real_vessels_{label}_lateness_p99_ms: {r['lateness_p99_ms']:.2f}")
                    print(f"real_vessels_{label}_busy_fraction_wall_pct: {100 * r['busy_fraction']:.2f}")
    src = paced or hot
    kind = "paced" if paced else "hot"
    m3 = sum(src[3]["tick_us"]) / len(src[3]["tick_us"])
    m50 = sum(src[50]["tick_us"]) / len(src[50]["tick_us"])
    worst_ratio = max(sum(r["tick_us"]) / sum(r["floor_us"]) for r in src.values())
    print(f"target_3_le_1pct_core: {'PASS' if m3 * 1e-6 * RATE_HZ <= 0.01 else 'FAIL'} "
          f"({kind} {100 * m3 * 1e-6 * RATE_HZ:.2f} %)")
    print(f"target_50_le_5pct_core: {'PASS' if m50 * 1e-6 * RATE_HZ <= 0.05 else 'FAIL'} "
          f"({kind} {100 * m50 * 1e-6 * RATE_HZ:.2f} %)")
    print(f"target_le_3x_codec_floor: {'PASS' if worst_ratio <= 3.0 else 'FAIL'} ({kind}, worst {worst_ratio:.2f}x)")
    for label, r in real.items():
        if r.get("rss_kb"):
            peak = r["rss_kb"].get("VmHWM", 0) / 1024
            print(f"target_rss_lt_80MB_{label}: {'PASS' if peak < 80.0 else 'FAIL'} (usv-onboard peak {peak:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
