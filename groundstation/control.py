"""The ground station's local control link, for the operator's CLI.

A running `usv-gs run` binds a MAVLink UDP port on 127.0.0.1 (the OS picks it)
and registers itself in a per-user folder (``$XDG_RUNTIME_DIR/usv-gs`` or
``/tmp/usv-gs-UID``) as ``NAME.json`` with its pid and port, so several
ground stations on one machine are told apart by name.  The CLI sends a
USV_COMMAND and waits for USV_COMMAND_ACK (and, for status, the mission and
vessel messages that follow it).

Against other local users: the folder must be ours and mode 0700 (else
refused, RegistryRefused), each entry ours and 0600 (else skipped with a
warning), and each entry holds a per-run random 32-byte key.  Every command
is MAVLink 2 signed with that key; the ground station's control socket drops
(and counts) anything unsigned, wrongly signed or replayed.  Root can read the
key and is not kept out.
"""
from __future__ import annotations

import json
import logging
import math
import os
import re
import secrets
import socket
import stat
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from groundstation.airtime_report import airtime_text_id, parse_airtime_chunks
from usv_common.errors import UsvError
from usv_common.mavlink import dialect
from usv_common.mavlink.codec import decode_state
from usv_common.mavlink.ids import CLI_COMPID, CLI_SYSID, UsvCommand
from usv_common.mavlink.parser import reset_parser

log = logging.getLogger(__name__)

CMD_STATUS, CMD_SHAPE, CMD_SCALE, CMD_GOTO, CMD_GOTO_LATLON, CMD_HOLD, CMD_RESUME, CMD_ABORT, CMD_RELEASE = (
    UsvCommand.STATUS, UsvCommand.SHAPE, UsvCommand.SCALE, UsvCommand.GOTO, UsvCommand.GOTO_LATLON, UsvCommand.HOLD,
    UsvCommand.RESUME, UsvCommand.ABORT, UsvCommand.RELEASE)
CONTROL_LINK_ID = 0
CONTROL_KEY_LEN = 32
REGISTRY_DIR_MODE = 0o700
ENTRY_MODE = 0o600
MAX_ENTRY_BYTES = 4096
GOAL_MAX_M = 1e5          # the ground station refuses goals farther than this from the origin (m)
_NAME_CHARS = re.compile(r"[^A-Za-z0-9_.-]")


class NoGroundStation(UsvError):
    """No ground station answered (exit code 3)."""


class Ambiguous(UsvError):
    """Several ground stations run; the operator must name one (exit code 2)."""


class RegistryRefused(UsvError):
    """The registry folder is not safe to use: another user's, or open to others (exit code 1)."""


def registry_dir() -> Path:
    base = os.environ.get("XDG_RUNTIME_DIR")
    return Path(base) / "usv-gs" if base else Path(tempfile.gettempdir()) / f"usv-gs-{os.getuid()}"


def _private(st: os.stat_result, path: Path, what: str, mode: int) -> str | None:
    """Why path (lstat st) is not ours alone, or None."""
    kind_ok = stat.S_ISDIR(st.st_mode) if what == "folder" else stat.S_ISREG(st.st_mode)
    if stat.S_ISLNK(st.st_mode) or not kind_ok:
        return f"{path}: the registry {what} is not a plain {what} (a link or another kind of file)"
    if st.st_uid != os.getuid():
        return (f"{path}: the registry {what} belongs to uid {st.st_uid}, not to us (uid {os.getuid()}); another "
                f"user may have made it to catch our commands: remove it or set XDG_RUNTIME_DIR")
    if stat.S_IMODE(st.st_mode) & 0o077:
        return (f"{path}: the registry {what} has mode {stat.S_IMODE(st.st_mode):04o}, open to other users; "
                f"it must be {mode:04o} (chmod {mode:o} {path})")
    return None


def secure_registry(create: bool) -> Path | None:
    """The registry folder after checking it is ours and 0700 (made so if create); None if absent.

    Raises RegistryRefused when it belongs to another user, is a link, or is open to group or others.
    """
    d = registry_dir()
    if create:
        d.parent.mkdir(parents=True, exist_ok=True, mode=REGISTRY_DIR_MODE)
        try:
            os.mkdir(d, REGISTRY_DIR_MODE)     # the umask can only take bits away
        except FileExistsError:
            pass
        except OSError as exc:
            raise RegistryRefused(f"{d}: cannot create the registry folder: {exc.strerror}") from None
    try:
        st = os.lstat(d)
    except FileNotFoundError:
        return None
    why = _private(st, d, "folder", REGISTRY_DIR_MODE)
    if why is not None:
        raise RegistryRefused(why)
    return d


def new_control_key() -> bytes:
    """A per-run key for signing the control link (never all zero)."""
    while True:
        key = secrets.token_bytes(CONTROL_KEY_LEN)
        if any(key):
            return key


def pid_alive(pid: int) -> bool:
    """Is a process with this pid running (or at least present)?"""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def entry_name(name: str) -> str:
    """name made safe as a file name in the registry (no path separators, no leading dot)."""
    safe = _NAME_CHARS.sub("_", name)[:64].lstrip(".")
    return safe or "usv-gs"


def register(name: str, port: int, run_dir: Path, key: bytes) -> Path:
    """Write NAME.json (mode 0600, with the control key) into the checked registry folder."""
    d = secure_registry(create=True)
    assert d is not None
    path = d / f"{entry_name(name)}.json"
    tmp = d / f".{path.stem}.{os.getpid()}.tmp"
    doc = {"name": name, "pid": os.getpid(), "port": port, "run_dir": str(run_dir), "key": key.hex()}
    try:
        tmp.unlink()
    except FileNotFoundError:
        pass
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), ENTRY_MODE)
    try:
        os.fchmod(fd, ENTRY_MODE)
        os.write(fd, json.dumps(doc).encode("utf-8"))
    finally:
        os.close(fd)
    os.replace(tmp, path)
    return path


def unregister(path: Path) -> None:
    try:
        path.unlink()
    except FileNotFoundError:
        pass


def _read_entry(f: Path) -> dict[str, Any] | None:
    """An entry's document if it is ours, 0600 and well formed; None (logged) otherwise.

    Logged at INFO, not WARNING: in a folder that is ours and 0700 such an entry
    comes from an older usv-gs (0644, no key) or from root, not from another user.
    """
    try:
        fd = os.open(f, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        log.info("%s: registry entry skipped: %s", f, exc.strerror)
        return None
    try:
        why = _private(os.fstat(fd), f, "entry", ENTRY_MODE)
        if why is not None:
            log.info("registry entry skipped: %s", why)
            return None
        raw = os.read(fd, MAX_ENTRY_BYTES + 1)
    finally:
        os.close(fd)
    try:
        doc = json.loads(raw.decode("utf-8")) if len(raw) <= MAX_ENTRY_BYTES else None
        ok = (isinstance(doc, dict) and isinstance(doc.get("name"), str) and isinstance(doc.get("pid"), int)
              and isinstance(doc.get("port"), int) and 0 < doc["port"] < 65536
              and len(bytes.fromhex(doc.get("key", ""))) == CONTROL_KEY_LEN)
    except (ValueError, TypeError):
        ok = False
    if not ok:
        log.info("%s: registry entry skipped: not a ground station's entry (no key: an older usv-gs?)", f)
        return None
    return doc  # type: ignore[no-any-return]


def running() -> list[dict[str, Any]]:
    """Registered ground stations whose process is alive (stale entries are removed).

    Raises RegistryRefused if the registry folder is not ours alone.
    """
    return _scan()[0]


def _scan() -> tuple[list[dict[str, Any]], int]:
    """(live entries, how many entries were skipped as not ours alone or malformed)."""
    out: list[dict[str, Any]] = []
    skipped = 0
    d = secure_registry(create=False)
    if d is None:
        return out, skipped
    for f in sorted(d.glob("*.json")):
        doc = _read_entry(f)
        if doc is None:
            skipped += 1
            continue
        if pid_alive(doc["pid"]):
            out.append(doc)
        else:
            unregister(f)
    return out, skipped


def find(name: str | None) -> dict[str, Any]:
    gss, skipped = _scan()
    note = (f"; {skipped} registry entr{'y' if skipped == 1 else 'ies'} skipped as not ours alone or without a "
            f"key (-v shows why)") if skipped else ""
    if name is not None:
        for g in gss:
            if g["name"] == name:
                return g
        raise NoGroundStation(f"no ground station named {name!r} is running"
                              + (f" (running: {', '.join(g['name'] for g in gss)})" if gss else "") + note)
    if not gss:
        raise NoGroundStation("no ground station is running on this machine" + note)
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
                 lon: float = 0.0, text: str = "", timeout_s: float = 3.0, key: bytes | None = None) -> Reply:
    """Send one command to the ground station on 127.0.0.1:port and wait for its answer.

    key: the run's control key (its registry entry); the command is signed with it.
    """
    mod = dialect.load()
    mav = mod.MAVLink(None, srcSystem=CLI_SYSID, srcComponent=CLI_COMPID)
    if key is not None:
        from usv_common.mavlink.signing import enable_signing
        enable_signing(mav, key, CONTROL_LINK_ID)
    rx = mod.MAVLink(None)
    rx.robust_parsing = True
    seq = int(time.monotonic() * 1000) & 0xFFFF
    msg = mod.MAVLink_usv_command_message(seq, command, param1, param2, int(round(lat * 1e7)),
                                          int(round(lon * 1e7)), text.encode("ascii", "replace")[:16])
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.1)
    status: dict[str, Any] = {"vessels": {}, "links": {}}
    airtime_chunks: dict[int, str] = {}
    ack = None
    try:
        sock.sendto(bytes(msg.pack(mav)), ("127.0.0.1", port))
        deadline = time.monotonic() + timeout_s
        settle = None
        while time.monotonic() < deadline and (settle is None or time.monotonic() < settle):
            try:
                data, _ = sock.recvfrom(65535)
            except TimeoutError:
                continue
            except OSError:
                continue
            for m in rx.parse_buffer(data) or []:
                reset_parser(rx)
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
                elif kind == "STATUSTEXT" and getattr(m, "id", 0) == airtime_text_id(seq):
                    airtime_chunks[int(m.chunk_seq)] = _text(m.text)
    finally:
        sock.close()
    if ack is None:
        raise NoGroundStation(f"no answer from the ground station on 127.0.0.1:{port} within {timeout_s:.0f} s")
    status["airtime"] = parse_airtime_chunks(airtime_chunks)
    return Reply(ack.result == 0, _text(ack.text), status if command == CMD_STATUS else None)


def _text(v: Any) -> str:
    s = v if isinstance(v, str) else bytes(v).decode("ascii", "replace")
    return s.rstrip("\x00")
