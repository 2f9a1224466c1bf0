"""MAVLink 2 signing for the fleet: the key file and signing on a pymavlink MAVLink object.

One 32-byte secret key per fleet, kept in a key file of 64 hex digits and a
newline, readable and writable by its owner only (mode 0600).  The key never
goes into the repository, a log line or a repr.

What signing gives (MAVLink 2 message signing): every packet carries a
48-bit timestamp (10 us units since 2015-01-01 00:00 UTC), a link id and the
first 6 bytes of SHA-256(key + header + payload + crc + link id + timestamp).
A receiver with the key accepts a packet only if that signature matches and
its timestamp is newer than the last one accepted from the same stream
(link id, system id, component id); a stream it has not heard yet must be
no more than a minute older than its own clock, and never older than the
receiver's own start (less RESTART_MARGIN_S): a receiver restarted with
the same key has forgotten its stream table, and without that rule any
genuine packet of the last minute (an ABORT captured in an earlier mission)
would be accepted again.  A sender whose clock lags the receiver's by more
than the margin is refused (counted as stale) until its clock passes the
receiver's start.  With ``state_path`` the stream table is also kept in
a small file (next to the key file, mode 0600, written atomically at most
once per STATE_SAVE_PERIOD_S) and read back at start, so a restarted
receiver refuses even what was captured in the moments before its restart.  So: authenticity and
integrity of each packet and protection against replay.  Not: secrecy (the
payload is in clear), nor anything once the key is stolen.

:func:`enable_signing` installs a :class:`SigningState` as ``mav.signing``
on a pymavlink ``MAVLink`` object.  Outgoing packets packed with that object
are signed.  Incoming packets parsed by it are checked by
:meth:`SigningState.check`, which replaces pymavlink's
``MAVLink.check_signature`` on that object only, because pymavlink's
(2.4.50) records a stream's timestamp *before* it compares the signature:
one forged packet with a timestamp near 2**48 would make every later genuine
packet of that stream look replayed, and forged packets from made-up
streams would grow its table without bound.  Here the signature is checked
first, then the timestamp; only genuine packets update the stream table.
Rejected packets come back from the parser as ``BAD_DATA`` with reason
``"Invalid signature"``, as with pymavlink's own check; what was rejected
and why is counted in :class:`SigningCounters` (pymavlink counts nothing
for an unsigned packet when no ``allow_unsigned_callback`` is set).
pymavlink also returns a message id its dialect does not know as
``UNKNOWN_<id>`` before any CRC or signature check, so anyone could pass
spoofed source ids through a signed link that way; :func:`enable_signing`
wraps that object's ``decode`` to reject those too (counted as
``unknown_id``).

Timestamps: the outgoing timestamp is max(wall clock, last + 1), read at
every packet (``SigningState.timestamp`` is a property), so it keeps up with
real time however few packets are sent, and a restarted process starts
above what its previous run sent; a receiver restarted later still accepts
it as a new stream.  Wall time is used for this timestamp only, never for
control.  One signing MAVLink object per (system id, component id, link id)
on a link: two objects sending as the same stream would make the receiver
drop the packets of whichever is behind.
"""
from __future__ import annotations

import hashlib
import hmac
import json
import logging
import os
import re
import secrets
import stat
import struct
import time
from dataclasses import dataclass
from typing import Any
from collections.abc import Callable

from usv_common.errors import ConfigError

log = logging.getLogger(__name__)

KEY_LEN = 32                          # bytes of a MAVLink 2 secret key
KEY_FILE_MODE = 0o600
MAX_KEY_FILE_BYTES = 4096             # a key file is 65 bytes; refuse to read anything large
SIGNATURE_BLOCK_LEN = 13              # link id (1) + timestamp (6) + signature (6)
IFLAG_SIGNED = 0x01                   # MAVLink 2 incompat_flags bit of a signed packet
MAVLINK2_STX = 0xFD
EPOCH_2015_UNIX_S = 1420070400        # 2015-01-01 00:00:00 UTC
TIMESTAMP_UNITS_PER_S = 100_000       # 10 us units
TIMESTAMP_MAX = (1 << 48) - 1
NEW_STREAM_WINDOW = 60 * TIMESTAMP_UNITS_PER_S   # a new stream may lag our clock by one minute
RESTART_MARGIN_S = 2.0                # ... but not predate our own start by more than this (in flight, clock skew)
MAX_STREAMS = 4096                    # genuine streams remembered (only key holders can add one)
STATE_SAVE_PERIOD_S = 1.0             # the stream table is written at most this often
MAX_STATE_FILE_BYTES = 1 << 20
_HEX_KEY = re.compile(r"[0-9a-fA-F]{64}")
_TS = struct.Struct("<IH")            # 48-bit little-endian timestamp as low 32 + high 16


def signing_timestamp(unix_s: float) -> int:
    """MAVLink 2 signing timestamp (10 us units since 2015-01-01 UTC) of a Unix time in s."""
    return max(0, min(TIMESTAMP_MAX, int((unix_s - EPOCH_2015_UNIX_S) * TIMESTAMP_UNITS_PER_S)))


# ---------------------------------------------------------------- key file
def keygen(path: str | os.PathLike[str]) -> None:
    """Write a new random key to path (64 hex digits and a newline, mode 0600); never overwrites.

    Raises ConfigError if the file exists or cannot be created.
    """
    p = os.fspath(path)
    try:
        fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), KEY_FILE_MODE)
    except FileExistsError:
        raise ConfigError(p, "", "key file exists; refusing to overwrite it") from None
    except OSError as exc:
        raise ConfigError(p, "", f"cannot create the key file: {exc.strerror}") from None
    try:
        os.fchmod(fd, KEY_FILE_MODE)   # the umask may only have removed bits; be explicit
        data = (secrets.token_bytes(KEY_LEN).hex() + "\n").encode("ascii")
        if os.write(fd, data) != len(data):
            raise OSError("short write")
        os.fsync(fd)
    except OSError as exc:
        os.close(fd)
        os.unlink(p)
        raise ConfigError(p, "", f"cannot write the key file: {exc}") from None
    os.close(fd)


def load_key(path: str | os.PathLike[str]) -> bytes:
    """The 32-byte key of a key file; ConfigError if missing, open to group/others, or malformed."""
    p = os.fspath(path)
    try:
        # a symlink is followed (the mode checked is the file's own); O_NONBLOCK: a FIFO must not hang us
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise ConfigError(p, "", "key file not found (make one with `usv-gs keygen FILE`)") from None
    except OSError as exc:
        raise ConfigError(p, "", f"cannot open the key file: {exc.strerror}") from None
    try:
        st = os.fstat(fd)   # of the file opened, not of whatever the path names now
        if not stat.S_ISREG(st.st_mode):
            raise ConfigError(p, "", "key file is not a regular file")
        if st.st_mode & 0o077:
            raise ConfigError(p, "", f"key file has mode {stat.S_IMODE(st.st_mode):04o}: it must be readable "
                              f"by its owner only (chmod 600 {p})")
        raw = os.read(fd, MAX_KEY_FILE_BYTES + 1)
    finally:
        os.close(fd)
    if len(raw) > MAX_KEY_FILE_BYTES:
        raise ConfigError(p, "", f"key file is larger than {MAX_KEY_FILE_BYTES} bytes")
    try:
        text = raw.decode("ascii").strip()
    except UnicodeDecodeError:
        raise ConfigError(p, "", "key file must hold 64 hex digits, found non-ASCII bytes") from None
    if not _HEX_KEY.fullmatch(text):
        # length only: never echo what could be (part of) a key
        raise ConfigError(p, "", f"key file must hold 64 hex digits (32 bytes), found {len(text)} characters "
                          "that are not a key")
    key = bytes.fromhex(text)
    if not any(key):
        raise ConfigError(p, "", "key file holds an all-zero key, which MAVLink reserves for 'signing off'")
    return key


def check_key(key: bytes, what: str = "signing key") -> bytes:
    """key itself if it is 32 bytes and not all zero; ConfigError otherwise."""
    if not isinstance(key, (bytes, bytearray)) or len(key) != KEY_LEN:
        raise ConfigError(what, "", f"expected {KEY_LEN} bytes")
    if not any(key):
        raise ConfigError(what, "", "an all-zero key means 'signing off' in MAVLink")
    return bytes(key)


# ---------------------------------------------------------------- signing state
@dataclass
class SigningCounters:
    """What the signature check of one MAVLink object decided, per reason."""

    accepted: int = 0        # signed with our key, newer than the stream's last
    unsigned: int = 0        # no signature at all
    bad_signature: int = 0   # signed, but not with our key, or altered in flight
    replayed: int = 0        # genuine signature, timestamp not newer than the stream's last (replay, duplicate,
                             # or reordered in flight)
    stale: int = 0           # genuine signature from a stream not heard yet, more than a minute behind our clock
                             # or older than our own start (a replay to a restarted receiver)
    unknown_id: int = 0      # a message id the dialect does not know: pymavlink checks nothing, so we refuse

    @property
    def rejected(self) -> int:
        return self.unsigned + self.bad_signature + self.replayed + self.stale + self.unknown_id


class SigningState:
    """Stands in for pymavlink's MAVLinkSigning on one MAVLink object (same attributes).

    pymavlink reads and writes: secret_key, timestamp, link_id, sign_outgoing,
    allow_unsigned_callback, stream_timestamps and its own counters.
    """

    def __init__(self, key: bytes, link_id: int = 0, initial_timestamp: int | None = None,
                 wall_clock: Callable[[], float] = time.time, sign_outgoing: bool = True,
                 allow_unsigned: Callable[[int], bool] | None = None, state_path: str | None = None) -> None:
        if not 0 <= link_id <= 255:
            raise ConfigError("signing", "link_id", f"expected 0..255, got {link_id!r}")
        self.secret_key: bytes | None = check_key(key)
        self.link_id = link_id
        self.sign_outgoing = sign_outgoing
        self._wall_clock = wall_clock
        self._timestamp = 0 if initial_timestamp is None else int(initial_timestamp)
        # nothing signed before we started (less a margin) can be a stream we should accept: see module doc
        self.start_timestamp = max(0, signing_timestamp(wall_clock())
                                   - int(RESTART_MARGIN_S * TIMESTAMP_UNITS_PER_S))
        self.stream_timestamps: dict[tuple[int, int, int], int] = {}
        self.counters = SigningCounters()
        self.state_path = state_path
        self._saved_at = -float("inf")
        self._dirty = False
        self._save_failed = False
        if state_path is not None:
            self.stream_timestamps = load_stream_state(state_path)
        self._allow_unsigned = allow_unsigned
        self._rejected_signed = False   # set by check(), read by the unsigned callback
        # pymavlink's own counters (it updates them in MAVLink.decode)
        self.sig_count = 0
        self.badsig_count = 0
        self.goodsig_count = 0
        self.unsigned_count = 0
        self.reject_count = 0
        # pymavlink calls this for every packet it did not accept on signature (unsigned or rejected by check)
        self.allow_unsigned_callback: Callable[[Any, int], bool] | None = self._on_unaccepted

    def __repr__(self) -> str:   # never show the key
        return f"SigningState(link_id={self.link_id}, sign_outgoing={self.sign_outgoing}, counters={self.counters})"

    @property
    def timestamp(self) -> int:
        """Our clock: max(wall clock, the last value; never goes back); pymavlink adds 1 per packet sent."""
        self._timestamp = max(self._timestamp, signing_timestamp(self._wall_clock()))
        return self._timestamp

    @timestamp.setter
    def timestamp(self, value: int) -> None:
        self._timestamp = min(int(value), TIMESTAMP_MAX)

    def _on_unaccepted(self, mav: Any, msg_id: int) -> bool:
        if self._rejected_signed:
            self._rejected_signed = False   # counted by check()
            return False
        if self._allow_unsigned is not None and self._allow_unsigned(msg_id):
            return True
        self.counters.unsigned += 1
        return False

    def check(self, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        """Verify one signed packet (a whole frame, signature block at the end): signature first, then age."""
        ok = self._verify(msgbuf, src_system, src_component)
        self._rejected_signed = not ok
        return ok

    def _verify(self, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        key = self.secret_key
        if key is None or len(msgbuf) < SIGNATURE_BLOCK_LEN + 12:
            self.counters.bad_signature += 1
            return False
        link_id = msgbuf[-13]
        low, high = _TS.unpack(bytes(msgbuf[-12:-6]))
        ts = low | (high << 32)
        want = hashlib.sha256(key + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(want, bytes(msgbuf[-6:])):
            self.counters.bad_signature += 1
            return False
        stream = (link_id, src_system, src_component)
        last = self.stream_timestamps.get(stream)
        if last is not None:
            if ts <= last:
                self.counters.replayed += 1
                return False
        elif ts + NEW_STREAM_WINDOW < self.timestamp or ts < self.start_timestamp:
            self.counters.stale += 1
            return False
        elif len(self.stream_timestamps) >= MAX_STREAMS:
            # only key holders get here; forget the quietest stream
            del self.stream_timestamps[min(self.stream_timestamps, key=self.stream_timestamps.__getitem__)]
        self.stream_timestamps[stream] = ts
        self.timestamp = max(self._timestamp, ts)
        self.counters.accepted += 1
        if self.state_path is not None:
            self._dirty = True
            self.save_state()
        return True

    def save_state(self, force: bool = False) -> None:
        """Write the stream table to state_path if due (or forced); failures are logged, never raised."""
        if self.state_path is None or not (self._dirty or force):
            return
        now = self._wall_clock()
        if not force and now - self._saved_at < STATE_SAVE_PERIOD_S:
            return
        self._saved_at = now
        try:
            save_stream_state(self.state_path, self.stream_timestamps)
            self._dirty = False
        except OSError as exc:   # not flight-critical: warn once, keep checking with the table in memory
            (log.debug if self._save_failed else log.warning)(
                "signing: cannot save the stream table to %s: %s", self.state_path, exc.strerror)
            self._save_failed = True


def load_stream_state(path: str) -> dict[tuple[int, int, int], int]:
    """The stream table saved at path ({} if there is none; a malformed file is logged and ignored)."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_STATE_FILE_BYTES + 1)
    except FileNotFoundError:
        return {}
    except OSError as exc:
        log.warning("signing: cannot read the stream table %s: %s", path, exc.strerror)
        return {}
    out: dict[tuple[int, int, int], int] = {}
    try:
        if len(raw) > MAX_STATE_FILE_BYTES:
            raise ValueError("too large")
        for k, v in json.loads(raw.decode("ascii")).items():
            link, sysid, comp = (int(x) for x in k.split(":"))
            if isinstance(v, int) and 0 <= v <= TIMESTAMP_MAX and len(out) < MAX_STREAMS:
                out[(link, sysid, comp)] = v
    except (ValueError, AttributeError, UnicodeDecodeError) as exc:
        log.warning("signing: ignoring the malformed stream table %s (%s)", path, exc)
        return {}
    return out


def save_stream_state(path: str, streams: dict[tuple[int, int, int], int]) -> None:
    """Write the stream table atomically (a 0600 temporary file in the same folder, then rename)."""
    data = json.dumps({f"{a}:{b}:{c}": ts for (a, b, c), ts in streams.items()}).encode("ascii")
    tmp = f"{path}.tmp{os.getpid()}"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0), KEY_FILE_MODE)
    try:
        os.write(fd, data)
    finally:
        os.close(fd)
    os.replace(tmp, path)


def enable_signing(mav: Any, key: bytes, link_id: int = 0, initial_timestamp: int | None = None, *,
                   sign_outgoing: bool = True, allow_unsigned: Callable[[int], bool] | None = None,
                   wall_clock: Callable[[], float] = time.time, state_path: str | None = None) -> SigningState:
    """Sign what mav packs and check what mav parses; returns the state (``mav.signing``) with its counters.

    mav: a pymavlink ``MAVLink`` object (a FleetCodec's ``codec.mav``, a
    FleetSocket's parser, or ``conn.mav`` of a mavutil connection).
    link_id: 0..255, this sender's link id (with the system and component
    ids it names the stream receivers track).  initial_timestamp: in 10 us
    units since 2015-01-01; default: the wall clock.  allow_unsigned: given
    a message id, True to accept it unsigned (e.g. RADIO_STATUS from a
    radio); default None accepts nothing unsigned.  state_path: keep the
    stream table in this file across restarts (see the module doc).
    """
    state = SigningState(key, link_id, initial_timestamp, wall_clock, sign_outgoing, allow_unsigned, state_path)
    mav.signing = state
    # this object only: pymavlink's MAVLink.decode calls self.check_signature(msgbuf, srcSystem, srcComponent)
    mav.check_signature = state.check
    mav.decode = _refusing_unknown_ids(mav, state)
    log.info("MAVLink 2 signing on (link id %d, %s)", link_id, "signing outgoing" if sign_outgoing else "checking only")
    return state


def _refusing_unknown_ids(mav: Any, state: SigningState) -> Callable[[bytearray], Any]:
    """mav's decode, raising the dialect's MAVError for an unknown message id (robust parsing: BAD_DATA)."""
    decode = type(mav).decode.__get__(mav)
    mav_error = type(mav).decode.__globals__["MAVError"]   # the dialect module's own exception class

    def checked_decode(msgbuf: bytearray) -> Any:
        m = decode(msgbuf)
        if m.get_type().startswith("UNKNOWN_") and state.secret_key is not None:
            state.counters.unknown_id += 1
            raise mav_error("Invalid signature")
        return m

    return checked_decode


def is_signed_frame(data: bytes) -> bool:
    """True if data starts with a MAVLink 2 frame whose incompat_flags mark it signed."""
    return len(data) >= 3 and data[0] == MAVLINK2_STX and bool(data[2] & IFLAG_SIGNED)
