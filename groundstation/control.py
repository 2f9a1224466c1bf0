"""The ground station's local control link, for the operator's CLI.

A running `usv-gs run` binds a MAVLink UDP port on 127.0.0.1 (the OS picks it)
and registers itself in a per-user folder (``$XDG_RUNTIME_DIR/usv-gs`` or
``/tmp/usv-gs-UID``) as ``NAME.json`` with its pid and port, so several
ground stations on one machine are told apart by name.  The CLI sends a
USV_COMMAND and waits for USV_COMMAND_ACK (and, for status, the mission and
vessel messages that follow it).
"""
from __future__ import annotations

import json
import math
import os
import socket
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from usv_common.mavlink import dialect
from usv_common.mavlink.codec import decode_state

CMD_STATUS, CMD_SHAPE, CMD_SCALE, CMD_GOTO, CMD_GOTO_LATLON, CMD_HOLD, CMD_RESUME, CMD_ABORT = range(1, 9)
CLI_SYSID, CLI_COMPID = 255, 190


class NoGroundStation(Exception):
    """No ground station answered (exit code 3)."""


class Ambiguous(Exception):
    """Several ground stations run; the operator must name one (exit code 2)."""


def registry_dir() -> Path:
    base = os.environ.get("XDG_RUNTIME_DIR")
    return Path(base) / "usv-gs" if base else Path(tempfile.gettempdir()) / f"usv-gs-{os.getuid()}"


def pid_alive(pid: int) -> bool:
    """Is a process with this pid running (or at least present)?"""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def register(name: str, port: int, run_dir: Path) -> Path:
    d = registry_dir()
    d.mkdir(parents=True, exist_ok=True, mode=0o700)
    path = d / f"{name}.json"
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"name": name, "pid": os.getpid(), "port": port, "run_dir": str(run_dir)}))
    os.replace(tmp, path)
    return path


def unregister(path: Path) -> None:
    try:
        path.unlink()
    except FileNotFoundError:
        pass


def running() -> list[dict[str, Any]]:
    """Registered ground stations whose process is alive (stale entries are removed)."""
    out = []
    d = registry_dir()
    if not d.exists():
        return out
    for f in sorted(d.glob("*.json")):
        try:
            doc = json.loads(f.read_text())
        except (OSError, ValueError):
            continue
        if pid_alive(int(doc.get("pid", -1))):
            out.append(doc)
        else:
            unregister(f)
    return out


def find(name: str | None) -> dict[str, Any]:
    gss = running()
    if name is not None:
        for g in gss:
            if g["name"] == name:
                return g
        raise NoGroundStation(f"no ground station named {name!r} is running"
                              + (f" (running: {', '.join(g['name'] for g in gss)})" if gss else ""))
    if not gss:
        raise NoGroundStation("no ground station is running on this machine")
    if len(gss) > 1:
        raise Ambiguous("several ground stations are running: " + ", ".join(g["name"] for g in gss)
                        + "; choose one with --gs NAME")
    return gss[0]


@dataclass
class Reply:
    ok: bool
    text: str
    status: dict[str, Any] | None = None


def send_command(port: int, command: int, param1: float = 0.0, param2: float = 0.0, lat: float = 0.0,
                 lon: float = 0.0, text: str = "", timeout_s: float = 3.0) -> Reply:
    """Send one command to the ground station on 127.0.0.1:port and wait for its answer."""
    mod = dialect.load()
    mav = mod.MAVLink(None, srcSystem=CLI_SYSID, srcComponent=CLI_COMPID)
    rx = mod.MAVLink(None)
    rx.robust_parsing = True
    seq = int(time.monotonic() * 1000) & 0xFFFF
    msg = mod.MAVLink_usv_command_message(seq, command, param1, param2, int(round(lat * 1e7)),
                                          int(round(lon * 1e7)), text.encode("ascii", "replace")[:16])
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.1)
    status: dict[str, Any] = {"vessels": {}, "links": {}}
    ack = None
    try:
        sock.sendto(bytes(msg.pack(mav)), ("127.0.0.1", port))
        deadline = time.monotonic() + timeout_s
        settle = None
        while time.monotonic() < deadline and (settle is None or time.monotonic() < settle):
            try:
                data, _ = sock.recvfrom(65535)
            except socket.timeout:
                continue
            except OSError:
                continue
            for m in rx.parse_buffer(data) or []:
                rx.buf, rx.buf_index = bytearray(), 0
                kind = m.get_type()
                if kind == "USV_COMMAND_ACK" and m.seq == seq:
                    ack = m
                    # status data follows the ack: listen a little longer
                    settle = time.monotonic() + (0.3 if command == CMD_STATUS else 0.0)
                elif kind == "USV_MISSION_STATUS":
                    status["mission"] = {"time_s": m.time_s, "goal_distance_m": None if math.isnan(m.goal_distance)
                                         else m.goal_distance, "scale": m.scale, "shape_version": m.shape_version,
                                         "phase": m.phase, "mission": m.mission, "vessels": m.vessels,
                                         "shape": _text(m.shape)}
                elif kind == "USV_VESSEL_LINK":
                    status["links"][m.vessel] = {"age_s": m.age_s, "state_age_s": m.state_age_s, "lost": bool(m.lost),
                                                 "mode": None if m.mode == 255 else m.mode, "armed": bool(m.armed)}
                elif kind == "USV_STATE":
                    vs = decode_state(m)
                    if vs is not None:
                        status["vessels"][vs.vessel] = vs
                elif kind == "USV_SHAPE":
                    status.setdefault("shape_chunks", []).append(m)
    finally:
        sock.close()
    if ack is None:
        raise NoGroundStation(f"no answer from the ground station on 127.0.0.1:{port} within {timeout_s:.0f} s")
    return Reply(ack.result == 0, _text(ack.text), status if command == CMD_STATUS else None)


def _text(v: Any) -> str:
    s = v if isinstance(v, str) else bytes(v).decode("ascii", "replace")
    return s.rstrip("\x00")
