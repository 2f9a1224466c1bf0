"""One check of connection strings, for the ground station, the onboard process and their files.

Network forms are ``MODE:HOST:PORT`` (pymavlink's udpin, udpout, udp, udpbcast,
tcp, tcpin): HOST is a dotted IPv4 address (each part 0-255) or a hostname
(RFC 1123 labels), PORT 1-65535 (0 only where a listening port may be chosen
by the OS).  The vehicle link may also be a serial device, ``/dev/...`` with
an optional ``,BAUD``.  Only the syntax is checked: names are not looked up
here (a boat's DNS may come up after its companion computer).

Refusals are ConfigError naming the source and the key, e.g.
``onboard.yaml: fleet: host '999.1.1.1' is not an IPv4 address ...``.
"""
from __future__ import annotations

import ipaddress
import re
from dataclasses import dataclass

from usv_common.errors import ConfigError

NET_MODES = ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin")
LISTEN_MODES = ("udpin", "udp", "tcpin")
_NET = re.compile(r"^(?P<mode>[a-z]+):(?P<host>[^:]*):(?P<port>[^:]*)$")
_LABEL = re.compile(r"^(?!-)[A-Za-z0-9-]{1,63}(?<!-)$")
_SERIAL = re.compile(r"^(?P<dev>/dev/[A-Za-z0-9_./+-]+|COM[0-9]{1,3})(,(?P<baud>[0-9]{1,8}))?$")


@dataclass(frozen=True)
class Endpoint:
    """A checked connection string: mode ('serial' for a device), host or device, port or baud."""

    text: str
    mode: str
    host: str
    port: int

    @property
    def loopback(self) -> bool:
        return self.mode != "serial" and is_loopback(self.host)


def is_loopback(host: str) -> bool:
    """127.0.0.0/8 or 'localhost'."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.IPv4Address(host).is_loopback
    except ValueError:
        return False


def _check_host(host: str, text: str, source: str, key: str) -> None:
    if not host:
        raise ConfigError(source, key, f"no host in {text!r}")
    if re.fullmatch(r"[0-9.]+", host):
        try:
            ipaddress.IPv4Address(host)
        except ValueError:
            raise ConfigError(source, key, f"host {host!r} is not an IPv4 address (four numbers 0-255) "
                              f"in {text!r}") from None
        return
    if len(host) > 253 or not all(_LABEL.match(label) for label in host.split(".")):
        raise ConfigError(source, key, f"host {host[:64]!r} is neither an IPv4 address nor a hostname in "
                          f"{text[:100]!r}")


def check_connection(text: object, source: str, key: str, modes: tuple[str, ...] = ("udpin", "udpout"),
                     serial: bool = False, allow_port_0: bool = False, loopback_only: bool = False) -> Endpoint:
    """The Endpoint of a connection string, or ConfigError(source, key, reason).

    modes: the network modes allowed here; serial: a /dev/... device is allowed;
    allow_port_0: a listening mode may ask for port 0 (the OS chooses);
    loopback_only: the host must be 127.x.x.x or localhost (a link for local users only).
    """
    if not isinstance(text, str) or not text:
        raise ConfigError(source, key, f"expected a connection string, got {text!r:.100}")
    forms = " or ".join([f"{m}:HOST:PORT" for m in modes] + (["/dev/DEVICE[,BAUD]"] if serial else []))
    if len(text) > 300:
        raise ConfigError(source, key, f"expected {forms}, got a string of {len(text)} characters")
    if serial:
        s = _SERIAL.match(text)
        if s:
            baud = int(s["baud"]) if s["baud"] else 0
            if s["baud"] and not 50 <= baud <= 20_000_000:
                raise ConfigError(source, key, f"baud rate {baud} out of range [50, 20000000] in {text!r}")
            return Endpoint(text, "serial", s["dev"], baud)
    m = _NET.match(text)
    if not m or m["mode"] not in modes:
        raise ConfigError(source, key, f"expected {forms}, got {text!r}")
    mode, host, port_text = m["mode"], m["host"], m["port"]
    _check_host(host, text, source, key)
    if not re.fullmatch(r"[0-9]{1,5}", port_text):
        raise ConfigError(source, key, f"port {port_text!r} is not a number in {text!r}")
    port = int(port_text)
    lo = 0 if allow_port_0 and mode in LISTEN_MODES else 1
    if not lo <= port <= 65535:
        raise ConfigError(source, key, f"port {port} out of range [{lo}, 65535] in {text!r}")
    if loopback_only and not is_loopback(host):
        raise ConfigError(source, key, f"{text!r}: this link is for local users only; its host must be "
                          "127.0.0.1 (or another loopback address)")
    return Endpoint(text, mode, host, port)


# ---------------------------------------------------------------- the fleet link
# point to point (loopback SITL, a UDP hub of one's own) and the shared media of real radios
FLEET_POINT_MODES = ("udpin", "udpout")
FLEET_SHARED_MODES = ("serial", "udpbcast", "mcast", "udpmesh")
FLEET_FORMS = ("udpin:HOST:PORT, udpout:HOST:PORT, serial:DEVICE:BAUD, udpbcast:ADDR:PORT, "
               "mcast:GROUP:PORT[:IFACE_ADDR] or udpmesh:HOST:PORT")
_FLEET_SERIAL = re.compile(r"^serial:(?P<dev>/dev/[A-Za-z0-9_./+-]+|COM[0-9]{1,3}):(?P<baud>[^:]*)$")
_FLEET_MCAST = re.compile(r"^mcast:(?P<group>[^:]*):(?P<port>[^:]*)(:(?P<iface>[^:]*))?$")
_FLEET_NET = re.compile(r"^(?P<mode>udpbcast|udpmesh):(?P<host>[^:]*):(?P<port>[^:]*)$")
BAUD_RANGE = (50, 20_000_000)


@dataclass(frozen=True)
class FleetEndpoint:
    """A checked fleet link: mode, host (or device, or group), port (or baud), multicast interface address."""

    text: str
    mode: str
    host: str
    port: int
    iface: str = ""

    @property
    def shared(self) -> bool:
        """True for a shared medium (every node hears every packet once): serial, udpbcast, mcast, udpmesh."""
        return self.mode in FLEET_SHARED_MODES


def _ipv4(text: str, what: str, conn: str, source: str, key: str) -> ipaddress.IPv4Address:
    try:
        return ipaddress.IPv4Address(text)
    except ValueError:
        raise ConfigError(source, key, f"{what} {text[:64]!r} is not an IPv4 address (four numbers 0-255) "
                          f"in {conn[:100]!r}") from None


def _port(text: str, conn: str, source: str, key: str, lo: int = 1) -> int:
    if not re.fullmatch(r"[0-9]{1,5}", text):
        raise ConfigError(source, key, f"port {text[:16]!r} is not a number in {conn[:100]!r}")
    port = int(text)
    if not lo <= port <= 65535:
        raise ConfigError(source, key, f"port {port} out of range [{lo}, 65535] in {conn[:100]!r}")
    return port


def check_fleet_connection(text: object, source: str, key: str, allow_port_0: bool = False) -> FleetEndpoint:
    """The FleetEndpoint of a fleet link string, or ConfigError(source, key, reason).

    ``serial:DEVICE:BAUD``: a telemetry radio (DEVICE /dev/... or COMn, BAUD 50-20000000).
    ``udpbcast:ADDR:PORT``: IP broadcast to ADDR (an IPv4 address; every node binds PORT).
    ``mcast:GROUP:PORT[:IFACE_ADDR]``: IP multicast, GROUP in 224.0.0.0/4, joined on the interface
    with IFACE_ADDR (default: the system's choice; 127.0.0.1 for a test on loopback).
    ``udpmesh:HOST:PORT``: a hub that repeats each datagram to every other node.
    ``udpin``/``udpout``: point to point, as check_connection (allow_port_0 for udpin).
    Shared media need a real port: every node must agree on it.
    """
    if not isinstance(text, str) or not text:
        raise ConfigError(source, key, f"expected a connection string, got {text!r:.100}")
    if len(text) > 300:
        raise ConfigError(source, key, f"expected {FLEET_FORMS}, got a string of {len(text)} characters")
    mode = text.split(":", 1)[0]
    if mode == "serial":
        s = _FLEET_SERIAL.match(text)
        if not s:
            raise ConfigError(source, key, f"expected serial:DEVICE:BAUD (DEVICE /dev/... or COMn), got {text!r}")
        if not re.fullmatch(r"[0-9]{1,8}", s["baud"]):
            raise ConfigError(source, key, f"baud rate {s['baud'][:16]!r} is not a number in {text!r}")
        baud = int(s["baud"])
        if not BAUD_RANGE[0] <= baud <= BAUD_RANGE[1]:
            raise ConfigError(source, key, f"baud rate {baud} out of range [{BAUD_RANGE[0]}, {BAUD_RANGE[1]}] "
                              f"in {text!r}")
        return FleetEndpoint(text, "serial", s["dev"], baud)
    if mode == "mcast":
        m = _FLEET_MCAST.match(text)
        if not m:
            raise ConfigError(source, key, f"expected mcast:GROUP:PORT[:IFACE_ADDR], got {text[:100]!r}")
        group = _ipv4(m["group"], "group", text, source, key)
        if not group.is_multicast:
            raise ConfigError(source, key, f"group {group} is not a multicast address (224.0.0.0/4) in {text!r}")
        iface = m["iface"] or ""
        if m["iface"] is not None:
            _ipv4(iface, "interface address", text, source, key)
        return FleetEndpoint(text, "mcast", str(group), _port(m["port"], text, source, key), iface)
    if mode in ("udpbcast", "udpmesh"):
        n = _FLEET_NET.match(text)
        if not n:
            raise ConfigError(source, key, f"expected {mode}:{'ADDR' if mode == 'udpbcast' else 'HOST'}:PORT, "
                              f"got {text[:100]!r}")
        if mode == "udpbcast":
            _ipv4(n["host"], "broadcast address", text, source, key)
        else:
            _check_host(n["host"], text, source, key)
        return FleetEndpoint(text, mode, n["host"], _port(n["port"], text, source, key))
    if mode in FLEET_POINT_MODES:
        e = check_connection(text, source, key, FLEET_POINT_MODES, allow_port_0=allow_port_0)
        return FleetEndpoint(e.text, e.mode, e.host, e.port)
    raise ConfigError(source, key, f"expected {FLEET_FORMS}, got {text[:100]!r}")
