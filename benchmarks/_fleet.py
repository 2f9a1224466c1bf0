"""Shared pieces of the benchmarks: fleets of any size built in code, and fake vessels on 127.0.0.1.

Not a benchmark itself.  Everything here is measurement scaffolding: the
library code under test is imported, never changed.

- grid_slots / fleet_document: a scenario mapping (the same format as
  config/scenarios/*.yaml) for N vessels on a grid of slots spacing_m apart
  (>= r0 = 5 m, eq. 11), starting in formation, on a goal path past obstacles
  (the DWA on) or a straight line.
- FakeVessels: N UDP endpoints that answer a real groundstation.process.
  GroundStation as onboard processes would (USV_STATE at the state rate,
  HEARTBEAT at 1 Hz, USV_SHAPE_ACK for every announced version), and count
  what they receive, per message id.
"""
from __future__ import annotations

import math
import socket
import sys
from collections import Counter
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from usv_common.mavlink.codec import FleetCodec  # noqa: E402
from usv_common.mavlink.ids import COMPANION_COMPONENT, HEARTBEAT_MAVLINK_VERSION, MODE_GUIDED  # noqa: E402
from usv_common.messages import VesselState  # noqa: E402

# a vessel's HEARTBEAT on the fleet link (as the onboard process relays it): a boat in GUIDED
VESSEL_HEARTBEAT = (mavlink.MAV_TYPE_SURFACE_BOAT, mavlink.MAV_AUTOPILOT_INVALID, 0, MODE_GUIDED,
                    mavlink.MAV_STATE_ACTIVE, HEARTBEAT_MAVLINK_VERSION)

MSG_HEARTBEAT, MSG_GPS_GLOBAL_ORIGIN = 0, 49
MSG_USV_STRUCTURE, MSG_USV_SHAPE, MSG_USV_SHAPE_ACK, MSG_USV_STATE = 40100, 40101, 40102, 40103
SPACING_M = 6.0   # slot spacing of the benchmark grids: >= r0 = 5 m (eq. 11)


class ManualClock:
    """A clock the benchmark sets (sim time); sleeping just advances it."""

    def __init__(self, t_s: float = 0.0) -> None:
        self.t_s = t_s

    def now(self) -> float:
        return self.t_s

    def sleep(self, seconds: float) -> None:
        if seconds > 0.0:
            self.t_s += seconds


def grid_slots(n: int, spacing_m: float = SPACING_M) -> list[tuple[float, float]]:
    """n slots (x ahead, y starboard, m) on a near-square grid centred on the reference point."""
    cols = max(1, math.ceil(math.sqrt(n)))
    rows = math.ceil(n / cols)
    out = []
    for i in range(n):
        r, c = divmod(i, cols)
        out.append((-(r - (rows - 1) / 2.0) * spacing_m, (c - (cols - 1) / 2.0) * spacing_m))
    return out


def centre_slot(slots: list[tuple[float, float]]) -> int:
    """Index of the slot nearest the reference point (the vessel with the most neighbours)."""
    return min(range(len(slots)), key=lambda i: math.hypot(*slots[i]))


def in_formation(slots: list[tuple[float, float]], start_xy: tuple[float, float],
                 heading_rad: float) -> list[tuple[float, float]]:
    """Fleet-frame positions of the slots about start_xy at a heading (the eq. 4 rotation, scale 1)."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    return [(start_xy[0] + c * px - s * py, start_xy[1] + s * px + c * py) for px, py in slots]


def fleet_document(n: int, path: str = "goal", duration_s: float = 60.0, spacing_m: float = SPACING_M,
                   name: str | None = None) -> dict[str, Any]:
    """A scenario mapping for groundstation.scenario.parse_scenario.

    path "goal": start (0, 0) heading north, goal far enough north for the
    formation (its radius grows with n), one obstacle of radius 4 m on the
    course (the formation must go round it: the DWA and the route work) and
    one of radius 3 m off to the side.  path "line": straight north at 1 m/s.
    """
    slots = grid_slots(n, spacing_m)
    radius = max(math.hypot(x, y) for x, y in slots)
    poses = [[round(x, 3), round(y, 3), 0.0] for x, y in in_formation(slots, (0.0, 0.0), 0.0)]
    doc: dict[str, Any] = {
        "name": name or f"bench_{path}_{n}",
        "description": f"{n} vessels on a {spacing_m:g} m grid, {path} path (benchmark)",
        "setting": "default",
        "duration_s": float(duration_s),
        "seed": 0,
        "formation": {"shapes": {"grid": [[round(x, 3), round(y, 3)] for x, y in slots]}, "shape": "grid"},
        "vessels": {"count": n, "start": {"poses": poses}},
    }
    if path == "goal":
        body = radius + 1.0                       # + hull radius + body margin (FormationParams defaults)
        x_obs = body + 16.0
        goal_x = x_obs + body + 40.0
        doc["path"] = {"type": "goal", "start": [0.0, 0.0], "heading_deg": 0.0, "goal": [round(goal_x, 1), 0.0]}
        doc["obstacles"] = [{"x_m": round(x_obs, 1), "y_m": 1.0, "radius_m": 4.0},
                            {"x_m": round(x_obs + body + 15.0, 1), "y_m": round(-(body + 25.0), 1), "radius_m": 3.0}]
    elif path == "line":
        doc["path"] = {"type": "line", "start": [0.0, 0.0], "heading_deg": 0.0}
        doc["params"] = {"reference": {"cruise_speed_m_s": 1.0}}
    else:
        raise ValueError(f"path must be goal or line, got {path!r}")
    return doc


def fleet_scenario(n: int, path: str = "goal", duration_s: float = 60.0, spacing_m: float = SPACING_M) -> Any:
    from groundstation.scenario import parse_scenario
    return parse_scenario(fleet_document(n, path, duration_s, spacing_m), f"<bench {path} {n}>")


def msgid_of(packet: bytes) -> int:
    """Message id of a MAVLink 2 packet (-1 for anything else), read from the header only."""
    if len(packet) >= 10 and packet[0] == 0xFD:
        return packet[7] | (packet[8] << 8) | (packet[9] << 16)
    return -1


class FakeVessels:
    """N vessels' fleet endpoints, driven by the benchmark's clock, in the benchmark's thread."""

    def __init__(self, n: int, gs_addr: tuple[str, int], positions: list[tuple[float, float]],
                 state_rate_hz: float = 5.0, mod: Any = None) -> None:
        self.n = n
        self.gs_addr = gs_addr
        self.positions = positions
        self.state_period_s = 1.0 / state_rate_hz
        self.codecs = [FleetCodec(i + 1, COMPANION_COMPONENT, mod) for i in range(n)]
        self.socks = []
        for _ in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)
            self.socks.append(s)
        # stagger the vessels' publishing over one state period, as independent processes would be
        self.next_state = [i * self.state_period_s / n for i in range(n)]
        self.next_hb = [i * 1.0 / n for i in range(n)]
        self.rx_bytes: list[Counter[int]] = [Counter() for _ in range(n)]   # per vessel, by message id
        self.rx_packets: list[Counter[int]] = [Counter() for _ in range(n)]
        self.tx_bytes: Counter[int] = Counter()
        self.acked: list[int] = [-1] * n
        self.counting = False

    def step(self, t_s: float) -> None:
        """Drain every socket (acking shapes), then send what is due at t_s."""
        for i, s in enumerate(self.socks):
            while True:
                try:
                    data = s.recv(65535)
                except (BlockingIOError, InterruptedError):
                    break
                mid = msgid_of(data)
                if self.counting:
                    self.rx_bytes[i][mid] += len(data)
                    self.rx_packets[i][mid] += 1
                if mid == MSG_USV_SHAPE:
                    for m in self.codecs[i].parse(data):
                        if m.get_type() == "USV_SHAPE" and m.version > self.acked[i]:
                            self.acked[i] = int(m.version)
                    self._send(i, self.codecs[i].pack(self.codecs[i].shape_ack(self.acked[i], i)))
        for i in range(self.n):
            c = self.codecs[i]
            if t_s >= self.next_hb[i]:
                self.next_hb[i] += 1.0
                self._send(i, c.pack(c.mod.MAVLink_heartbeat_message(*VESSEL_HEARTBEAT)))
            if t_s >= self.next_state[i]:
                self.next_state[i] += self.state_period_s
                x, y = self.positions[i]
                vs = VesselState(t_s, i, i, x, y, 0.0, 0.0, x, y, 0.0, 0.0, 0, max(0, self.acked[i]), x, y, 0.0, 0.0)
                self._send(i, c.pack(c.state(vs)))

    def _send(self, i: int, packet: bytes) -> None:
        if self.counting:
            self.tx_bytes[msgid_of(packet)] += len(packet)
        self.socks[i].sendto(packet, self.gs_addr)

    def close(self) -> None:
        for s in self.socks:
            s.close()


def vm_status_kb(pid: int | str = "self") -> dict[str, int]:
    """VmRSS and VmHWM (kB) of a process from /proc."""
    out = {}
    with open(f"/proc/{pid}/status") as fh:
        for line in fh:
            k, _, v = line.partition(":")
            if k in ("VmRSS", "VmHWM"):
                out[k] = int(v.split()[0])
    return out


class StationHarness:
    """A real groundstation.process.GroundStation (real FleetSocket, udpin on 127.0.0.1, a tlog in tmp_dir)
    against FakeVessels, on a ManualClock at the ground station's rate."""

    def __init__(self, n: int, tmp_dir: Path, path: str = "goal", duration_s: float = 600.0) -> None:
        from groundstation.process import GroundStation
        from usv_common.mavlink import dialect
        from usv_common.mavlink.fleet_link import FleetSocket
        from usv_common.mavlink.tlog import TlogWriter

        self.n = n
        self.sc = fleet_scenario(n, path, duration_s)
        mod = dialect.load()
        self.fleet = FleetSocket("udpin:127.0.0.1:0", mod)
        self.tlog = TlogWriter(tmp_dir / f"bench-{n}.tlog")
        self.clock = ManualClock()
        self.gs = GroundStation(self.sc, self.fleet, self.clock, self.sc.origin, self.tlog, wait_timeout_s=120.0)
        self.dt_s = self.gs.loop.period_s
        xy = [(x, y) for x, y, _ in self.sc.start_poses()]
        self.fakes = FakeVessels(n, self.fleet.sock.getsockname()[:2], xy, self.sc.params.link.state_rate_hz, mod)
        self.k = 0

    @property
    def t_s(self) -> float:
        return self.k * self.dt_s

    def vessels_step(self) -> None:
        self.fakes.step(self.t_s)

    def gs_tick(self) -> bool:
        self.clock.t_s = self.t_s
        ok = self.gs.tick(self.t_s)
        self.k += 1
        return ok

    def until_running(self, max_ticks: int = 1200) -> int:
        """Tick (vessels, then ground station) until the mission runs; returns the ticks it took."""
        start = self.k
        while self.gs.phase != "running":
            if self.k - start > max_ticks:
                raise RuntimeError(f"{self.n} fake vessels: mission not started after {max_ticks} ticks "
                                   f"(phase {self.gs.phase}, result {self.gs.result!r})")
            self.vessels_step()
            self.gs_tick()
        return self.k - start

    def close(self) -> None:
        self.tlog.close()
        self.fleet.close()
        self.fakes.close()


def code_version() -> str:
    """The commit measured, and the library files with uncommitted changes (read-only git; no index refresh)."""
    import os
    import subprocess
    env = dict(os.environ, GIT_OPTIONAL_LOCKS="0")
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, env=env, timeout=10).stdout.strip()
        st = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                            capture_output=True, text=True, env=env, timeout=10).stdout.splitlines()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    dirty = sorted(line[3:] for line in st if not line[3:].startswith("benchmarks/"))
    return head + (f" + uncommitted changes in {', '.join(dirty)}" if dirty else "")


def machine() -> str:
    import os
    import platform
    model = ""
    try:
        with open("/proc/cpuinfo") as fh:
            model = next((line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")), "")
    except OSError:
        pass
    return f"{os.cpu_count()} x {model or platform.processor() or '?'}, Python {platform.python_version()}"


def print_header() -> None:
    print(f"code_version: {code_version()}")
    print(f"machine: {machine()}")
