"""``usv-sim``: simulated ArduPilot Rover boats on MAVLink links (SITL).

One process runs ``--count`` hulls, instances N..N+K-1, each with its own
link and system id N+1 (ArduPilot ``--auto-sysid``).  At start it prints one
line per hull on stdout, for launchers and tests to parse::

    usv-sim instance 0 sysid 1 link udpin:127.0.0.1:40123

Parameters set from a GCS (PARAM_SET) are kept in ``--params-file`` (ArduPilot
``.parm`` text), read again at the next start over the ``--config`` values, as
ArduPilot keeps its eeprom over its defaults.

Exit codes: 0 done (duration reached, SIGINT or SIGTERM), 1 failure (e.g. a
port that cannot be bound), 2 bad usage or a refused config file.
"""
from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import re
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any, TypeVar
from collections.abc import Mapping, Sequence

import numpy as np
import yaml

from sim_vehicle.errors import SimVehicleError
from sim_vehicle.geo import GeoOrigin
from sim_vehicle.hull import HullParams
from sim_vehicle.link import PTY_LINK, Link
from sim_vehicle.params import ParamTable, ServerParams, apply_stored, read_param_file, write_param_file
from sim_vehicle.server import Home, VehicleServer
from sim_vehicle.vehicle import SimVehicle, close_all, initial_state, run
from usv_common.clock import MonotonicClock
from usv_common.errors import ConfigError
from usv_common.params import build

log = logging.getLogger(__name__)
T = TypeVar("T")

DEFAULT_LINK = "tcpin:127.0.0.1:5760"     # ArduPilot SITL's main port for instance 0
PORT_STRIDE = 10                          # ports per instance, as ArduPilot SITL
AUTOPILOT_SECTION = "autopilot"           # config key holding ServerParams overrides
_PORTED = re.compile(r"^(?P<scheme>udpin|udpout|udp|udpbcast|tcpin|tcp):(?P<host>[^:]+):(?P<port>\d+)$")


class SimConfigError(SimVehicleError, ConfigError):
    """A config file, key or value is refused; carries the file and the dotted key."""


# ------------------------------------------------------------------ config
def build_params(cls: type[T], mapping: Any, source: str, section: str = "") -> T:
    """``cls`` (a declared parameter group) with ``mapping`` applied, by the project's one checker.

    Refuses a non-mapping, an unknown key, a value of the wrong type (number,
    integer, or one of the declared choices) and an out-of-range value with the
    file, the key and the allowed range; then runs cls.check().
    """
    try:
        return build(cls, mapping, source, section)
    except ConfigError as exc:
        raise SimConfigError(exc.source, exc.key, exc.reason) from None


def load_config(path: str) -> tuple[HullParams, ServerParams]:
    """Read a YAML file: HullParams keys at top level, ServerParams under ``autopilot:``."""
    try:
        with open(path, encoding="utf-8") as fh:
            doc = yaml.safe_load(fh)
    except OSError as exc:
        raise SimConfigError(path, "", f"cannot read: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise SimConfigError(path, "", f"not valid YAML: {exc}") from None
    if doc is None:
        doc = {}
    if not isinstance(doc, Mapping):
        raise SimConfigError(path, "", f"expected a mapping of HullParams keys, got {type(doc).__name__}")
    hull_part = {k: v for k, v in doc.items() if k != AUTOPILOT_SECTION}
    return (build_params(HullParams, hull_part, path),
            build_params(ServerParams, doc.get(AUTOPILOT_SECTION), path, AUTOPILOT_SECTION))


# -------------------------------------------------------------------- args
def _floats(text: str, n: int, what: str) -> list[float]:
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return values


def parse_home(text: str) -> Home:
    """``LAT,LON,ALT,HDG`` (deg, deg, m AMSL, deg cw from north)."""
    lat, lon, alt, hdg = _floats(text, 4, "LAT,LON,ALT,HDG")
    if not (-90.0 < lat < 90.0 and -180.0 <= lon <= 180.0):
        raise argparse.ArgumentTypeError(f"latitude/longitude out of range in {text!r}")
    return Home(lat, lon, alt, hdg)


def parse_offset_line(text: str) -> tuple[float, float]:
    """``BEARING,DISTANCE`` (deg cw from north, m)."""
    bearing, dist = _floats(text, 2, "BEARING,DISTANCE")
    return bearing, dist


def offset_port(connection: str, delta: int) -> str:
    """The connection string with its port moved by delta (port 0 = OS-chosen stays 0)."""
    if delta == 0:
        return connection
    m = _PORTED.match(connection)
    if m is None:
        raise SimConfigError("--link", connection, "cannot offset the port of this connection; "
                                                   "give one --link per hull")
    port = int(m["port"])
    return connection if port == 0 else f"{m['scheme']}:{m['host']}:{port + delta}"


def _positive(text: str) -> float:
    value = float(text)
    if not (value > 0.0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def _non_negative(text: str) -> float:
    value = float(text)
    if not (value >= 0.0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return value


def _non_negative_int(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return value


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="usv-sim", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--home", type=parse_home, default=Home(),
                   help="LAT,LON,ALT,HDG of instance 0 (default: ArduPilot SITL's CMAC); "
                        "write --home=-35.36,... when the latitude is negative")
    p.add_argument("--instance", type=_non_negative_int, default=0,
                   help="first instance number N: system id N+1, ports offset by 10N")
    p.add_argument("--count", type=int, default=1, help="number of hulls K in this process")
    p.add_argument("--speedup", type=_positive, default=1.0, help="simulated time per wall second")
    p.add_argument("--link", action="append", default=None,
                   help=f"pymavlink connection string (default {DEFAULT_LINK}); given once, its port is "
                        "instance 0's and moves by 10 per instance; given once per hull, used as is")
    p.add_argument("--pty", action="store_true",
                   help="serve each hull's MAVLink on a new pseudo-terminal (a serial autopilot); its slave path "
                        "(e.g. /dev/pts/7) is printed as the link: open it as /dev/pts/7,57600")
    p.add_argument("--auto-offset-line", type=parse_offset_line, default=None, metavar="BEARING,DISTANCE",
                   help="place instance i at i*DISTANCE m along BEARING deg from --home")
    p.add_argument("--config", default=None, help="YAML of HullParams overrides (and an 'autopilot:' section)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor-noise generators")
    p.add_argument("--params-file", default=None, metavar="PATH",
                   help="parameter file (ArduPilot .parm, NAME VALUE): loaded at start over the config, rewritten "
                        "on every PARAM_SET so sets survive a restart; with --count > 1 it must hold {instance}")
    p.add_argument("--duration", type=_non_negative, default=0.0,
                   help="exit after this many simulated seconds; 0 = never")
    verbosity = p.add_mutually_exclusive_group()
    verbosity.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    verbosity.add_argument("-q", "--quiet", action="store_true", help="warnings and errors only")
    return p


@dataclass(frozen=True)
class HullSpec:
    """Everything needed to start one hull."""

    instance: int
    sysid: int
    link: str
    home: Home


def plan_hulls(args: argparse.Namespace) -> list[HullSpec]:
    """The hulls to start, with their system ids, links and homes."""
    if not 1 <= args.count <= 250 or args.instance + args.count > 255:
        raise SimConfigError("--count", str(args.count), "need 1 <= count and instance + count <= 255")
    pty = getattr(args, "pty", False)
    if pty and args.link:
        raise SimConfigError("--pty", "", "give --pty or --link, not both")
    links = [PTY_LINK] * args.count if pty else args.link or [DEFAULT_LINK]
    if len(links) not in (1, args.count):
        raise SimConfigError("--link", str(len(links)), f"give --link once or {args.count} times")
    specs = []
    for i in range(args.count):
        instance = args.instance + i
        link = offset_port(links[0], PORT_STRIDE * instance) if len(links) == 1 else links[i]
        home = args.home
        if args.auto_offset_line is not None:
            bearing, dist = args.auto_offset_line
            moved = GeoOrigin(home.lat_deg, home.lon_deg, home.alt_m).offset(bearing, dist * instance)
            home = dataclasses.replace(home, lat_deg=moved.lat_deg, lon_deg=moved.lon_deg)
        specs.append(HullSpec(instance, instance + 1, link, home))
    return specs


class ParamFileStore:
    """Writes a hull's stored parameters to its file; a failed write is logged (once per failure run), not fatal."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._failing = False

    def __call__(self, stored: Mapping[str, float]) -> bool:
        try:
            write_param_file(self.path, stored)
        except OSError as exc:
            if not self._failing:
                log.warning("%s: cannot save parameters: %s", self.path, exc)
            self._failing = True
            return False
        self._failing = False
        return True


def boot_params(template: str | None, spec: HullSpec, hull: HullParams, autopilot: ServerParams,
                count: int) -> tuple[ParamTable, ParamFileStore | None]:
    """The parameters a hull starts with: the config, then its parameter file (as ArduPilot's eeprom)."""
    if template is None:
        return ParamTable(autopilot, hull, spec.sysid), None
    if count > 1 and "{instance}" not in template:
        raise SimConfigError("--params-file", template, "with --count > 1 the path must hold {instance}")
    path = Path(template.replace("{instance}", str(spec.instance)))
    try:
        stored = read_param_file(path)
        table = apply_stored(autopilot, hull, spec.sysid, stored, str(path))
    except (OSError, ValueError) as exc:
        raise SimConfigError("--params-file", "", str(exc)) from None
    return table, ParamFileStore(path)


# -------------------------------------------------------------------- main
class _StopFlag:
    """Set by SIGINT/SIGTERM; the loop polls it once per tick."""

    def __init__(self) -> None:
        self.stop = False

    def __call__(self) -> bool:
        return self.stop

    def on_signal(self, signum: int, frame: FrameType | None) -> None:
        self.stop = True


def main(argv: Sequence[str] | None = None) -> int:
    parser = make_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on bad usage, 0 on --help
        return int(exc.code or 0)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING if args.quiet else logging.INFO,
                        format="%(asctime)s %(name)s %(levelname)s: %(message)s", stream=sys.stderr)
    try:
        hull, autopilot = load_config(args.config) if args.config else (HullParams(), ServerParams())
        specs = plan_hulls(args)
        booted = [boot_params(args.params_file, spec, hull, autopilot, len(specs)) for spec in specs]
    except SimConfigError as exc:
        print(f"usv-sim: error: {exc}", file=sys.stderr)
        return 2

    stop = _StopFlag()
    signal.signal(signal.SIGTERM, stop.on_signal)
    signal.signal(signal.SIGINT, stop.on_signal)
    unix_boot_s = time.time()  # only stamps SYSTEM_TIME; control runs on simulated time
    links: list[Link] = []
    try:
        vehicles = []
        for spec, (table, store) in zip(specs, booted, strict=True):
            link = Link(spec.link, table.sysid)
            links.append(link)
            origin = GeoOrigin(spec.home.lat_deg, spec.home.lon_deg, spec.home.alt_m)
            server = VehicleServer(table.sysid, origin, table.hull, table.server, unix_time_at_boot_s=unix_boot_s,
                                   stored=table.stored, param_store=store)
            rng = np.random.default_rng([args.seed, spec.instance])
            vehicles.append(SimVehicle(server, table.hull, link, rng, initial_state(spec.home)))
            print(f"usv-sim instance {spec.instance} sysid {table.sysid} link {link.address}", flush=True)
        stats = run(vehicles, sim_rate_hz=autopilot.sim_rate_hz, speedup=args.speedup,
                    duration_s=args.duration, clock=MonotonicClock(), should_stop=stop)
    except OSError as exc:
        log.error("cannot open link: %s", exc)
        return 1
    finally:
        close_all(links)
    log.info("stopped after %d ticks (%.1f s simulated): %d late, %d resyncs, max lateness %.4f s",
             stats.ticks, stats.ticks / autopilot.sim_rate_hz, stats.late_ticks, stats.resyncs,
             stats.max_lateness_s)
    for vehicle, link in zip(vehicles, links, strict=True):
        log.info("sysid %d: %s; %s", vehicle.server.sysid, vehicle.server.stats, link.stats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
