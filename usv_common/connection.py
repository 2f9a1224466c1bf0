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
