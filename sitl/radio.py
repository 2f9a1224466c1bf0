"""`python -m sitl.radio`: one emulated shared radio channel for the fleet processes of a SITL run.

    python -m sitl.radio --preset sik57|sik250|mesh --node NAME [--node NAME ...]
                         [--speedup S] [--run-dir DIR] [--seed N] [--loss P] [--latency-s S]

Each node gets its own end of the channel and the emulator prints, one line each,
what the node opens as its fleet link, then a ready line::

    usv-radio node groundstation serial:/dev/pts/7:57600
    usv-radio node onboard-0 serial:/dev/pts/8:57600
    usv-radio ready sik57

- Serial presets (sik57, sik250): a pseudo-terminal pair per node (raw mode);
  the node opens the slave path at the preset's baud, the emulator reads and
  writes the master.  The byte stream is cut into MAVLink packets
  (``sitl.radio_channel.MavlinkSplitter``, garbage counted and skipped) and put
  on the shared channel (``sitl.radio_channel.Channel``).  About once a
  simulated second each node gets an unsigned MAVLink 2 RADIO_STATUS from
  system 51 ('3'), component 68 ('D'), as SiK sends it: txbuf = percent of its
  transmit buffer free, constant rssi/noise (no propagation model), rxerrors =
  the garbage runs seen on its serial input, fixed 0.
- mesh: a UDP socket per node on 127.0.0.1 (port of the OS's choosing); the
  node reaches it as ``udpmesh:127.0.0.1:PORT``, its address is learnt from
  what it sends, and each datagram it sends is delivered to every other node
  whose address is known; no RADIO_STATUS.

Time runs at ``--speedup`` simulated seconds per wall second: air time, serial
time, latency and the RADIO_STATUS period are all in simulated seconds.  A node
that writes faster than its serial line carries is slowed the way a UART slows
it: past ``MAX_INGRESS_BACKLOG_B`` on the line the emulator stops reading its
pty until the line drains.  A node that leaves ``MAX_UNREAD_B`` unread on its
pty (it does not read, or has not opened it yet) loses what arrives meanwhile,
counted, as a host's UART overruns.  ``radio.json`` (the channel's report plus garbage
counts per node) is written into the run folder every ``REPORT_PERIOD_S`` wall
seconds and on exit; SIGTERM and SIGINT end the run cleanly.
"""
from __future__ import annotations

import argparse
import dataclasses
import errno
import fcntl
import json
import logging
import os
import selectors
import signal
import socket
import struct
import sys
import termios
import time
import tty
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sitl.radio_channel import Channel, MavlinkSplitter
from usv_common.radio_model import PRESETS, RadioModelError, RadioPreset

log = logging.getLogger(__name__)
EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2
READ_CHUNK_B = 4096
MAX_INGRESS_BACKLOG_B = 4096     # bytes on a node's serial line before it is no longer read (UART back-pressure)
MAX_WRITE_BACKLOG_B = 65536      # bytes waiting for a full pty; beyond: dropped, counted
MAX_UNREAD_B = 2048              # bytes a node has left unread on its pty before more are dropped (a UART overruns)
MAX_DATAGRAM_B = 65535
MAX_DATAGRAMS_PER_POLL = 64      # per socket per loop, so one flooding node cannot starve the others
STATUS_PERIOD_S = 1.0            # simulated seconds between RADIO_STATUS injections (SiK: about 1 s)
REPORT_PERIOD_S = 2.0            # wall seconds between radio.json refreshes
MAX_WAIT_S = 0.2                 # wall seconds the loop sleeps at most (a stop request is seen within this)
RADIO_SYSID, RADIO_COMPID = ord("3"), ord("D")   # SiK's '3D' (3DR radio)
RSSI, NOISE = 150, 40            # SiK units (about rssi / 1.9 - 127 dBm): a strong, quiet link


def crc_extras() -> dict[int, int]:
    """Message id -> CRC extra of the fleet dialect (which includes MAVLink's common set)."""
    from usv_common.mavlink import dialect

    mod = dialect.load()
    return {int(msgid): int(cls.crc_extra) for msgid, cls in mod.mavlink_map.items()}


class RadioStatusPacker:
    """Packs one radio's SiK-style RADIO_STATUS packets (unsigned MAVLink 2) with pymavlink's common dialect.

    One per node, as each SiK radio numbers its own reports.  pymavlink's pack() does not advance
    the sequence number (only send() does), so it is advanced here: otherwise two reports with the
    same fields would be byte-identical, and a shared-medium link drops those as duplicates.
    """

    def __init__(self) -> None:
        from pymavlink.dialects.v20 import common

        self._mav = common.MAVLink(None, srcSystem=RADIO_SYSID, srcComponent=RADIO_COMPID)

    def pack(self, txbuf_pct: int, rxerrors: int) -> bytes:
        msg = self._mav.radio_status_encode(RSSI, RSSI, txbuf_pct, NOISE, NOISE, rxerrors & 0xFFFF, 0)
        data = bytes(msg.pack(self._mav))
        self._mav.seq = (self._mav.seq + 1) % 256
        return data


@dataclasses.dataclass
class _Endpoint:
    """One node's end of the channel: a pty master, or a UDP socket and the node's learnt address."""

    name: str
    fd: int
    connection: str
    splitter: MavlinkSplitter | None = None
    slave_fd: int | None = None
    sock: socket.socket | None = None
    peer: tuple[str, int] | None = None
    out: bytearray = dataclasses.field(default_factory=bytearray)
    write_dropped_b: int = 0
    unread_dropped_b: int = 0       # delivered while the node left MAX_UNREAD_B unread (not reading, or not open yet)
    undeliverable: int = 0          # datagrams due to a mesh node whose address is not known yet
    read_errors: int = 0
    peer_changes: int = 0           # times a mesh node was heard from a new address


class RadioEmulator:
    """The I/O shell around a Channel: ptys or UDP sockets, the clock, RADIO_STATUS, radio.json."""

    def __init__(self, preset: RadioPreset, names: Sequence[str], speedup: float = 1.0,
                 run_dir: Path | None = None, seed: int = 0,
                 crc_extra: dict[int, int] | None = None) -> None:
        if len(set(names)) != len(names):
            raise ValueError(f"node names must be unique: {list(names)}")
        if not speedup > 0:
            raise ValueError(f"speedup must be > 0, got {speedup}")
        self.preset = preset
        self.speedup = speedup
        self.run_dir = run_dir
        self.channel = Channel(preset, names, seed)
        self._t0 = time.monotonic()
        self._sel = selectors.DefaultSelector()
        self._stop = False
        self._status = {n: RadioStatusPacker() for n in names} if preset.medium == "serial" else None
        self._next_status_s = STATUS_PERIOD_S
        self._next_report_wall = 0.0
        self.endpoints: dict[str, _Endpoint] = {}
        extras = crc_extra if crc_extra is not None else (crc_extras() if preset.medium == "serial" else {})
        try:
            for name in names:
                ep = self._open_pty(name, extras) if preset.medium == "serial" else self._open_udp(name)
                self.endpoints[name] = ep
                self._sel.register(ep.fd, selectors.EVENT_READ, ep)
        except OSError:
            self.close()
            raise
        self._events = {name: selectors.EVENT_READ for name in names}

    # ---- opening -------------------------------------------------------------------------------
    def _open_pty(self, name: str, extras: dict[int, int]) -> _Endpoint:
        master, slave = os.openpty()
        tty.setraw(slave)            # no echo, no line editing: a serial line carries bytes
        os.set_blocking(master, False)
        path = os.ttyname(slave)
        # the slave stays open here too, so the master never reads EIO while the node reopens it
        return _Endpoint(name, master, f"serial:{path}:{self.preset.serial_baud}", MavlinkSplitter(extras), slave)

    def _open_udp(self, name: str) -> _Endpoint:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", 0))
        sock.setblocking(False)
        port = sock.getsockname()[1]
        return _Endpoint(name, sock.fileno(), f"udpmesh:127.0.0.1:{port}", sock=sock)

    def close(self) -> None:
        for ep in self.endpoints.values():
            try:
                self._sel.unregister(ep.fd)
            except (KeyError, ValueError):
                pass
            if ep.sock is not None:
                ep.sock.close()
            else:
                for fd in (ep.fd, ep.slave_fd):
                    if fd is not None:
                        try:
                            os.close(fd)
                        except OSError:
                            pass
        self._sel.close()

    # ---- time ----------------------------------------------------------------------------------
    def now_s(self) -> float:
        """Simulated seconds since the emulator started."""
        return (time.monotonic() - self._t0) * self.speedup

    def stop(self) -> None:
        self._stop = True

    # ---- the loop ------------------------------------------------------------------------------
    def run(self, duration_s: float | None = None) -> None:
        """Serve until stop() (or a signal's handler calling it), or for duration_s wall seconds."""
        end_wall = None if duration_s is None else time.monotonic() + duration_s
        try:
            while not self._stop and (end_wall is None or time.monotonic() < end_wall):
                self.step()
        finally:
            self.write_report()

    def step(self) -> None:
        """One pass: read what is ready, run the air, write what is due, wait for the next event."""
        self._update_interest()
        now = self.now_s()
        nxt = self.channel.next_event_s()
        wait_s = MAX_WAIT_S
        if self._status is not None:
            nxt = self._next_status_s if nxt is None else min(nxt, self._next_status_s)
        if nxt is not None:
            wait_s = min(wait_s, max(0.0, (nxt - now) / self.speedup))
        for key, events in self._sel.select(timeout=wait_s):
            ep = key.data
            if events & selectors.EVENT_READ:
                self._read(ep)
            if events & selectors.EVENT_WRITE:
                self._flush(ep)
        now = self.now_s()
        self.channel.advance(now)
        if self._status is not None and now >= self._next_status_s:
            self._inject_status(now)
            self._next_status_s = max(self._next_status_s + STATUS_PERIOD_S, now)
        # one write per node and pass: at 30 vessels and speedup 5 that is thousands of packets a second
        batches: dict[str, list[bytes]] = {}
        for name, data in self.channel.pop_due(now):
            batches.setdefault(name, []).append(data)
        for name, datas in batches.items():
            self._send(self.endpoints[name], datas)
        if time.monotonic() >= self._next_report_wall:
            self.write_report()
            self._next_report_wall = time.monotonic() + REPORT_PERIOD_S

    def _update_interest(self) -> None:
        now = self.now_s()
        for name, ep in self.endpoints.items():
            want = 0
            if self.channel.ingress_backlog_b(name, now) < MAX_INGRESS_BACKLOG_B:
                want |= selectors.EVENT_READ
            if ep.out:
                want |= selectors.EVENT_WRITE
            if want != self._events[name]:
                if self._events[name] == 0:
                    self._sel.register(ep.fd, want, ep)
                elif want == 0:
                    self._sel.unregister(ep.fd)
                else:
                    self._sel.modify(ep.fd, want, ep)
                self._events[name] = want

    def _read(self, ep: _Endpoint) -> None:
        now = self.now_s()
        if ep.sock is not None:
            for _ in range(MAX_DATAGRAMS_PER_POLL):
                try:
                    data, addr = ep.sock.recvfrom(MAX_DATAGRAM_B)
                except (BlockingIOError, InterruptedError):
                    return
                except OSError as exc:   # e.g. ECONNREFUSED from an earlier send to a node that left
                    ep.read_errors += 1
                    log.debug("%s: recv: %s", ep.name, exc)
                    return
                if addr != ep.peer:
                    # the node's address is whatever it last sent from (a restarted process gets a new port)
                    ep.peer_changes += ep.peer is not None
                    ep.peer = addr
                if data:
                    self.channel.submit(ep.name, data, now)
            return
        try:
            data = os.read(ep.fd, READ_CHUNK_B)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as exc:
            ep.read_errors += 1
            if exc.errno != errno.EIO:
                log.warning("%s: read: %s", ep.name, exc)
            return
        assert ep.splitter is not None
        for pkt in ep.splitter.feed(data):
            self.channel.submit(ep.name, pkt, now)

    def _send(self, ep: _Endpoint, datas: list[bytes]) -> None:
        """Hand packets (mesh: datagrams) due now to the node."""
        if ep.sock is not None:
            for data in datas:
                if ep.peer is None:
                    ep.undeliverable += 1
                    continue
                try:
                    ep.sock.sendto(data, ep.peer)
                except OSError as exc:   # a full socket buffer or a node gone: the datagram is lost, as on air
                    ep.write_dropped_b += len(data)
                    log.debug("%s: send: %s", ep.name, exc)
            return
        data = b"".join(datas)
        if self._unread_b(ep) >= MAX_UNREAD_B:
            # a host that does not read its serial port (or has not opened it yet) loses what the radio
            # sends, as a UART overruns; the node does not get a backlog of stale packets when it starts
            ep.unread_dropped_b += len(data)
            return
        if len(ep.out) + len(data) > MAX_WRITE_BACKLOG_B:
            ep.write_dropped_b += len(data)
            return
        ep.out += data
        self._flush(ep)

    @staticmethod
    def _unread_b(ep: _Endpoint) -> int:
        """Bytes waiting on the node's side of its pty (written by us, not yet read by the node)."""
        if ep.slave_fd is None:
            return 0
        try:
            return int(struct.unpack("i", fcntl.ioctl(ep.slave_fd, termios.FIONREAD, b"\0\0\0\0"))[0])
        except OSError:
            return 0

    def _flush(self, ep: _Endpoint) -> None:
        while ep.out:
            try:
                n = os.write(ep.fd, ep.out)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                ep.write_dropped_b += len(ep.out)
                ep.out.clear()
                log.warning("%s: write: %s", ep.name, exc)
                return
            del ep.out[:n]

    def _inject_status(self, now: float) -> None:
        assert self._status is not None
        for name, ep in self.endpoints.items():
            runs = ep.splitter.counters.garbage_runs if ep.splitter is not None else 0
            self.channel.inject(name, self._status[name].pack(self.channel.txbuf_free_pct(name), runs), now)

    # ---- report --------------------------------------------------------------------------------
    def report(self) -> dict[str, Any]:
        now = self.now_s()
        rep = self.channel.report(now)
        rep["speedup"] = self.speedup
        rep["medium"] = self.preset.medium
        rep["preset_params"] = dataclasses.asdict(self.preset)
        garbage_total = 0
        for node in rep["nodes"]:
            ep = self.endpoints[node["name"]]
            node["connection"] = ep.connection
            node["write_dropped_b"] = ep.write_dropped_b
            node["unread_dropped_b"] = ep.unread_dropped_b
            node["read_errors"] = ep.read_errors
            if ep.splitter is not None:
                c = ep.splitter.counters
                node.update(garbage_b=c.garbage_b, garbage_runs=c.garbage_runs, bad_crc=c.bad_crc,
                            unknown_id=c.unknown_id)
                garbage_total += c.garbage_b
            else:
                node.update(undeliverable=ep.undeliverable, peer_changes=ep.peer_changes)
        rep["garbage_b"] = garbage_total
        return rep

    def write_report(self) -> None:
        if self.run_dir is None:
            return
        path = self.run_dir / "radio.json"
        tmp = path.with_name(f".radio.json.{os.getpid()}.tmp")
        try:
            tmp.write_text(json.dumps(self.report(), indent=2) + "\n")
            os.replace(tmp, path)
        except OSError as exc:
            log.warning("cannot write %s: %s", path, exc.strerror or exc)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sitl.radio",
                                description="an emulated shared radio channel for the fleet processes of a SITL run")
    p.add_argument("--preset", required=True, choices=sorted(PRESETS), help="the radio to emulate")
    p.add_argument("--node", action="append", default=[], metavar="NAME", help="a node of the channel (repeat)")
    p.add_argument("--speedup", type=float, default=1.0, help="simulated seconds per wall second")
    p.add_argument("--run-dir", type=Path, default=None, help="where radio.json is written")
    p.add_argument("--seed", type=int, default=0, help="seed of the loss draws")
    p.add_argument("--loss", type=float, default=None, help="override the preset's frame loss probability")
    p.add_argument("--latency-s", type=float, default=None, help="override the preset's one-way latency")
    p.add_argument("--queue-limit-b", type=int, default=None, help="override the preset's transmit buffer")
    p.add_argument("--duration", type=float, default=None, help="stop after this many wall seconds")
    p.add_argument("-v", "--verbose", action="store_true", help="log at INFO")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    overrides = {k: v for k, v in (("loss", args.loss), ("latency_s", args.latency_s),
                                   ("queue_limit_b", args.queue_limit_b)) if v is not None}
    try:
        preset = dataclasses.replace(PRESETS[args.preset], **overrides)
        if len(args.node) < 2:
            raise ValueError("give at least two --node NAME")
        if args.run_dir is not None:
            args.run_dir.mkdir(parents=True, exist_ok=True)
        emu = RadioEmulator(preset, args.node, args.speedup, args.run_dir, args.seed)
    except (RadioModelError, ValueError) as exc:
        print(f"usv-radio: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        print(f"usv-radio: cannot open the channel: {exc}", file=sys.stderr)
        return EXIT_FAIL

    def on_signal(signum: int, frame: object) -> None:
        emu.stop()

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, on_signal)
    for name, ep in emu.endpoints.items():
        print(f"usv-radio node {name} {ep.connection}", flush=True)
    print(f"usv-radio ready {preset.name}", flush=True)
    try:
        emu.run(args.duration)
    finally:
        emu.close()
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
