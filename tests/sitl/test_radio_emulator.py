"""sitl.radio: the emulated shared radio channel, its pure core and the real process over ptys and UDP."""
from __future__ import annotations

import dataclasses
import json
import os
import random
import select
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v10 import common as common_v1
from pymavlink.dialects.v20 import common

from sitl.radio import RADIO_COMPID, RADIO_SYSID, crc_extras
from sitl.radio_channel import Channel, MavlinkSplitter
from usv_common.radio_model import (
    PRESETS,
    Flow,
    frame_air_time_s,
    packet_air_time_s,
    predict_utilisation,
)

SIK57 = PRESETS["sik57"]
ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="pseudo-terminals as on Linux")


def packer(sysid: int, signed: bool = False) -> Any:
    mav = common.MAVLink(None, srcSystem=sysid, srcComponent=191)
    if signed:
        mav.signing.secret_key = bytes(range(32))
        mav.signing.link_id = 1
        mav.signing.timestamp = 1
        mav.signing.sign_outgoing = True
    return mav


def heartbeat(mav: Any) -> bytes:
    return bytes(mav.heartbeat_encode(6, 8, 0, 0, 4, 3).pack(mav))


def attitude(mav: Any, t_ms: int) -> bytes:
    return bytes(mav.attitude_encode(t_ms, 0.1, -0.2, 0.3, 0.01, 0.02, 0.03).pack(mav))


def parse(data: bytes) -> list[Any]:
    m = common.MAVLink(None)
    m.robust_parsing = True
    return [x for x in (m.parse_buffer(data) or []) if x.get_type() != "BAD_DATA"]


# ---- the splitter ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def extras() -> dict[int, int]:
    return crc_extras()


def test_splitter_returns_v1_v2_and_signed_packets_whole_even_fed_byte_by_byte(extras: dict[int, int]) -> None:
    v2 = packer(3)
    v1 = common_v1.MAVLink(None, srcSystem=4, srcComponent=1)
    signed = packer(5, signed=True)
    pkts = [heartbeat(v2), attitude(v2, 7), bytes(v1.heartbeat_encode(6, 8, 0, 0, 4, 3).pack(v1)),
            attitude(signed, 9)]
    assert pkts[2][0] == 0xFE and pkts[3][2] & 0x01 and len(pkts[3]) == len(attitude(v2, 9)) + 13
    sp = MavlinkSplitter(extras)
    out: list[bytes] = []
    for b in b"".join(pkts):
        out += sp.feed(bytes([b]))
    assert out == pkts
    assert sp.counters.garbage_b == 0 and sp.counters.packets == 4


def test_splitter_skips_and_counts_garbage_bad_crc_and_unknown_ids(extras: dict[int, int]) -> None:
    mav = packer(3)
    good = heartbeat(mav)
    broken = bytearray(attitude(mav, 1))
    broken[12] ^= 0xFF                          # payload changed: the CRC no longer matches
    unknown = bytearray(good)
    unknown[7:10] = bytes((0xAB, 0xCD, 0x7F))   # a message id no dialect has
    sp = MavlinkSplitter(extras)
    stream = b"\x00\x11garbage" + bytes(broken) + good + bytes(unknown) + good
    assert sp.feed(stream) == [good, good]
    c = sp.counters
    assert c.bad_crc >= 1 and c.unknown_id >= 1
    assert c.garbage_b == 9 + len(broken) + len(unknown)
    assert c.garbage_runs == 2                  # noise + broken packet, then the unknown one


def test_splitter_survives_random_bytes_and_finds_the_packet_after_them(extras: dict[int, int]) -> None:
    rng = random.Random(7)
    noise = bytes(rng.randrange(256) for _ in range(20000))
    good = heartbeat(packer(9))
    sp = MavlinkSplitter(extras)
    out = []
    for i in range(0, len(noise), 333):
        out += sp.feed(noise[i:i + 333])
    out += sp.feed(good)
    assert out == [good]
    assert sp.counters.garbage_b == len(noise)


# ---- the channel (pure, simulated time) --------------------------------------------------------

def run_periodic(ch: Channel, flows: list[tuple[str, bytes, float, float]], duration_s: float,
                 dt_s: float = 0.001) -> dict[str, list[bytes]]:
    """Drive a channel with periodic senders (node, packet, rate, phase) on a fake clock; what each heard."""
    heard: dict[str, list[bytes]] = {n: [] for n in ch.nodes}
    nxt = [phase for _, _, _, phase in flows]
    t = 0.0
    while t < duration_s:
        for k, (node, pkt, rate, _) in enumerate(flows):
            while nxt[k] <= t:
                ch.submit(node, pkt, t)
                nxt[k] += 1.0 / rate
        ch.advance(t)
        for node, data in ch.pop_due(t):
            heard[node].append(data)
        t += dt_s
    return heard


def test_measured_utilisation_of_periodic_flows_matches_the_prediction() -> None:
    a, b = attitude(packer(1), 1), heartbeat(packer(2))
    ch = Channel(SIK57, ["a", "b", "c"])
    run_periodic(ch, [("a", a, 20.0, 0.0), ("b", b, 10.0, 0.013), ("a", b, 5.0, 0.031)], 20.0)
    predicted = predict_utilisation(SIK57, [Flow("a", len(a), 20.0), Flow("b", len(b), 10.0),
                                            Flow("a", len(b), 5.0)])
    measured = ch.utilisation(20.0)
    assert measured == pytest.approx(predicted, rel=0.03)
    assert 0.1 < measured < 0.5


def test_every_other_node_hears_each_packet_in_order_and_the_sender_never_hears_itself() -> None:
    ch = Channel(SIK57, ["a", "b", "c"])
    pa = [attitude(packer(1), i) for i in range(10)]
    for p in pa:
        ch.submit("a", p, 0.0)
    ch.submit("b", heartbeat(packer(2)), 0.0)
    ch.advance(5.0)
    got: dict[str, list[bytes]] = {"a": [], "b": [], "c": []}
    for node, data in ch.pop_due(5.0):
        got[node].append(data)
    assert got["b"] == pa
    assert sorted(got["c"]) == sorted(pa + [heartbeat(packer(2))])
    assert [x for x in got["c"] if x in pa] == pa
    assert got["a"] == [heartbeat(packer(2))]


def test_turnaround_is_charged_only_when_the_transmitter_changes() -> None:
    ch = Channel(SIK57, ["a", "b"])
    pkt = heartbeat(packer(1))
    for _ in range(5):
        ch.submit("a", pkt, 0.0)
    ch.advance(1.0)
    assert ch.turnarounds == 0
    assert ch.busy_s == pytest.approx(5 * frame_air_time_s(SIK57, len(pkt)))
    ch.submit("b", pkt, 1.0)
    ch.submit("a", pkt, 1.0)
    ch.advance(2.0)
    assert ch.turnarounds == 2           # a -> b, b -> a
    assert ch.busy_s == pytest.approx(7 * frame_air_time_s(SIK57, len(pkt)) + 2 * SIK57.turnaround_s)


def test_delivery_waits_for_serial_air_latency_and_serial_again() -> None:
    ch = Channel(SIK57, ["a", "b"])
    pkt = attitude(packer(1), 5)
    ch.submit("a", pkt, 0.0)
    serial_s = len(pkt) / 5760.0
    expected = serial_s + packet_air_time_s(SIK57, len(pkt)) + SIK57.latency_s + serial_s
    ch.advance(expected - 1e-6)
    assert ch.pop_due(expected - 1e-6) == []
    assert ch.pop_due(expected + 1e-6) == [("b", pkt)]


def test_a_burst_beyond_the_queue_limit_is_dropped_and_counted() -> None:
    small = dataclasses.replace(SIK57, queue_limit_b=500)
    ch = Channel(small, ["a", "b"])
    pkt = heartbeat(packer(1))
    for _ in range(100):
        ch.submit("a", pkt, 0.0)          # the serial line delivers faster than the air drains small packets
    ch.advance(10.0)
    st = ch.nodes["a"].stats
    assert st.dropped_packets > 0
    assert st.dropped_packets + st.packets_sent == 100
    assert 500 - len(pkt) < st.queue_hwm_b <= 500
    assert ch.nodes["b"].stats.packets_heard == st.packets_sent
    assert ch.report(10.0)["dropped_frames"] == st.dropped_packets


def test_loss_drops_about_the_stated_fraction_per_receiver() -> None:
    lossy = dataclasses.replace(SIK57, loss=0.3)
    ch = Channel(lossy, ["a", "b", "c"], seed=3)
    pkt = heartbeat(packer(1))
    run_periodic(ch, [("a", pkt, 50.0, 0.0)], 40.0, dt_s=0.002)
    for n in ("b", "c"):
        st = ch.nodes[n].stats
        assert st.packets_heard + st.packets_lost == ch.nodes["a"].stats.packets_sent
        assert st.packets_lost / ch.nodes["a"].stats.packets_sent == pytest.approx(0.3, abs=0.05)


# ---- the real process ---------------------------------------------------------------------------

class Emulator:
    """``python -m sitl.radio`` as a child; its nodes' connection strings; stopped with SIGTERM."""

    def __init__(self, run_dir: Path, preset: str, nodes: list[str], *extra: str) -> None:
        argv = [sys.executable, "-m", "sitl.radio", "--preset", preset, "--run-dir", str(run_dir), *extra]
        for n in nodes:
            argv += ["--node", n]
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        self.run_dir = run_dir
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        self.conn: dict[str, str] = {}
        assert self.proc.stdout is not None
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            words = self.proc.stdout.readline().split()
            if not words:
                break
            if words[1] == "ready":
                return
            self.conn[words[2]] = words[3]
        self.proc.kill()
        _, err = self.proc.communicate(timeout=10)
        raise RuntimeError(f"radio emulator did not start: {err}")

    def open(self, node: str) -> int:
        """The node's end of its pty, opened as the node would (non-blocking here)."""
        _, path, _baud = self.conn[node].split(":")
        return os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)

    def stop(self) -> dict[str, Any]:
        if self.proc.poll() is None:
            self.proc.terminate()
        _, err = self.proc.communicate(timeout=10)   # waits, reads and closes the pipes
        assert self.proc.returncode == 0, err
        return dict(json.loads((self.run_dir / "radio.json").read_text()))


@pytest.fixture
def emulators(tmp_path: Path) -> Iterator[list[Emulator]]:
    started: list[Emulator] = []
    yield started
    for e in started:
        if e.proc.poll() is None:
            e.proc.kill()
        e.proc.communicate(timeout=10)


def read_for(fds: dict[str, int], duration_s: float) -> dict[str, bytes]:
    """Everything each fd yields within duration_s (bounded; select, no busy wait)."""
    got = {n: bytearray() for n in fds}
    deadline = time.monotonic() + duration_s
    while (left := deadline - time.monotonic()) > 0:
        ready, _, _ = select.select(list(fds.values()), [], [], min(left, 0.05))
        for n, fd in fds.items():
            if fd in ready:
                try:
                    got[n] += os.read(fd, 65536)
                except BlockingIOError:
                    pass
    return {n: bytes(b) for n, b in got.items()}


def test_three_nodes_hear_each_others_packets_intact_over_ptys(tmp_path: Path, emulators: list[Emulator]) -> None:
    emu = Emulator(tmp_path, "sik57", ["gs", "v0", "v1"])
    emulators.append(emu)
    assert all(c.startswith("serial:/dev/") and c.endswith(":57600") for c in emu.conn.values())
    fds = {n: emu.open(n) for n in emu.conn}
    sent = {"gs": [attitude(packer(255), i) for i in range(5)],
            "v0": [heartbeat(packer(1, signed=True)) for _ in range(3)],
            "v1": [attitude(packer(2, signed=True), 100 + i) for i in range(4)]}
    for n, pkts in sent.items():
        os.write(fds[n], b"".join(pkts))
    got = read_for(fds, 1.5)
    rep = emu.stop()
    for n, data in got.items():
        others = [p for m, pkts in sent.items() if m != n for p in pkts]
        for p in others:
            assert p in data, f"{n} did not hear a packet intact"
        senders = {m.get_srcSystem() for m in parse(data)} - {RADIO_SYSID}
        own = {"gs": 255, "v0": 1, "v1": 2}[n]
        assert own not in senders and len(senders) == 2
    assert rep["packets"] == 12 and rep["dropped_frames"] == 0
    for fd in fds.values():
        os.close(fd)


def test_radio_status_has_sik_ids_and_txbuf_falls_when_a_node_floods(tmp_path: Path,
                                                                     emulators: list[Emulator]) -> None:
    emu = Emulator(tmp_path, "sik57", ["a", "b"])
    emulators.append(emu)
    fds = {n: emu.open(n) for n in emu.conn}
    pkt = heartbeat(packer(1))
    flood = pkt * 200
    got = {n: bytearray() for n in fds}
    deadline = time.monotonic() + 2.6
    pending = bytearray()
    while (left := deadline - time.monotonic()) > 0:
        if len(pending) < len(pkt) * 20:
            pending += flood
        try:
            n_written = os.write(fds["a"], pending)   # as fast as the pty takes it: the emulator paces it
            del pending[:n_written]
        except BlockingIOError:
            pass
        ready, _, _ = select.select(list(fds.values()), [], [], min(left, 0.005))
        for n, fd in fds.items():
            if fd in ready:
                got[n] += os.read(fd, 65536)
    rep = emu.stop()
    status = {n: [m for m in parse(bytes(g)) if m.get_type() == "RADIO_STATUS"] for n, g in got.items()}
    assert status["a"] and status["b"]
    for msgs in status.values():
        for m in msgs:
            assert (m.get_srcSystem(), m.get_srcComponent()) == (51, 68) == (RADIO_SYSID, RADIO_COMPID)
            assert m.get_msgbuf()[0] == 0xFD and m.get_msgbuf()[2] & 0x01 == 0   # MAVLink 2, unsigned
            assert 0 <= m.txbuf <= 100 and m.fixed == 0
    assert min(m.txbuf for m in status["a"]) <= 20      # the flooding node's buffer is nearly full
    for msgs in status.values():                         # each radio numbers its reports: never byte-identical
        assert [m.get_seq() for m in msgs] == [k % 256 for k in range(msgs[0].get_seq(), msgs[0].get_seq() + len(msgs))]
    assert all(m.txbuf == 100 for m in status["b"])      # the quiet node's is empty
    node_a = next(n for n in rep["nodes"] if n["name"] == "a")
    assert node_a["dropped_packets"] > 0 and rep["dropped_frames"] == node_a["dropped_packets"]
    assert SIK57.queue_limit_b - len(pkt) < node_a["queue_hwm_b"] <= SIK57.queue_limit_b
    heard = [m for m in parse(bytes(got["b"])) if m.get_type() == "HEARTBEAT"]
    assert len(heard) > 100 and all(m.get_msgbuf() == pkt for m in heard)
    for fd in fds.values():
        os.close(fd)


def test_random_bytes_into_a_pty_are_counted_and_skipped(tmp_path: Path, emulators: list[Emulator]) -> None:
    emu = Emulator(tmp_path, "sik57", ["a", "b"])
    emulators.append(emu)
    fds = {n: emu.open(n) for n in emu.conn}
    rng = random.Random(11)
    noise = bytes(rng.randrange(256) for _ in range(3000))
    good = attitude(packer(3), 42)
    os.write(fds["a"], noise)
    os.write(fds["a"], good)
    got = read_for(fds, 1.4)
    rep = emu.stop()
    assert good in got["b"]
    assert [m.get_type() for m in parse(got["b"]) if m.get_srcSystem() != RADIO_SYSID] == ["ATTITUDE"]
    node_a = next(n for n in rep["nodes"] if n["name"] == "a")
    assert node_a["garbage_b"] == len(noise) and rep["garbage_b"] == len(noise)
    assert node_a["packets_sent"] == 1
    # the RADIO_STATUS at a counts the resyncs as rxerrors
    st = [m for m in parse(got["a"]) if m.get_type() == "RADIO_STATUS"]
    assert st and st[-1].rxerrors == node_a["garbage_runs"] > 0
    for fd in fds.values():
        os.close(fd)


@pytest.mark.parametrize("speedup", [1.0, 4.0])
def test_measured_utilisation_of_a_known_flow_matches_the_prediction(tmp_path: Path, emulators: list[Emulator],
                                                                     speedup: float) -> None:
    emu = Emulator(tmp_path, "sik57", ["a", "b", "c"], "--speedup", str(speedup))
    emulators.append(emu)
    fds = {n: emu.open(n) for n in emu.conn}
    pa, pb = attitude(packer(1), 1), heartbeat(packer(2))
    rate_hz, count = 20.0, 50               # simulated: 2.5 s of traffic; wall: 2.5 / speedup s
    period_wall = 1.0 / (rate_hz * speedup)
    t0 = time.monotonic()
    for k in range(count):
        for node, pkt, phase in (("a", pa, 0.0), ("b", pb, 0.5)):
            due = t0 + (k + phase) * period_wall
            while (left := due - time.monotonic()) > 0:
                read_for(fds, left)          # drain the ptys while waiting, so nothing backs up
            os.write(fds[node], pkt)
    read_for(fds, 0.3)
    rep = emu.stop()
    # the same accounting for `count` packets of each: busy seconds, not a rate (independent of the interval)
    expected_busy_s = predict_utilisation(SIK57, [Flow("a", len(pa), count), Flow("b", len(pb), count)])
    measured_busy_s = rep["utilisation"] * rep["interval_s"]
    assert rep["packets"] == 2 * count and rep["dropped_frames"] == 0
    assert measured_busy_s == pytest.approx(expected_busy_s, rel=0.03)
    # the interval is in simulated seconds: about the 2.5 s of traffic plus the tail read at the end
    assert 2.4 < rep["interval_s"] < 2.5 + 1.0 * speedup
    for fd in fds.values():
        os.close(fd)


def test_radio_json_has_the_documented_fields(tmp_path: Path, emulators: list[Emulator]) -> None:
    emu = Emulator(tmp_path, "sik250", ["gs", "v0"])
    emulators.append(emu)
    fds = {n: emu.open(n) for n in emu.conn}
    assert emu.conn["gs"].endswith(":230400")
    os.write(fds["gs"], heartbeat(packer(255)))
    read_for(fds, 0.5)
    rep = emu.stop()
    for key in ("preset", "utilisation", "frames", "dropped_frames", "bytes", "interval_s", "garbage_b", "nodes",
                "speedup", "utilisation_windows", "turnarounds", "lost_packets"):
        assert key in rep
    assert rep["preset"] == "sik250" and rep["frames"] == 1 and 0.0 <= rep["utilisation"] <= 1.0
    for node in rep["nodes"]:
        for key in ("name", "frames_sent", "frames_heard", "bytes_sent", "queue_hwm_b", "dropped_packets",
                    "garbage_b", "connection"):
            assert key in node
    assert [(n["name"], n["frames_sent"], n["frames_heard"]) for n in rep["nodes"]] == [("gs", 1, 0), ("v0", 0, 1)]
    for fd in fds.values():
        os.close(fd)


def test_radio_status_period_is_in_simulated_seconds(tmp_path: Path, emulators: list[Emulator]) -> None:
    emu = Emulator(tmp_path, "sik57", ["a", "b"], "--speedup", "10")
    emulators.append(emu)
    fds = {n: emu.open(n) for n in emu.conn}
    got = read_for(fds, 1.5)                 # 15 simulated seconds
    emu.stop()
    n_status = len([m for m in parse(got["a"]) if m.get_type() == "RADIO_STATUS"])
    assert 10 <= n_status <= 17
    for fd in fds.values():
        os.close(fd)


def test_mesh_delivers_each_datagram_to_every_other_node_over_loopback(tmp_path: Path,
                                                                       emulators: list[Emulator]) -> None:
    emu = Emulator(tmp_path, "mesh", ["gs", "v0", "v1"])
    emulators.append(emu)
    socks: dict[str, socket.socket] = {}
    targets: dict[str, tuple[str, int]] = {}
    for n, c in emu.conn.items():
        mode, host, port = c.split(":")
        assert mode == "udpmesh" and host == "127.0.0.1"
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.settimeout(0.05)
        socks[n], targets[n] = s, (host, int(port))
    for n, s in socks.items():                 # each node speaks first, so the hub learns its address
        s.sendto(f"hello {n}".encode(), targets[n])
    time.sleep(0.2)
    for s in socks.values():                   # the hellos that found someone already known
        while True:
            try:
                s.recv(2048)
            except TimeoutError:
                break
    t_send = time.monotonic()
    for n, s in socks.items():
        s.sendto(f"data from {n}".encode() * 10, targets[n])
    got: dict[str, list[bytes]] = {n: [] for n in socks}
    first_s: dict[str, float] = {}
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        for n, s in socks.items():
            try:
                got[n].append(s.recv(2048))
                first_s.setdefault(n, time.monotonic() - t_send)
            except TimeoutError:
                pass
    rep = emu.stop()
    for n in socks:
        assert sorted(got[n]) == sorted(f"data from {m}".encode() * 10 for m in socks if m != n)
        assert first_s[n] >= PRESETS["mesh"].latency_s
    assert rep["medium"] == "udp" and rep["preset"] == "mesh"
    assert all(not m.startswith(b"\xfd") for g in got.values() for m in g)   # no RADIO_STATUS on a mesh
    for s in socks.values():
        s.close()


def test_bad_arguments_exit_2_with_a_reason(tmp_path: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for args in (["--preset", "sik57", "--node", "a"], ["--preset", "sik57", "--node", "a", "--node", "a"],
                 ["--preset", "sik57", "--node", "a", "--node", "b", "--loss", "2"]):
        r = subprocess.run([sys.executable, "-m", "sitl.radio", *args], capture_output=True, text=True, env=env,
                           timeout=30, check=False)
        assert r.returncode == 2 and "usv-radio:" in r.stderr


# ---- usv-sitl --radio ---------------------------------------------------------------------------

SCENARIO = ROOT / "config" / "scenarios" / "three_line.yaml"


def test_usv_sitl_refuses_an_unknown_radio_preset(capsys: pytest.CaptureFixture[str]) -> None:
    from sitl.launcher import main

    assert main([str(SCENARIO), "--radio", "sik999"]) == 2
    assert "sik57" in capsys.readouterr().err


def test_launcher_gives_each_fleet_process_its_radio_node(tmp_path: Path) -> None:
    from sitl.launcher import SitlRun

    plain = SitlRun(str(SCENARIO), 5.0, None, None, tmp_path / "udp", signing=False)
    assert plain.gs_fleet_link() == "udpin:127.0.0.1:0"         # without --radio: today's links
    plain.gs_port = 14600
    assert plain.onboard_fleet_link(1) == "udpout:127.0.0.1:14600"
    run = SitlRun(str(SCENARIO), 5.0, None, None, tmp_path / "radio", signing=False, radio="sik57")
    try:
        child = run.start_radio()
        names = ["groundstation"] + [f"onboard-{i}" for i in range(run.sc.vessels)]
        assert sorted(run.radio_links) == sorted(names)
        assert run.gs_fleet_link() == run.radio_links["groundstation"]
        links = [run.onboard_fleet_link(i) for i in range(run.sc.vessels)]
        assert links == [run.radio_links[f"onboard-{i}"] for i in range(run.sc.vessels)]
        assert len(set(links + [run.gs_fleet_link()])) == len(names)
        assert all(c.startswith("serial:/dev/") and c.endswith(":57600") for c in links)
        assert run.onboard_fleet_link(0, fleet_port=15000) == "udpout:127.0.0.1:15000"   # a relay in between
        assert child.proc.poll() is None
    finally:
        run.fleet.stop_all()
    assert child.proc.returncode == 0                              # stopped by SIGTERM, cleanly
    rep = json.loads((tmp_path / "radio" / "radio.json").read_text())
    assert rep["preset"] == "sik57" and [n["name"] for n in rep["nodes"]] == names


@pytest.mark.sitl
@pytest.mark.parametrize("preset", ["sik57", "mesh"])
def test_a_mission_runs_end_to_end_through_the_emulated_radio(tmp_path: Path, preset: str) -> None:
    from sitl.launcher import launch

    code, metrics, fleet = launch(str(SCENARIO), 5.0, None, None, tmp_path, 240.0, live=False, radio=preset)
    assert code == 0 and metrics is not None and metrics["min_separation_m"] > 2.5
    rep = json.loads((tmp_path / "radio.json").read_text())
    assert rep["preset"] == preset and rep["frames"] > 1000 and rep["dropped_frames"] == 0
    assert 0.0 < rep["utilisation_max_window"] < 0.9
    assert all(n["packets_sent"] > 100 and n["packets_heard"] > 100 for n in rep["nodes"])
    assert all(c.proc.poll() is not None for c in fleet.children)


def test_a_node_that_does_not_read_loses_its_packets_counted_and_the_others_are_served(
        tmp_path: Path, emulators: list[Emulator]) -> None:
    emu = Emulator(tmp_path, "sik57", ["a", "b", "deaf"])
    emulators.append(emu)
    fds = {n: emu.open(n) for n in ("a", "b")}
    mav = packer(1)
    pkts = [attitude(mav, i) for i in range(250)]   # 10 kB: more than a host leaves unread
    os.write(fds["a"], b"".join(pkts[:100]))
    got = read_for({"b": fds["b"]}, 1.0)
    os.write(fds["a"], b"".join(pkts[100:]))
    got["b"] += read_for({"b": fds["b"]}, 1.6)["b"]
    # opened late: what waits for it is at most what a host's serial buffer holds, not the run's backlog
    late = os.open(emu.conn["deaf"].split(":")[1], os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    stale = read_for({"d": late}, 0.2)["d"]
    rep = emu.stop()
    assert all(p in got["b"] for p in pkts)
    deaf = next(n for n in rep["nodes"] if n["name"] == "deaf")
    assert deaf["packets_heard"] == 250 and deaf["unread_dropped_b"] > 0
    assert 0 < len(stale) <= 4096
    for fd in [*fds.values(), late]:
        os.close(fd)


def test_utilisation_windows_split_air_time_at_their_boundaries() -> None:
    ch = Channel(SIK57, ["a", "b"], window_s=1.0)
    pkt = attitude(packer(1), 1)
    run_periodic(ch, [("a", pkt, 200.0, 0.0)], 4.0)    # 200 Hz of 40 B: more than the channel carries
    rep = ch.report(4.0)
    assert len(rep["utilisation_windows"]) >= 3
    assert all(0.95 < u <= 1.0 for u in rep["utilisation_windows"])
    assert ch.nodes["a"].stats.dropped_packets > 0
