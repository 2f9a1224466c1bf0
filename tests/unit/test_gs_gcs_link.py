"""Issue 15, items 1 and 12: what the ground station takes in on its GCS and control ports.

Real UDP sockets on 127.0.0.1 (OS-chosen ports); the ground station's receive
paths are driven tick by tick with a still clock.
"""
from __future__ import annotations

import socket
import time
from pathlib import Path

import pytest

from groundstation.control import CMD_STATUS
from groundstation.gcs_link import GcsLink, gcs_verdict, parse_sysids
from groundstation.process import GroundStation
from groundstation.scenario import load_scenario
from usv_common.errors import ConfigError
from usv_common.mavlink import dialect
from usv_common.mavlink.fleet_link import FleetSocket
from usv_common.mavlink.parser import reset_parser
from usv_common.mavlink.signing import enable_signing, is_signed_frame

SC = Path(__file__).resolve().parents[2] / "config" / "scenarios"
MAV_CMD_COMPONENT_ARM_DISARM = 400
GCS_KEY = bytes(range(1, 33))


class _StillClock:
    def now(self) -> float:
        return 0.0

    def sleep(self, seconds: float) -> None:
        pass


def _udp() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(0.02)
    return s


def _drain(sock: socket.socket, seconds: float = 0.3) -> list[bytes]:
    out = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            out.append(sock.recvfrom(65535)[0])
        except TimeoutError:
            if out:
                break
    return out


class Rig:
    """A ground station whose vessel 0 is a plain socket, a legitimate GCS and an attacker."""

    def __init__(self, gcs_conn: str | None, key: bytes | None = None, sysids=(255, 254)) -> None:
        self.mod = dialect.load()
        self.sc = load_scenario(SC / "three_line.yaml")
        self.vessel = _udp()
        self.gcs_peer = _udp()
        self.attacker = _udp()
        conn = gcs_conn or f"udpout:127.0.0.1:{self.gcs_peer.getsockname()[1]}"
        self.gcs_sock = FleetSocket(conn, key=key)
        self.fleet = FleetSocket("udpin:127.0.0.1:0")
        self.control = FleetSocket("udpin:127.0.0.1:0")
        # the default rules need no GcsLink: a bare socket gets them (as `usv-gs run --gcs` without options)
        gcs = self.gcs_sock if key is None and tuple(sysids) == (255, 254) else GcsLink(self.gcs_sock, sysids, key)
        self.gs = GroundStation(self.sc, self.fleet, _StillClock(), self.sc.origin, None,
                                control=self.control, gcs=gcs)
        self.gs.vessels[0].addr = self.vessel.getsockname()[:2]
        self.gcs_port = ("127.0.0.1", self.gcs_sock.sock.getsockname()[1])

    def command(self, sysid: int, key: bytes | None = None) -> bytes:
        mav = self.mod.MAVLink(None, srcSystem=sysid, srcComponent=190)
        if key is not None:
            enable_signing(mav, key, 0)
        # disarm vessel 0 (system id 1)
        return bytes(self.mod.MAVLink_command_long_message(1, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0, 0.0, 0, 0, 0, 0,
                                                           0, 0).pack(mav))

    def relayed_commands(self, data: list[bytes]) -> int:
        rx = self.mod.MAVLink(None)
        rx.robust_parsing = True
        n = 0
        for d in data:
            for m in rx.parse_buffer(d) or []:
                n += m.get_type() == "COMMAND_LONG"
            reset_parser(rx)
        return n

    def step(self) -> list[bytes]:
        time.sleep(0.02)           # loopback datagrams are there by now
        self.gs._from_gcs(0.0)
        return _drain(self.vessel)

    def close(self) -> None:
        for s in (self.vessel, self.gcs_peer, self.attacker):
            s.close()
        for f in (self.gcs_sock, self.fleet, self.control):
            f.close()


@pytest.fixture
def rig_factory():
    rigs: list[Rig] = []

    def make(*args, **kw) -> Rig:
        rigs.append(Rig(*args, **kw))
        return rigs[-1]
    yield make
    for r in rigs:
        r.close()


def test_udpout_gcs_takes_commands_only_from_its_endpoint(rig_factory):
    r = rig_factory(None)
    endpoint = r.gcs_sock.remote
    # an attacker on the same machine, with the GCS's system id, aims at the GCS port: the udpout
    # socket is connected to the GCS, so the kernel drops it before the ground station sees it
    r.attacker.sendto(r.command(255), r.gcs_port)
    assert r.relayed_commands(r.step()) == 0
    assert r.gcs_sock.remote == endpoint          # telemetry is not redirected to the attacker
    # the configured GCS, with a system id outside the allow-list
    r.gcs_peer.sendto(r.command(7), r.gcs_port)
    assert r.relayed_commands(r.step()) == 0
    # the configured GCS as 255: relayed, signed by the ground station
    r.gcs_peer.sendto(r.command(255), r.gcs_port)
    out = r.step()
    assert r.relayed_commands(out) == 1
    assert r.gs.gcs.rejected == {"system id not allowed": 1}
    assert r.gs.link_rejections()["gcs"] == 1
    assert "rejected: fleet 0, gcs 1, control 0" in r.gs.status_line(0.0)
    # and in the answer `usv-gs status` prints
    op = r.mod.MAVLink(None, srcSystem=255, srcComponent=0)
    status = bytes(r.mod.MAVLink_usv_command_message(1, CMD_STATUS, 0, 0, 0, 0, b"").pack(op))
    r.attacker.sendto(status, ("127.0.0.1", r.control.sock.getsockname()[1]))
    time.sleep(0.02)
    r.gs.tick(0.0)
    rx = r.mod.MAVLink(None)
    texts = [m.text for d in _drain(r.attacker) for m in (rx.parse_buffer(d) or [])
             if m.get_type() == "USV_COMMAND_ACK"]
    assert texts and "rejected gcs 1" in texts[0], texts


def test_listening_gcs_port_locks_to_the_first_gcs_heard(rig_factory):
    r = rig_factory("udpin:127.0.0.1:0")
    r.gcs_peer.sendto(r.command(254), r.gcs_port)
    assert r.relayed_commands(r.step()) == 1
    assert r.gs.gcs.endpoint == r.gcs_peer.getsockname()[:2]
    r.attacker.sendto(r.command(255), r.gcs_port)
    assert r.relayed_commands(r.step()) == 0
    assert r.gcs_sock.remote == r.gcs_peer.getsockname()[:2]
    assert r.gs.gcs.rejected_total == 1


def test_allow_list_is_configurable(rig_factory):
    r = rig_factory(None, sysids=parse_sysids("200"))
    r.gcs_peer.sendto(r.command(255), r.gcs_port)
    assert r.relayed_commands(r.step()) == 0
    r.gcs_peer.sendto(r.command(200), r.gcs_port)
    assert r.relayed_commands(r.step()) == 1


def test_signed_gcs_link_refuses_unsigned_input_and_signs_its_telemetry(rig_factory):
    r = rig_factory(None, key=GCS_KEY)
    r.gcs_peer.sendto(r.command(255), r.gcs_port)                      # right endpoint, unsigned
    r.gcs_peer.sendto(r.command(255, key=bytes(32 * [9])), r.gcs_port)  # another key
    assert r.relayed_commands(r.step()) == 0
    assert r.gs.gcs.counters() == {"unsigned": 1, "bad signature": 1}
    r.gcs_peer.sendto(r.command(255, key=GCS_KEY), r.gcs_port)
    assert r.relayed_commands(r.step()) == 1
    # a vessel's autopilot heartbeat goes to the GCS signed with the GCS key, as that autopilot
    mod = r.mod
    hb = mod.MAVLink_heartbeat_message(11, 3, 0, 0, 4, 3)
    raw = bytes(hb.pack(mod.MAVLink(None, srcSystem=1, srcComponent=1)))
    r.gs.gcs.forward(mod.MAVLink(None).parse_buffer(raw)[0], raw)
    got = _drain(r.gcs_peer)
    assert len(got) == 1 and is_signed_frame(got[0])
    check = mod.MAVLink(None)
    enable_signing(check, GCS_KEY, 0, sign_outgoing=False)
    m = check.parse_buffer(got[0])[0]
    assert m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 and m.get_srcComponent() == 1


def test_control_port_counts_what_it_refuses(rig_factory):
    r = rig_factory(None)
    port = ("127.0.0.1", r.control.sock.getsockname()[1])
    r.attacker.sendto(r.command(255), port)         # not an operator command
    bad = bytearray(r.command(255))
    bad[-1] ^= 0xFF
    r.attacker.sendto(bytes(bad), port)             # a broken frame (CRC)
    time.sleep(0.02)
    r.gs.tick(0.0)
    assert sum(r.gs.counters.control_rejected.values()) == 1
    assert r.gs.link_rejections()["control"] == 2


@pytest.mark.parametrize("addr, sysid, endpoint, want", [
    (("127.0.0.1", 1), 255, ("127.0.0.1", 1), None),
    (("127.0.0.1", 2), 255, ("127.0.0.1", 1), "not from the GCS endpoint"),
    (("127.0.0.1", 2), 255, None, None),                       # listening, nobody heard yet
    (("127.0.0.1", 1), 1, ("127.0.0.1", 1), "system id not allowed"),
])
def test_gcs_verdict(addr, sysid, endpoint, want):
    assert gcs_verdict(addr, sysid, endpoint, (255, 254)) == want


@pytest.mark.parametrize("text", ["", "0", "256", "255,x", "-1"])
def test_bad_sysids_are_refused(text):
    with pytest.raises(ConfigError):
        parse_sysids(text)
