"""MAVLink 2 signing: the key file, and signed fleet links on 127.0.0.1 dropping what they must."""
from __future__ import annotations

import logging
import os
import stat
import struct
import time
from pathlib import Path
from typing import Any

import pytest

from onboard.inbox import GS_SYSID
from usv_common.errors import ConfigError
from usv_common.mavlink.codec import FleetCodec
from usv_common.mavlink.fleet_link import FleetSocket
from usv_common.mavlink.signing import (KEY_LEN, SigningState, enable_signing, is_signed_frame, keygen, load_key,
                                        signing_timestamp)
from usv_common.messages import MissionState, StructureBroadcast, VesselState
from usv_common.virtual_structure import StructureFrame

KEY = bytes(range(1, 33))
OTHER_KEY = bytes(range(101, 133))
FRAME = StructureFrame(10.0, -3.0, 1.0, 0.5, 0.01, 0.0, 0.3, 0.02, 0.0, 0.7, 0.02)


# ------------------------------------------------------------ key file
def test_keygen_writes_32_random_bytes_readable_by_the_owner_only(tmp_path: Path) -> None:
    a, b = tmp_path / "a.key", tmp_path / "b.key"
    keygen(a)
    keygen(b)
    assert stat.S_IMODE(a.stat().st_mode) == 0o600
    text = a.read_text()
    assert len(text) == 65 and text.endswith("\n") and bytes.fromhex(text.strip())
    assert len(load_key(a)) == KEY_LEN
    assert load_key(a) != load_key(b)


def test_keygen_refuses_to_overwrite(tmp_path: Path) -> None:
    p = tmp_path / "fleet.key"
    keygen(p)
    before = p.read_bytes()
    with pytest.raises(ConfigError, match="refusing to overwrite"):
        keygen(p)
    assert p.read_bytes() == before


def test_keygen_mode_does_not_depend_on_the_umask(tmp_path: Path) -> None:
    old = os.umask(0)
    try:
        keygen(tmp_path / "k")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "k").stat().st_mode) == 0o600


def _key_file(tmp_path: Path, text: str | bytes, mode: int = 0o600) -> Path:
    p = tmp_path / "fleet.key"
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    p.chmod(mode)
    return p


@pytest.mark.parametrize("mode", [0o644, 0o640, 0o604, 0o660, 0o602, 0o700 | 0o007])
def test_load_key_refuses_a_file_open_to_group_or_others(tmp_path: Path, mode: int) -> None:
    p = _key_file(tmp_path, KEY.hex() + "\n", mode)
    with pytest.raises(ConfigError, match="owner only") as err:
        load_key(p)
    assert err.value.source == str(p) and KEY.hex() not in str(err.value)


def test_load_key_refuses_a_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not found"):
        load_key(tmp_path / "nope.key")


@pytest.mark.parametrize("text", ["", "\n", KEY.hex()[:-2] + "\n", KEY.hex() + "00\n", KEY.hex()[:-1] + "g\n",
                                  "00" * 32 + "\n", KEY.hex() + "\n" + KEY.hex() + "\n", b"\xff" * 64])
def test_load_key_refuses_a_malformed_file(tmp_path: Path, text: str | bytes) -> None:
    p = _key_file(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_key(p)
    assert KEY.hex() not in str(err.value) and KEY.hex()[:16] not in str(err.value)


@pytest.mark.parametrize("text", [KEY.hex(), KEY.hex() + "\n", KEY.hex().upper() + "\r\n"])
def test_load_key_accepts_64_hex_digits(tmp_path: Path, text: str) -> None:
    assert load_key(_key_file(tmp_path, text)) == KEY


def test_load_key_refuses_a_directory_and_a_fifo_without_hanging(tmp_path: Path) -> None:
    d = tmp_path / "dir.key"
    d.mkdir(mode=0o700)
    fifo = tmp_path / "fifo.key"
    os.mkfifo(fifo, 0o600)
    for p in (d, fifo):
        with pytest.raises(ConfigError, match="not a regular file"):
            load_key(p)


def test_load_key_follows_a_symlink_and_checks_the_file_itself(tmp_path: Path) -> None:
    real = _key_file(tmp_path, KEY.hex() + "\n")
    link = tmp_path / "link.key"
    link.symlink_to(real)
    assert load_key(link) == KEY
    real.chmod(0o644)
    with pytest.raises(ConfigError, match="owner only"):
        load_key(link)


def test_the_key_is_never_logged_nor_shown(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.DEBUG)
    codec = FleetCodec(GS_SYSID, 190)
    state = enable_signing(codec.mav, KEY, 3)
    rx = FleetCodec(1, 191)
    enable_signing(rx.mav, KEY, 0)
    packet = codec.pack(codec.structure(StructureBroadcast(1.0, MissionState.RUNNING, 1, FRAME)))
    rx.parse(packet)
    rx.parse(packet)   # rejected: replay
    text = caplog.text + repr(state) + str(state.counters)
    assert KEY.hex() not in text and repr(KEY) not in text and KEY.hex()[:12] not in text


# ------------------------------------------------------------ signing state
def test_timestamp_units_and_epoch() -> None:
    assert signing_timestamp(1420070400.0) == 0
    assert signing_timestamp(1420070401.0) == 100_000          # 10 us units
    assert signing_timestamp(0.0) == 0


def test_outgoing_timestamp_follows_the_wall_clock_and_never_goes_back() -> None:
    wall = [1.7e9]
    state = SigningState(KEY, wall_clock=lambda: wall[0])
    t0 = state.timestamp
    state.timestamp += 1                       # what pymavlink does per packet
    assert state.timestamp == t0 + 1
    wall[0] += 10.0
    assert state.timestamp == t0 + 1_000_000   # caught up with the clock, not 1 per packet
    wall[0] -= 100.0                           # the wall clock steps back: the timestamp does not
    assert state.timestamp == t0 + 1_000_000


def test_codec_packets_are_signed_and_13_bytes_longer() -> None:
    plain, signed = FleetCodec(GS_SYSID, 190), FleetCodec(GS_SYSID, 190)
    enable_signing(signed.mav, KEY)
    bc = StructureBroadcast(1.0, MissionState.RUNNING, 1, FRAME)
    a, b = plain.pack(plain.structure(bc)), signed.pack(signed.structure(bc))
    assert not is_signed_frame(a) and is_signed_frame(b) and len(b) == len(a) + 13


# ------------------------------------------------------------ over the fleet link
class Pair:
    """A keyed ground-station socket (udpin) and a keyed vessel socket (udpout) on 127.0.0.1."""

    def __init__(self, key: bytes | None = KEY) -> None:
        self.gs = FleetSocket("udpin:127.0.0.1:0", key=key)
        self.vessel = FleetSocket(self.gs.address.replace("udpin", "udpout"), key=key)

    def close(self) -> None:
        self.gs.close()
        self.vessel.close()


@pytest.fixture
def pair() -> Any:
    p = Pair()
    yield p
    p.close()


def drain(sock: FleetSocket, want_datagrams: int, timeout_s: float = 2.0) -> list[Any]:
    """Every message received until want_datagrams more datagrams have arrived (or the timeout)."""
    target = sock.counters.rx_datagrams + want_datagrams
    out: list[Any] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        out += [m for m, _ in sock.recv()]
        if sock.counters.rx_datagrams >= target:
            break
        time.sleep(0.002)
    return out


def state_packet(codec: FleetCodec, t_s: float, vessel: int = 0) -> bytes:
    vs = VesselState(t_s, vessel, 0, 1.0, 2.0, 0.1, 0.0, 1.0, 2.0, 0.0, 0.5, 0, 1)
    return codec.pack(codec.state(vs))


def test_signed_messages_pass(pair: Pair) -> None:
    codec = FleetCodec(1, 191)
    pair.vessel.sign_outgoing(codec.mav)
    for k in range(20):
        pair.vessel.send(state_packet(codec, 0.1 * k))
    got = drain(pair.gs, 20)
    assert [m.get_type() for m in got] == ["USV_STATE"] * 20
    assert all(m.get_signed() for m in got)
    c = pair.gs.counters
    assert c.rx_messages == 20 and c.rx_rejected_signing == 0 and c.rx_bad == 0
    assert pair.vessel.counters.tx_unsigned == 0


def test_unsigned_messages_are_dropped_and_counted(pair: Pair) -> None:
    codec = FleetCodec(1, 191)              # no key
    for k in range(10):
        pair.vessel.send(state_packet(codec, 0.1 * k))
    assert drain(pair.gs, 10) == []
    c = pair.gs.counters
    assert c.rx_unsigned == 10 and c.rx_messages == 0 and c.rx_bad == 0
    assert pair.vessel.counters.tx_unsigned == 10   # the sender is told it forgot the key


def test_wrongly_signed_messages_are_dropped_and_counted(pair: Pair) -> None:
    codec = FleetCodec(1, 191)
    enable_signing(codec.mav, OTHER_KEY)
    for k in range(10):
        pair.vessel.send(state_packet(codec, 0.1 * k))
    assert drain(pair.gs, 10) == []
    assert pair.gs.counters.rx_bad_signature == 10 and pair.gs.counters.rx_messages == 0


def test_an_altered_signed_message_is_dropped() -> None:
    codec = FleetCodec(1, 191)
    enable_signing(codec.mav, KEY)
    packet = bytearray(state_packet(codec, 1.0))
    rx = FleetCodec(GS_SYSID, 190)
    state = enable_signing(rx.mav, KEY)
    packet[-1] ^= 0x01                      # one bit of the signature
    assert [m.get_type() for m in rx.parse(bytes(packet))] == ["BAD_DATA"]
    assert state.counters.bad_signature == 1 and state.counters.accepted == 0


def test_a_replayed_signed_packet_is_dropped(pair: Pair) -> None:
    codec = FleetCodec(1, 191)
    pair.vessel.sign_outgoing(codec.mav)
    first, second = state_packet(codec, 1.0), state_packet(codec, 1.1)
    pair.vessel.send(first)
    assert len(drain(pair.gs, 1)) == 1
    pair.vessel.send(first)                  # identical bytes again
    pair.vessel.send(second)                 # the genuine next one still passes
    pair.vessel.send(first)                  # and the old one again, later
    got = drain(pair.gs, 3)
    assert len(got) == 1 and got[0].time_usec == 1_100_000
    assert pair.gs.counters.rx_replayed == 2


def test_ground_station_broadcasts_reach_a_signed_vessel_and_forwarded_states_keep_their_signature(
        pair: Pair) -> None:
    gs_codec, v0, v1 = FleetCodec(GS_SYSID, 190), FleetCodec(1, 191), FleetCodec(2, 191)
    for c in (gs_codec, v0, v1):
        pair.gs.sign_outgoing(c.mav)
    pair.vessel.send(state_packet(v0, 1.0))
    [(msg, addr)] = [(m, a) for m, a in _recv_until(pair.gs, 1)]
    # the ground station forwards the vessel's raw bytes: a third party with the key accepts them
    third = FleetCodec(3, 191)
    enable_signing(third.mav, KEY)
    assert [m.get_type() for m in third.parse(bytes(msg.get_msgbuf()))] == ["USV_STATE"]
    pair.gs.send(gs_codec.pack(gs_codec.structure(StructureBroadcast(2.0, MissionState.RUNNING, 1, FRAME))), addr)
    got = drain(pair.vessel, 1)
    assert [m.get_type() for m in got] == ["USV_STRUCTURE"] and got[0].get_srcSystem() == GS_SYSID


def _recv_until(sock: FleetSocket, n: int, timeout_s: float = 2.0) -> list[tuple[Any, Any]]:
    out: list[tuple[Any, Any]] = []
    deadline = time.monotonic() + timeout_s
    while len(out) < n and time.monotonic() < deadline:
        out += sock.recv()
        time.sleep(0.002)
    return out


def _forge_timestamp(packet: bytes, ts: int) -> bytes:
    """A signed packet with its timestamp replaced (the signature no longer matches)."""
    b = bytearray(packet)
    b[-12:-6] = struct.pack("<Q", ts)[:6]
    return bytes(b)


def test_a_forged_packet_with_a_far_future_timestamp_does_not_block_the_stream(pair: Pair) -> None:
    # pymavlink's own check records the timestamp before checking the signature; ours must not
    codec = FleetCodec(1, 191)
    pair.vessel.sign_outgoing(codec.mav)
    pair.vessel.send(_forge_timestamp(state_packet(codec, 1.0), (1 << 48) - 1))
    pair.vessel.send(state_packet(codec, 1.1))
    got = drain(pair.gs, 2)
    assert len(got) == 1 and pair.gs.counters.rx_bad_signature == 1


def test_a_new_stream_more_than_a_minute_old_is_refused_and_a_restarted_sender_is_accepted(pair: Pair) -> None:
    now = time.time()
    old = FleetCodec(1, 191)
    enable_signing(old.mav, KEY, wall_clock=lambda: now - 120.0)
    pair.vessel.send(state_packet(old, 1.0))
    assert drain(pair.gs, 1) == [] and pair.gs.counters.rx_stale == 1
    first = FleetCodec(2, 191)
    enable_signing(first.mav, KEY, wall_clock=lambda: now)
    for k in range(50):
        pair.vessel.send(state_packet(first, 0.1 * k, vessel=1))
    assert len(drain(pair.gs, 50)) == 50
    restarted = FleetCodec(2, 191)           # a new process: same stream, a later wall clock
    enable_signing(restarted.mav, KEY, wall_clock=lambda: now + 1.0)
    pair.vessel.send(state_packet(restarted, 0.0, vessel=1))
    assert len(drain(pair.gs, 1)) == 1


def test_a_socket_without_a_key_accepts_signed_packets() -> None:
    p = Pair(key=None)
    try:
        codec = FleetCodec(1, 191)
        enable_signing(codec.mav, KEY)
        p.vessel.send(state_packet(codec, 1.0))
        assert len(drain(p.gs, 1)) == 1
        with pytest.raises(ValueError):
            p.gs.sign_outgoing(codec.mav)
    finally:
        p.close()


def test_unknown_message_ids_do_not_pass_a_signed_link(pair: Pair) -> None:
    # pymavlink decodes an id it does not know as UNKNOWN_<id> before any CRC or signature check
    codec = FleetCodec(1, 191)
    pair.vessel.sign_outgoing(codec.mav)
    head = struct.pack("<BBBBBBBHB", 0xFD, 4, 0, 0, 0, 1, 191, 0x7ABC, 0x00)
    forged = head + b"\x01\x02\x03\x04" + b"\x00\x00"
    pair.vessel.send(forged)
    pair.vessel.send(state_packet(codec, 1.0))
    got = drain(pair.gs, 2)
    assert [m.get_type() for m in got] == ["USV_STATE"]
    # unsigned, so the socket's cheap check drops it before the parser (which would count it as unknown_id)
    c = pair.gs.counters
    assert c.rx_unknown_id + c.rx_unsigned == 1 and c.rx_rejected_signing == 1 and c.rx_bad == 0


def test_a_signed_codec_parser_refuses_unknown_ids_but_an_unsigned_one_passes_them() -> None:
    head = struct.pack("<BBBBBBBHB", 0xFD, 2, 0, 0, 0, 1, 191, 0x7ABC, 0x00)
    forged = head + b"\x01\x02" + b"\x00\x00"
    plain, signed = FleetCodec(GS_SYSID, 190), FleetCodec(GS_SYSID, 190)
    state = enable_signing(signed.mav, KEY)
    assert plain.parse(forged)[0].get_type().startswith("UNKNOWN_")
    assert [m.get_type() for m in signed.parse(forged)] == ["BAD_DATA"] and state.counters.unknown_id == 1
