"""Issue 15, items 2, 3 and 12 (onboard side): the vehicle link hears only its vehicle, every field is
packed within its type, a restarted receiver refuses replays, and a junk flood costs a bounded receive budget.

Sockets on 127.0.0.1 with OS-chosen ports; every wait is bounded.
"""
from __future__ import annotations

import math
import os
import socket
import time
from typing import Any

import pytest

from onboard.vehicle import VehicleLink
from tests.helpers.scenario import SC
from usv_common.mavlink import dialect
from usv_common.mavlink.codec import FleetCodec
from usv_common.mavlink.fleet_link import FleetSocket
from usv_common.mavlink.signing import enable_signing
from usv_common.messages import MissionState, StructureBroadcast
from usv_common.virtual_structure import StructureFrame

KEY = bytes(range(1, 33))
GS_SYSID = 250
MOD = dialect.load()
FRAME = StructureFrame(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)


def _udp() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    return s


class ManualClock:
    """Sim time the test sets."""

    def __init__(self) -> None:
        self.t_s = 0.0

    def now(self) -> float:
        return self.t_s

    def sleep(self, seconds: float) -> None:
        self.t_s += max(0.0, seconds)


def _heartbeat(sysid: int, custom_mode: int, comp: int = 1) -> bytes:
    mav = MOD.MAVLink(None, srcSystem=sysid, srcComponent=comp)
    return bytes(MOD.MAVLink_heartbeat_message(11, 3, 128 | 1, custom_mode, 4, 3).pack(mav))


def _poll_until(link: VehicleLink, cond: Any, timeout_s: float = 2.0) -> list[Any]:
    got: list[Any] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        got += link.poll(time.monotonic())
        if cond():
            break
        time.sleep(0.005)
    return got


# ------------------------------------------------------------ item 2: every field within its type
def test_a_px4_custom_mode_of_1000_packs_into_usv_vessel_link_clamped_and_counted() -> None:
    codec = FleetCodec(GS_SYSID, 190)
    data = codec.pack(MOD.MAVLink_usv_vessel_link_message(0.1, 0.2, 0, 0, 1000, 1))   # mode is uint8
    [m] = FleetCodec(1, 191).parse(data)
    assert m.get_type() == "USV_VESSEL_LINK" and m.mode == 255 and m.armed == 1
    assert codec.pack_counters.clamped == 1 and codec.pack_counters.dropped == 0


def test_a_value_with_no_encoding_is_dropped_and_counted_not_raised() -> None:
    codec = FleetCodec(GS_SYSID, 190)
    assert codec.pack(MOD.MAVLink_usv_vessel_link_message(0.1, 0.2, 0, 0, math.nan, 1)) == b""
    assert codec.pack_counters.dropped == 1


def _hostile_args(cls: Any) -> list[Any]:
    """Constructor arguments of a dialect message, each far outside its field's type."""
    types = dict(zip(cls.fieldnames, cls.fieldtypes))
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    args: list[Any] = []
    for k, name in enumerate(cls.fieldnames):
        t, n = types[name], lengths[name]
        if t == "char":
            args.append(b"x" * (n + 40))
        elif t in ("float", "double"):
            v = 1e39 if k % 2 else -1e300
            args.append([v] * (n + 3) if n else v)
        else:
            v = (1 << 70) if k % 2 else -(1 << 70)
            args.append([v] * (n - 1) if n else v)
    return args


MESSAGE_CLASSES = sorted({c for c in MOD.mavlink_map.values()}, key=lambda c: c.msgname)


@pytest.mark.parametrize("cls", MESSAGE_CLASSES, ids=lambda c: c.msgname)
def test_every_message_of_the_dialect_packs_with_hostile_values(cls: Any) -> None:
    codec = FleetCodec(GS_SYSID, 190)
    enable_signing(codec.mav, KEY)
    data = codec.pack(cls(*_hostile_args(cls)))
    numeric = any(t != "char" for t in cls.fieldtypes)   # an over-long string is cut by struct itself
    assert data and codec.pack_counters.clamped == int(numeric) and codec.pack_counters.dropped == 0
    rx = FleetCodec(1, 191)
    enable_signing(rx.mav, KEY)
    [m] = rx.parse(data)
    assert m.get_type() == cls.msgname


def test_px4_custom_mode_1000_end_to_end_vehicle_to_onboard_to_ground_station_status(tmp_path: Any) -> None:
    """A PX4-like autopilot (custom_mode 1000) -> usv-onboard relays it signed -> the ground station's
    status reply packs it into USV_VESSEL_LINK.mode (uint8): no struct.error may escape."""
    from groundstation.process import GroundStation
    from groundstation.scenario import load_scenario
    from onboard.config import load_onboard
    from onboard.process import Onboard

    sc = load_scenario(SC / "three_line.yaml")
    gs_fleet = FleetSocket("udpin:127.0.0.1:0", key=KEY)
    control = FleetSocket("udpin:127.0.0.1:0", key=KEY)
    clock = ManualClock()
    gs = GroundStation(sc, gs_fleet, clock, sc.origin, None, control=control)
    gs.fleet.sign_outgoing(gs.codec.mav)
    autopilot = _udp()
    link = VehicleLink(f"udpout:127.0.0.1:{autopilot.getsockname()[1]}", 1)
    fleet = FleetSocket(gs_fleet.address.replace("udpin", "udpout"), key=KEY)
    import yaml
    cfg_path = tmp_path / "onboard.yaml"
    cfg_path.write_text(yaml.safe_dump(sc.onboard_document(0, link.connection, fleet.address)))
    ob = Onboard(load_onboard(str(cfg_path)).node, link, fleet, clock)
    fleet.sign_outgoing(ob.codec.mav)
    try:
        link.heartbeat()                                   # the autopilot learns where we are
        deadline = time.monotonic() + 2.0
        peer = None
        while peer is None and time.monotonic() < deadline:
            try:
                _, peer = autopilot.recvfrom(4096)
            except BlockingIOError:
                time.sleep(0.005)
        assert peer is not None
        autopilot.sendto(_heartbeat(1, 1000), peer)        # PX4: custom_mode above 255
        t = 0.0
        while gs.vessels[0].mode is None and t < 2.0:
            t += 0.05
            clock.t_s = t
            ob.tick(t)
            time.sleep(0.01)
            gs.tick(t)
        assert gs.vessels[0].mode == 1000
        client = _udp()
        try:
            gs._reply(1, True, "ok", client.getsockname()[:2], status=True, now=t)   # `usv-gs status`
        finally:
            client.close()
        assert gs.codec.pack_counters.clamped >= 1
    finally:
        for s in (gs_fleet, control, fleet):
            s.close()
        link.close()
        autopilot.close()


# ------------------------------------------------------------ item 2: the vehicle link hears only its vehicle
def test_udpout_vehicle_link_drops_a_strangers_heartbeat_and_a_wrong_system_id() -> None:
    autopilot, stranger = _udp(), _udp()
    link = VehicleLink(f"udpout:127.0.0.1:{autopilot.getsockname()[1]}", 1)
    try:
        link.heartbeat()
        time.sleep(0.05)
        _, me = autopilot.recvfrom(4096)
        assert me[0] == "127.0.0.1"                          # bound to loopback, not 0.0.0.0
        stranger.sendto(_heartbeat(1, 1000), me)             # the attacker: right sysid, wrong address
        autopilot.sendto(_heartbeat(7, 1000), me)            # the right address, another system
        _poll_until(link, lambda: link.rejected["sysid"] >= 1)
        time.sleep(0.05)
        link.poll(time.monotonic())
        assert link.view.sysid is None and link.view.mode is None
        # the stranger's datagram is dropped by the kernel (connected socket), or here if connect was refused
        assert link.rejected["address"] <= 1 and link.rejected["sysid"] == 1
        autopilot.sendto(_heartbeat(1, 15), me)              # the vehicle itself
        _poll_until(link, lambda: link.view.mode is not None)
        assert link.view.sysid == 1 and link.view.mode == 15
    finally:
        link.close()
        autopilot.close()
        stranger.close()


def test_udpin_vehicle_link_locks_to_the_first_vehicle_heard() -> None:
    link = VehicleLink("udpin:127.0.0.1:0", 1)
    port = link.conn.port.getsockname()[1]
    autopilot, stranger = _udp(), _udp()
    try:
        autopilot.sendto(_heartbeat(1, 15), ("127.0.0.1", port))
        _poll_until(link, lambda: link.view.mode is not None)
        assert link.view.mode == 15
        stranger.sendto(_heartbeat(1, 4), ("127.0.0.1", port))
        _poll_until(link, lambda: link.rejected["address"] >= 1)
        assert link.view.mode == 15 and link.rejected["address"] == 1
        link.set_mode(4)                                     # commands go to the vehicle only
        time.sleep(0.05)
        with pytest.raises(BlockingIOError):
            stranger.recvfrom(4096)
        assert autopilot.recvfrom(4096)[0]
    finally:
        link.close()
        autopilot.close()
        stranger.close()


# ------------------------------------------------------------ item 3: a restarted receiver refuses replays
def test_a_signed_abort_replayed_to_a_restarted_receiver_is_refused_and_counted() -> None:
    gs_codec = FleetCodec(GS_SYSID, 190)
    enable_signing(gs_codec.mav, KEY, wall_clock=lambda: time.time() - 9.0)   # captured 9 s ago
    abort = gs_codec.pack(gs_codec.structure(StructureBroadcast(5.0, MissionState.ABORTED, 1, FRAME)))
    restarted = FleetCodec(1, 191)                        # a new onboard process, same key
    state = enable_signing(restarted.mav, KEY)
    assert [m.get_type() for m in restarted.parse(abort)] == ["BAD_DATA"]
    assert state.counters.stale == 1 and state.counters.accepted == 0
    fresh = FleetCodec(GS_SYSID, 190)                     # the live ground station still gets through
    enable_signing(fresh.mav, KEY)
    ok = fresh.pack(fresh.structure(StructureBroadcast(6.0, MissionState.RUNNING, 1, FRAME)))
    assert [m.get_type() for m in restarted.parse(ok)] == ["USV_STRUCTURE"]


# ------------------------------------------------------------ item 12: a junk flood costs a bounded budget
def test_a_junk_flood_from_the_peer_does_not_starve_a_genuine_packet() -> None:
    gs = _udp()
    gs.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 22)
    vessel = FleetSocket(f"udpout:127.0.0.1:{gs.getsockname()[1]}", key=KEY)
    vessel.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    parses = [0]
    parse = vessel.rx.parse_buffer

    def counting(data: bytes) -> Any:
        parses[0] += 1
        return parse(data)

    vessel.rx.parse_buffer = counting
    forger = FleetCodec(GS_SYSID, 190)
    enable_signing(forger.mav, bytes(32 - 1) + b"\x01")   # another key: well formed, wrongly signed
    forged = forger.pack(forger.structure(StructureBroadcast(1.0, MissionState.ABORTED, 1, FRAME)))
    junk = [os.urandom(60), b"\xfd" + os.urandom(40), forged]
    genuine_codec = FleetCodec(GS_SYSID, 190)
    enable_signing(genuine_codec.mav, KEY)
    genuine = genuine_codec.pack(genuine_codec.structure(StructureBroadcast(2.0, MissionState.RUNNING, 1, FRAME)))
    me = vessel.sock.getsockname()[:2]
    try:
        n_junk = 3000
        for k in range(n_junk):
            gs.sendto(junk[k % 3], me)
        gs.sendto(genuine, me)
        got: list[Any] = []
        calls, worst_s = 0, 0.0
        deadline = time.monotonic() + 5.0
        while not got and time.monotonic() < deadline:
            t0 = time.perf_counter()
            got = vessel.recv()
            worst_s = max(worst_s, time.perf_counter() - t0)
            calls += 1
        assert [m.get_type() for m, _ in got] == ["USV_STRUCTURE"]
        # junk never reached pymavlink's parser: rejected by the cheap checks (magic, length, signature)
        assert parses[0] == 1
        c = vessel.counters
        arrived = c.rx_datagrams
        assert c.rx_prefiltered == arrived - 1 and c.rx_bad_signature >= 1 and c.rx_bad >= 1
        assert calls <= 20                        # a few ticks, not one per junk datagram
        assert worst_s < 0.02                     # one call's work is bounded (budget 3 ms, generous margin)
    finally:
        vessel.close()
        gs.close()


def test_the_parse_budget_is_honoured_for_genuine_looking_traffic() -> None:
    gs = _udp()
    vessel = FleetSocket(f"udpout:127.0.0.1:{gs.getsockname()[1]}")   # no key: everything well formed parses
    vessel.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    codec = FleetCodec(GS_SYSID, 190)
    pkt = codec.pack(codec.structure(StructureBroadcast(2.0, MissionState.RUNNING, 1, FRAME)))
    me = vessel.sock.getsockname()[:2]
    try:
        for _ in range(vessel.MAX_PARSED_PER_POLL + 50):
            gs.sendto(pkt, me)
        time.sleep(0.05)
        first = vessel.recv()
        assert len(first) <= vessel.MAX_PARSED_PER_POLL and vessel.counters.rx_deferred >= 1
        rest: list[Any] = []
        deadline = time.monotonic() + 2.0
        while len(first) + len(rest) < vessel.MAX_PARSED_PER_POLL + 50 and time.monotonic() < deadline:
            rest += vessel.recv()
        assert len(first) + len(rest) == vessel.MAX_PARSED_PER_POLL + 50   # deferred, not lost
    finally:
        vessel.close()
        gs.close()


def test_a_restarted_receiver_with_a_stream_table_refuses_a_replay_captured_just_before(tmp_path: Any) -> None:
    """Within the start margin only the saved stream table can tell: the packet was accepted before."""
    path = str(tmp_path / "key.streams")
    gs_codec = FleetCodec(GS_SYSID, 190)
    enable_signing(gs_codec.mav, KEY)
    first = gs_codec.pack(gs_codec.structure(StructureBroadcast(5.0, MissionState.ABORTED, 1, FRAME)))
    before = FleetCodec(1, 191)
    s1 = enable_signing(before.mav, KEY, state_path=path)
    assert [m.get_type() for m in before.parse(first)] == ["USV_STRUCTURE"]
    s1.save_state(force=True)                              # as FleetSocket.close() does, and every second
    assert os.stat(path).st_mode & 0o077 == 0
    after = FleetCodec(1, 191)                             # restarted within the start margin
    s2 = enable_signing(after.mav, KEY, state_path=path)
    assert [m.get_type() for m in after.parse(first)] == ["BAD_DATA"] and s2.counters.replayed == 1
    nxt = gs_codec.pack(gs_codec.structure(StructureBroadcast(5.1, MissionState.RUNNING, 1, FRAME)))
    assert [m.get_type() for m in after.parse(nxt)] == ["USV_STRUCTURE"]


def test_a_malformed_stream_table_is_ignored_not_fatal(tmp_path: Any) -> None:
    path = tmp_path / "key.streams"
    path.write_bytes(b"\xff{not json")
    state = enable_signing(FleetCodec(1, 191).mav, KEY, state_path=str(path))
    assert state.stream_timestamps == {}


def test_a_stream_table_that_cannot_be_written_does_not_stop_the_checks(tmp_path: Any) -> None:
    rx = FleetCodec(1, 191)
    state = enable_signing(rx.mav, KEY, state_path=str(tmp_path / "missing" / "key.streams"))
    gs_codec = FleetCodec(GS_SYSID, 190)
    enable_signing(gs_codec.mav, KEY)
    pkt = gs_codec.pack(gs_codec.structure(StructureBroadcast(1.0, MissionState.RUNNING, 1, FRAME)))
    assert [m.get_type() for m in rx.parse(pkt)] == ["USV_STRUCTURE"] and state.counters.accepted == 1


def test_a_vehicle_command_outside_its_types_is_dropped_and_counted_not_raised_nor_clamped() -> None:
    autopilot = _udp()
    link = VehicleLink(f"udpout:127.0.0.1:{autopilot.getsockname()[1]}", 1)
    try:
        link.set_mode(1 << 40)                                  # a float param of 1.1e12 packs; the autopilot refuses
        link.speed_yaw_rate(1e39, 0.0, 0)                       # float32 overflow: struct refuses
        link._send(MOD.MAVLink_command_long_message(1, 1, 1 << 20, 0, 0, 0, 0, 0, 0, 0, 0))   # uint16 command
        assert link.pack_counters.dropped == 2
    finally:
        link.close()
        autopilot.close()
