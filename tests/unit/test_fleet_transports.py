"""Issue 12, items 1 and 4: the fleet link on radios.

Serial radios over pseudo-terminal pairs (the test holds the master end, the
link opens the slave by its path, as it would /dev/ttyUSB0); IP mesh radios as
UDP broadcast and multicast on the loopback interface (127.255.255.255 and
239.255.x.x joined on 127.0.0.1: Linux delivers both to every socket bound to
the port, which is what a mesh radio's segment does); a mesh hub as a socket of
the test.  Ports are chosen by the OS; every wait is bounded.
"""
from __future__ import annotations

import os
import random
import socket
import time
import tty
from typing import Any
from collections.abc import Iterator

import pytest

from groundstation.process import GroundStation
from onboard.inbox import GS_SYSID
from usv_common.connection import check_fleet_connection
from usv_common.errors import ConfigError
from usv_common.mavlink import dialect
from usv_common.mavlink.codec import FleetCodec
from usv_common.mavlink.fleet_link import FleetSocket
from usv_common.mavlink.signing import enable_signing
from usv_common.mavlink.transports import (RADIO_COMPID, RADIO_SYSID, SerialFleetLink,
                                           SharedUdpLink, StreamFramer, open_fleet_link)
from usv_common.messages import MissionState, StructureBroadcast, VesselState
from usv_common.virtual_structure import StructureFrame

KEY = bytes(range(1, 33))
OTHER_KEY = bytes(range(101, 133))
MOD = dialect.load()
FRAME = StructureFrame(10.0, -3.0, 1.0, 0.5, 0.01, 0.0, 0.3, 0.02, 0.0, 0.7, 0.02)


def signed_codec(sysid: int, compid: int, key: bytes | None = KEY) -> FleetCodec:
    codec = FleetCodec(sysid, compid, MOD)
    if key is not None:
        enable_signing(codec.mav, key)
    return codec


def state_packet(codec: FleetCodec, t_s: float, vessel: int) -> bytes:
    vs = VesselState(t_s, vessel, 0, 1.0, 2.0, 0.1, 0.0, 1.0, 2.0, 0.0, 0.5, 0, 1)
    return codec.pack(codec.state(vs))


def structure_packet(codec: FleetCodec, t_s: float) -> bytes:
    return codec.pack(codec.structure(StructureBroadcast(t_s, MissionState.RUNNING, 1, FRAME)))


def radio_status_packet(sysid: int = RADIO_SYSID, compid: int = RADIO_COMPID, txbuf: int = 73) -> bytes:
    radio = FleetCodec(sysid, compid, MOD)   # SiK firmware never signs; a new codec: always sequence 0
    return radio.pack(MOD.MAVLink_radio_status_message(180, 170, txbuf, 40, 41, 7, 0))


def wait_for(link: Any, cond: Any, timeout_s: float = 2.0) -> list[Any]:
    """Messages received until cond() holds or the timeout."""
    out: list[Any] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        out += [m for m, _ in link.recv()]
        if cond(out):
            break
        time.sleep(0.002)
    return out


def settle(links: list[Any], quiet_s: float = 0.15) -> dict[int, list[Any]]:
    """Everything each link receives during quiet_s (a loopback datagram arrives in microseconds)."""
    got: dict[int, list[Any]] = {i: [] for i in range(len(links))}
    deadline = time.monotonic() + quiet_s
    while time.monotonic() < deadline:
        for i, link in enumerate(links):
            got[i] += [m for m, _ in link.recv()]
        time.sleep(0.002)
    return got


# ------------------------------------------------------------ connection strings
@pytest.mark.parametrize("text, mode, shared", [
    ("serial:/dev/ttyUSB0:57600", "serial", True),
    ("serial:/dev/pts/7:57600", "serial", True),
    ("udpbcast:192.168.1.255:14550", "udpbcast", True),
    ("mcast:239.255.1.1:14550", "mcast", True),
    ("mcast:239.255.1.1:14550:127.0.0.1", "mcast", True),
    ("udpmesh:127.0.0.1:14600", "udpmesh", True),
    ("udpmesh:hub.local:14600", "udpmesh", True),
    ("udpin:127.0.0.1:0", "udpin", False),
    ("udpout:10.0.0.1:14600", "udpout", False),
])
def test_fleet_connection_strings_are_accepted(text: str, mode: str, shared: bool) -> None:
    ep = check_fleet_connection(text, "--fleet", "", allow_port_0=True)
    assert (ep.mode, ep.shared) == (mode, shared)


@pytest.mark.parametrize("text, why", [
    ("serial:/dev/ttyUSB0", "serial:DEVICE:BAUD"),
    ("serial:/dev/ttyUSB0:fast", "not a number"),
    ("serial:/dev/ttyUSB0:10", "out of range"),
    ("serial:ttyUSB0:57600", "serial:DEVICE:BAUD"),
    ("mcast:10.0.0.1:14550", "not a multicast address"),
    ("mcast:239.1.1.1:14550:eth0", "not an IPv4 address"),
    ("mcast:239.1.1.1:0", "out of range"),
    ("udpbcast:broadcast:14550", "not an IPv4 address"),
    ("udpbcast:10.0.0.255:99999", "out of range"),
    ("udpmesh:-bad-:14600", "neither an IPv4 address nor a hostname"),
    ("tcp:127.0.0.1:5760", "expected udpin"),
    ("/dev/ttyUSB0,57600", "expected udpin"),
    (42, "expected a connection string"),
])
def test_fleet_connection_strings_are_refused_with_the_reason(text: Any, why: str) -> None:
    with pytest.raises(ConfigError, match=why):
        check_fleet_connection(text, "onboard.yaml", "fleet")


def test_the_point_to_point_links_stay_what_they_were() -> None:
    gs = open_fleet_link("udpin:127.0.0.1:0", key=KEY)
    try:
        assert type(gs) is FleetSocket and not gs.shared and gs.radio_status is None
    finally:
        gs.close()


# ------------------------------------------------------------ serial over pty pairs
class Pty:
    """A pseudo-terminal pair: the test writes and reads the master, the link opens the slave by its path."""

    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)

    def read_all(self, timeout_s: float = 0.2) -> bytes:
        out = bytearray()
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                out += os.read(self.master, 65536)
            except BlockingIOError:
                time.sleep(0.005)
        return bytes(out)

    def close(self) -> None:
        os.close(self.master)
        os.close(self.slave)


@pytest.fixture
def radio() -> Iterator[tuple[Pty, SerialFleetLink]]:
    pty = Pty()
    link = open_fleet_link(f"serial:{pty.path}:57600", key=KEY)
    assert isinstance(link, SerialFleetLink) and link.shared
    yield pty, link
    link.close()
    pty.close()


def test_serial_packets_go_both_ways_signed(radio: tuple[Pty, SerialFleetLink]) -> None:
    pty, link = radio
    gs, vessel = signed_codec(GS_SYSID, 190), signed_codec(1, 191)
    link.sign_outgoing(vessel.mav)
    sent = [state_packet(vessel, 0.1 * k, 0) for k in range(10)]
    for p in sent:
        link.send(p)
    assert pty.read_all() == b"".join(sent)            # whole packets, in order, nothing added
    os.write(pty.master, b"".join(structure_packet(gs, 0.1 * k) for k in range(10)))
    got = wait_for(link, lambda out: len(out) >= 10)
    assert [m.get_type() for m in got] == ["USV_STRUCTURE"] * 10 and all(m.get_signed() for m in got)
    c = link.counters
    assert c.rx_messages == 10 and c.rx_rejected_signing == 0 and c.rx_bad == 0 and c.rx_garbage_bytes == 0
    assert c.tx_datagrams == 10 and c.tx_bytes == sum(map(len, sent)) and c.tx_dropped == 0


def test_serial_refuses_unsigned_and_forged_packets(radio: tuple[Pty, SerialFleetLink]) -> None:
    pty, link = radio
    plain, forged, good = signed_codec(GS_SYSID, 190, None), signed_codec(GS_SYSID, 190, OTHER_KEY), \
        signed_codec(GS_SYSID, 190)
    stream = b"".join(structure_packet(plain, 0.1 * k) for k in range(5))
    stream += b"".join(structure_packet(forged, 0.1 * k) for k in range(5))
    stream += structure_packet(good, 1.0)              # after all that, the genuine one still passes
    os.write(pty.master, stream)
    got = wait_for(link, lambda out: len(out) >= 1)
    settle([link])
    c = link.counters
    assert [m.get_type() for m in got] == ["USV_STRUCTURE"] and got[0].get_srcSystem() == GS_SYSID
    assert c.rx_unsigned == 5 and c.rx_bad_signature == 5 and c.rx_messages == 1
    assert c.rx_garbage_bytes == 0   # refused frames are whole frames: no resynchronisation was needed


def test_serial_garbage_is_counted_and_never_raises(radio: tuple[Pty, SerialFleetLink]) -> None:
    pty, link = radio
    gs = signed_codec(GS_SYSID, 190)
    rng = random.Random(12)
    stream = bytearray()
    for k in range(20):
        junk = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 60)))
        stream += junk + structure_packet(gs, 0.1 * (k + 1))
    stream += bytes([0xFD]) * 40 + bytes([0xFE, 0xFF]) * 20   # false starts: magic bytes with nothing behind
    for off in range(0, len(stream), 512):   # within the pty's buffer
        os.write(pty.master, bytes(stream[off:off + 512]))
        wait_for(link, lambda out: False, 0.02)
    link.recv()
    c = link.counters
    # the junk may hide a magic byte that swallows a frame only if its CRC matched: none here, every frame passes
    assert c.rx_messages == 20 and c.rx_garbage_bytes > 0 and c.rx_bad_signature == 0


def test_serial_false_start_does_not_hold_back_the_frame_behind_it(radio: tuple[Pty, SerialFleetLink]) -> None:
    """A noise byte that looks like a magic byte (its 'length' reaching past what arrived) on a quiet link."""
    pty, link = radio
    gs = signed_codec(GS_SYSID, 190)
    # a MAVLink 2 header of a HEARTBEAT 'of 200 bytes': it would need 212 bytes, 90 arrive, then silence
    noise = bytes([0xFD, 200, 0, 0, 0, 1, 1, 0, 0, 0])
    os.write(pty.master, noise + structure_packet(gs, 1.0))
    got = wait_for(link, lambda out: len(out) >= 1, 1.0)
    assert [m.get_type() for m in got] == ["USV_STRUCTURE"] and link.counters.rx_garbage_bytes == len(noise)


def test_serial_packet_split_across_reads_is_joined(radio: tuple[Pty, SerialFleetLink]) -> None:
    pty, link = radio
    gs = signed_codec(GS_SYSID, 190)
    a, b = structure_packet(gs, 1.0), structure_packet(gs, 1.1)
    stream = a + b
    got: list[Any] = []
    for i in range(len(stream)):       # one byte per read: the framer keeps its buffer between reads
        os.write(pty.master, stream[i:i + 1])
        got += wait_for(link, lambda out: True, 0.05)
    got += wait_for(link, lambda out: len(got) + len(out) >= 2, 0.5)
    assert [m.get_type() for m in got] == ["USV_STRUCTURE"] * 2
    assert link.counters.rx_garbage_bytes == 0 and link.counters.rx_bad == 0


@pytest.mark.parametrize("limit, budget_s, first", [(16, 1.0, 16), (256, 0.0, SerialFleetLink.BUDGET_STRIDE)])
def test_serial_flood_is_read_in_bounded_polls_and_nothing_is_lost(radio: tuple[Pty, SerialFleetLink], limit: int,
                                                                    budget_s: float, first: int) -> None:
    """A poll parses at most MAX_PARSED_PER_POLL frames and stops on its time budget; the rest wait, in order."""
    pty, link = radio
    link.MAX_PARSED_PER_POLL, link.RECV_BUDGET_S = limit, budget_s
    gs = signed_codec(GS_SYSID, 190)
    stream = b"".join(structure_packet(gs, 0.01 * (k + 1)) for k in range(60))   # ~5 kB, within the pty's buffer
    os.write(pty.master, stream)
    time.sleep(0.05)
    got = [m for m, _ in link.recv()]
    assert len(got) == first and link.counters.rx_deferred == 1 and link.counters.rx_bytes <= link.MAX_BYTES_PER_POLL
    got += wait_for(link, lambda out: len(got) + len(out) >= 60)
    assert [m.time_usec for m in got] == [10_000 * (k + 1) for k in range(60)]
    assert link.counters.rx_replayed == 0 and link.counters.rx_garbage_bytes == 0


def test_onboard_config_takes_a_radio_fleet_link(tmp_path: Any) -> None:
    import yaml

    from groundstation.scenario import load_scenario
    from onboard.config import load_onboard

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    sc = load_scenario(os.path.join(root, "config", "scenarios", "three_line.yaml"))
    path = tmp_path / "onboard.yaml"
    for fleet in ("serial:/dev/ttyUSB0:57600", "mcast:239.255.0.1:14600", "udpmesh:10.0.0.1:14600"):
        path.write_text(yaml.safe_dump(sc.onboard_document(0, "/dev/serial0,921600", fleet)))
        assert load_onboard(str(path)).fleet == fleet
    path.write_text(yaml.safe_dump(sc.onboard_document(0, "/dev/serial0,921600", "serial:/dev/ttyUSB0:9")))
    with pytest.raises(ConfigError, match="fleet: baud rate 9 out of range"):
        load_onboard(str(path))


def test_serial_output_buffer_overflow_is_counted_not_blocking() -> None:
    pty = Pty()
    link = SerialFleetLink(f"serial:{pty.path}:57600", key=KEY)
    try:
        vessel = signed_codec(1, 191)
        link.sign_outgoing(vessel.mav)
        packets = [state_packet(vessel, 0.01 * k, 0) for k in range(3000)]   # ~200 kB; nobody reads the master
        t0 = time.perf_counter()
        for p in packets:
            link.send(p)
        elapsed = time.perf_counter() - t0
        c = link.counters
        assert elapsed < 1.0                              # a blocking write would hang here for good
        assert c.tx_dropped > 0 and c.tx_dropped + c.tx_datagrams == len(packets)
        assert len(set(map(len, packets))) == 1 and c.tx_dropped_bytes == c.tx_dropped * len(packets[0])
        assert 0 < link.tx_queued_bytes <= SerialFleetLink.TX_BUFFER_BYTES
        # the reader comes back: the queue drains, and what arrives is whole frames only
        data = bytearray()
        deadline = time.monotonic() + 3.0
        while link.tx_queued_bytes and time.monotonic() < deadline:
            data += pty.read_all(0.01)
            link.recv()                                   # each poll drains the queue
        data += pty.read_all(0.05)
        assert link.tx_queued_bytes == 0
        framer = StreamFramer(MOD)
        frames = []
        for off in range(0, len(data), 4096):
            framer.feed(bytes(data[off:off + 4096]))
            frames += framer.frames(10_000)
        assert len(frames) == c.tx_datagrams and framer.garbage_bytes == 0 and not framer.buf
    finally:
        link.close()
        pty.close()


def test_radio_status_is_taken_unsigned_on_serial_and_only_informs(radio: tuple[Pty, SerialFleetLink]) -> None:
    pty, link = radio
    gs = signed_codec(GS_SYSID, 190)
    os.write(pty.master, radio_status_packet(txbuf=73) + structure_packet(gs, 1.0))
    got = wait_for(link, lambda out: len(out) >= 1)
    settle([link], 0.05)
    assert [m.get_type() for m in got] == ["USV_STRUCTURE"]   # the radio's message is never handed on
    rs = link.radio_status
    assert rs is not None and (rs.txbuf_pct, rs.rssi, rs.remrssi, rs.rxerrors) == (73, 180, 170, 7)
    assert abs(rs.rx_s - time.monotonic()) < 5.0
    assert link.counters.rx_radio_status == 1 and link.counters.rx_unsigned == 0
    # the same bytes again (a status unchanged, its sequence number wrapped): still news, its time renewed
    time.sleep(0.01)
    os.write(pty.master, radio_status_packet(txbuf=73))
    settle([link], 0.1)
    again = link.radio_status
    assert link.counters.rx_radio_status == 2 and link.counters.rx_duplicate == 0
    assert again is not None and again.rx_s > rs.rx_s
    # unsigned, but not from the radio's ids: refused like any unsigned packet, and it informs nothing
    os.write(pty.master, radio_status_packet(sysid=1, compid=191, txbuf=5))
    settle([link], 0.1)
    assert link.counters.rx_unsigned == 1 and link.radio_status is again
    # any other message unsigned from the radio's ids: refused
    radio_ids = FleetCodec(RADIO_SYSID, RADIO_COMPID, MOD)
    os.write(pty.master, radio_ids.pack(radio_ids.structure(StructureBroadcast(2.0, MissionState.RUNNING, 1, FRAME))))
    settle([link], 0.1)
    assert link.counters.rx_unsigned == 2 and link.counters.rx_messages == 1


def test_radio_status_unsigned_is_refused_on_udp() -> None:
    gs = FleetSocket("udpin:127.0.0.1:0", key=KEY)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sender.sendto(radio_status_packet(), ("127.0.0.1", int(gs.address.rsplit(":", 1)[1])))
        wait_for(gs, lambda out: gs.counters.rx_datagrams >= 1)
        assert gs.counters.rx_unsigned == 1 and gs.counters.rx_messages == 0
    finally:
        gs.close()
        sender.close()


def test_serial_duplicate_is_dropped_as_a_duplicate_not_a_replay(radio: tuple[Pty, SerialFleetLink]) -> None:
    pty, link = radio
    gs = signed_codec(GS_SYSID, 190)
    p = structure_packet(gs, 1.0)
    os.write(pty.master, p + p)        # a multipoint radio repeating a frame
    got = wait_for(link, lambda out: len(out) >= 1)
    settle([link], 0.1)
    assert len(got) == 1 and link.counters.rx_duplicate == 1 and link.counters.rx_replayed == 0


def test_serial_replay_after_the_duplicate_window_is_refused_as_a_replay(radio: tuple[Pty, SerialFleetLink]) -> None:
    pty, link = radio
    link.dups.window_s = 0.0          # as if the copy came back long after: no longer a mesh's duplicate
    gs = signed_codec(GS_SYSID, 190)
    p = structure_packet(gs, 1.0)
    os.write(pty.master, p)
    assert len(wait_for(link, lambda out: len(out) >= 1)) == 1
    time.sleep(0.01)
    os.write(pty.master, p)
    settle([link], 0.1)
    assert link.counters.rx_replayed == 1 and link.counters.rx_duplicate == 0 and link.counters.rx_messages == 1


# ------------------------------------------------------------ broadcast and multicast on loopback
@pytest.fixture
def shared_port() -> Iterator[int]:
    """A UDP port chosen by the OS, held (with the reuse options every node sets) for the test's duration."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    s.bind(("", 0))
    yield s.getsockname()[1]
    s.close()


def shared_links(kind: str, port: int, n: int = 3, key: bytes | None = KEY) -> list[SharedUdpLink]:
    text = {"mcast": f"mcast:239.255.77.{port % 250 + 1}:{port}:127.0.0.1",
            "udpbcast": f"udpbcast:127.255.255.255:{port}"}[kind]
    links = [open_fleet_link(text, key=key) for _ in range(n)]
    assert all(isinstance(x, SharedUdpLink) and x.shared for x in links)
    return links  # type: ignore[return-value]


@pytest.mark.parametrize("kind", ["mcast", "udpbcast"])
def test_one_datagram_reaches_every_other_node_once_and_the_echo_is_dropped(kind: str, shared_port: int) -> None:
    links = shared_links(kind, shared_port)
    try:
        codecs = [signed_codec(GS_SYSID, 190), signed_codec(1, 191), signed_codec(2, 191)]
        for link, codec in zip(links, codecs):
            link.sign_outgoing(codec.mav)
        links[0].send(structure_packet(codecs[0], 1.0), ("10.9.9.9", 1))   # addr is ignored: one send
        links[1].send(state_packet(codecs[1], 1.0, 0))
        got = settle(links, 0.3)
        kinds = {i: sorted(m.get_type() for m in got[i]) for i in got}
        assert kinds == {0: ["USV_STATE"], 1: ["USV_STRUCTURE"], 2: ["USV_STATE", "USV_STRUCTURE"]}
        assert [x.counters.tx_datagrams for x in links] == [1, 1, 0]
        assert [x.counters.rx_own_echo for x in links] == [1, 1, 0]
        assert all(x.counters.rx_rejected_signing == 0 and x.counters.rx_duplicate == 0 for x in links)
    finally:
        for x in links:
            x.close()


@pytest.mark.parametrize("kind", ["mcast", "udpbcast"])
def test_duplicates_are_dropped_and_counted_not_taken_for_replays(kind: str, shared_port: int) -> None:
    links = shared_links(kind, shared_port, n=2)
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)   # a mesh node repeating a packet
    raw.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
    raw.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1"))
    try:
        gs = signed_codec(GS_SYSID, 190)
        p, q = structure_packet(gs, 1.0), structure_packet(gs, 1.1)
        assert links[0].remote is not None
        for data in (p, p, p, q, q):
            raw.sendto(data, links[0].remote)
        got = settle(links, 0.3)
        for i in range(2):
            assert [m.time_usec for m in got[i]] == [1_000_000, 1_100_000]
            c = links[i].counters
            assert c.rx_duplicate == 3 and c.rx_replayed == 0 and c.rx_messages == 2
    finally:
        raw.close()
        for x in links:
            x.close()


@pytest.mark.parametrize("kind", ["mcast", "udpbcast"])
def test_broadcast_refuses_unsigned_and_forged_packets(kind: str, shared_port: int) -> None:
    links = shared_links(kind, shared_port, n=2)
    attacker = SharedUdpLink(links[0].address, key=None)   # on the segment, without the key
    try:
        plain, forged = signed_codec(GS_SYSID, 190, None), signed_codec(GS_SYSID, 190, OTHER_KEY)
        for k in range(4):
            attacker.send(structure_packet(plain, 0.1 * k))
            attacker.send(structure_packet(forged, 0.1 * k))
        got = settle(links, 0.3)
        assert got == {0: [], 1: []}
        for x in links:
            assert x.counters.rx_unsigned == 4 and x.counters.rx_bad_signature == 4
    finally:
        attacker.close()
        for x in links:
            x.close()


# ------------------------------------------------------------ a mesh hub, the ground station and three vessels
class Hub:
    """A tiny mesh hub: each datagram goes to every other node that has spoken; copies=2 repeats it."""

    def __init__(self, copies: int = 1) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.copies = copies
        self.nodes: list[tuple[str, int]] = []
        self.heard: list[tuple[int, bytes]] = []      # (node in the order first heard, datagram)

    def connection_for(self, node: int) -> str:
        return f"udpmesh:127.0.0.1:{self.sock.getsockname()[1]}"

    def pump(self) -> None:
        for _ in range(10_000):
            try:
                data, addr = self.sock.recvfrom(65535)
            except BlockingIOError:
                return
            if addr not in self.nodes:
                self.nodes.append(addr)
            self.heard.append((self.nodes.index(addr), data))
            for node in self.nodes:
                if node != addr:
                    for _ in range(self.copies):
                        self.sock.sendto(data, node)

    def count(self, node: int, msgid: int) -> int:
        """Packets from node carrying msgid (MAVLink 2 frames)."""
        return sum(1 for a, d in self.heard if a == node and d[7] | (d[8] << 8) | (d[9] << 16) == msgid)

    def close(self) -> None:
        self.sock.close()


class PtyRadio(Hub):
    """Serial radios in one net: a pty per node; every frame a node writes reaches every other node's port,
    and each port gets its radio's RADIO_STATUS now and then (unsigned, system 51 component 68)."""

    def __init__(self, nodes: int) -> None:
        self.ptys = [Pty() for _ in range(nodes)]
        self.framers = [StreamFramer(MOD) for _ in range(nodes)]
        self.heard = []
        self.pumps = 0
        self.lost = 0

    def connection_for(self, node: int) -> str:
        return f"serial:{self.ptys[node].path}:57600"

    def _write(self, node: int, data: bytes) -> None:
        try:
            os.write(self.ptys[node].master, data)
        except BlockingIOError:
            self.lost += 1

    def pump(self) -> None:
        self.pumps += 1
        for i, pty in enumerate(self.ptys):
            try:
                self.framers[i].feed(os.read(pty.master, 65536))
            except BlockingIOError:
                pass
            for frame in self.framers[i].frames(10_000):
                self.heard.append((i, frame))
                for j in range(len(self.ptys)):
                    if j != i:
                        self._write(j, frame)
            if self.pumps % 10 == 1:
                self._write(i, radio_status_packet(txbuf=90 - i))

    def close(self) -> None:
        for pty in self.ptys:
            pty.close()


class ManualClock:
    def __init__(self) -> None:
        self.t_s = 0.0

    def now(self) -> float:
        return self.t_s

    def sleep(self, seconds: float) -> None:
        self.t_s += max(0.0, seconds)


@pytest.mark.parametrize("medium", ["mesh", "serial"])
def test_ground_station_and_three_vessels_over_a_shared_medium(tmp_path: Any, medium: str) -> None:
    """The GS sends each packet once, forwards nothing; the vessels hear each other's states directly.

    mesh: a UDP hub that delivers everything twice; serial: a pty per node and a radio net between them."""
    import yaml

    from groundstation.scenario import load_scenario
    from onboard.config import load_onboard
    from onboard.process import Onboard
    from onboard.vehicle import VehicleLink

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    sc = load_scenario(os.path.join(root, "config", "scenarios", "three_line.yaml"))
    hub = Hub(copies=2) if medium == "mesh" else PtyRadio(4)
    clock = ManualClock()
    gs_link = open_fleet_link(hub.connection_for(0), key=KEY)
    gs = GroundStation(sc, gs_link, clock, sc.origin, None)
    gs_link.sign_outgoing(gs.codec.mav)
    autopilots, vessels, links = [], [], []
    try:
        for v in range(3):
            ap = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)   # an autopilot that never answers: no fix
            ap.bind(("127.0.0.1", 0))
            autopilots.append(ap)
            vlink = VehicleLink(f"udpout:127.0.0.1:{ap.getsockname()[1]}", v + 1)
            fleet = open_fleet_link(hub.connection_for(v + 1), key=KEY)
            links.append((vlink, fleet))
            cfg_path = tmp_path / f"onboard-{v}.yaml"
            cfg_path.write_text(yaml.safe_dump(sc.onboard_document(v, vlink.connection, fleet.address)))
            ob = Onboard(load_onboard(str(cfg_path)).node, vlink, fleet, clock)
            fleet.sign_outgoing(ob.codec.mav)
            vessels.append(ob)
        t = 0.0
        while t < 3.0:
            t += 0.05
            clock.t_s = t
            gs.tick(t)
            hub.pump()
            for ob in vessels:
                ob.tick(t)
            hub.pump()
            time.sleep(0.002)
        for ob in vessels:            # what is still on its way
            ob.tick(t)
        gs.tick(t)
        hub.pump()
        assert gs_link.counters.tx_datagrams >= gs.counters.broadcasts > 40
        # each structure packet once on the medium, whatever the number of vessels (the GS spoke first)
        assert hub.count(0, MOD.MAVLINK_MSG_ID_USV_STRUCTURE) == gs.counters.broadcasts
        assert gs.counters.forwarded == 0 and gs.counters.forwarded_bytes == 0
        for ob in vessels:
            others = {0, 1, 2} - {ob.cfg.vessel}
            assert set(ob.inbox.neighbours) == others         # heard directly, none forwarded
            assert ob.inbox.broadcast is not None and ob.inbox.origin is not None
            assert ob.fleet.counters.rx_replayed == 0
            if medium == "mesh":
                assert ob.fleet.counters.rx_duplicate > 0
            else:   # the radio's own word informs the link, never the inbox
                assert ob.fleet.radio_status is not None and ob.fleet.radio_status.txbuf_pct == 89 - ob.cfg.vessel
                assert "RADIO_STATUS" not in ob.inbox.unknown and ob.fleet.counters.rx_radio_status > 5
            assert ob.fleet.counters.rx_rejected_signing == 0
            assert not any(k.startswith("USV_STATE") for k in ob.inbox.rejected)
        # the vessels acknowledged the shape the GS announced once per period, not once per vessel
        assert all(v.acked_version == gs.gs.shape_version for v in gs.vessels.values())
        # a vessel cannot speak as the ground station: its structure broadcast is refused by the others
        rogue = vessels[0]
        rogue.fleet.send(rogue.codec.pack(rogue.codec.structure(StructureBroadcast(t + 9.0, MissionState.ABORTED,
                                                                                   1, FRAME))))
        hub.pump()
        for ob in vessels[1:]:
            ob.tick(t + 0.05)
            assert ob.inbox.rejected["USV_STRUCTURE: not from the ground station"] >= 1
            assert ob.inbox.broadcast is not None and ob.inbox.broadcast.mission != MissionState.ABORTED
        # a key holder under the ground station's own id: the ground station hears it and says so
        impostor = signed_codec(GS_SYSID, 190)
        rogue.fleet.send(impostor.pack(impostor.mod.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)))
        hub.pump()
        gs.tick(t + 0.05)
        assert gs.counters.rejected.get("HEARTBEAT: another node speaks as the ground station") == 1
    finally:
        gs_link.close()
        for vlink, fleet in links:
            vlink.close()
            fleet.close()
        for ap in autopilots:
            ap.close()
        hub.close()
