"""`usv-onboard`: the companion-computer process of one vessel.

    usv-onboard CONFIG.yaml [--speedup S] [--duration S] [--log-dir DIR]
    usv-onboard CONFIG.yaml --check          # report the vehicle link, then exit

Exit codes: 0 done, 1 failure (e.g. no vehicle answering --check), 2 bad
usage or bad config.
"""
from __future__ import annotations

import argparse
import logging
import signal
import sys
from pathlib import Path
from types import FrameType
from collections.abc import Sequence
from typing import TYPE_CHECKING

from usv_common.errors import ConfigError

if TYPE_CHECKING:   # the config module loads yaml and the laws: only when a command needs them
    from onboard.config import OnboardConfig

log = logging.getLogger(__name__)
EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2


def setup_logging(verbose: int, quiet: bool, log_file: Path | None) -> None:
    level = logging.WARNING if quiet else logging.DEBUG if verbose > 1 else logging.INFO if verbose else logging.WARNING
    handlers: list[logging.Handler] = [logging.StreamHandler(sys.stderr)]
    if log_file is not None:
        log_file.parent.mkdir(parents=True, exist_ok=True)
        fh = logging.FileHandler(log_file)
        fh.setLevel(logging.INFO if not verbose else level)
        handlers.append(fh)
    logging.basicConfig(level=min(level, logging.INFO) if log_file else level,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s", handlers=handlers)
    handlers[0].setLevel(level)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="usv-onboard",
                                description="USV formation: the onboard (companion computer) process",
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("config",
                   help="onboard config YAML (vessel, vehicle, fleet, params); see config/onboard.example.yaml")
    p.add_argument("--vehicle", default=None, help="override the config's vehicle connection string")
    p.add_argument("--fleet", default=None, help="override the config's fleet connection (udpout:HOST:PORT; a "
                   "radio: serial:DEVICE:BAUD, udpbcast:ADDR:PORT, mcast:GROUP:PORT[:IFACE_ADDR], udpmesh:HOST:PORT)")
    p.add_argument("--key", default=None, metavar="FILE",
                   help="fleet signing key file (overrides the config's key_file)")
    p.add_argument("--speedup", type=float, default=1.0,
                   help="SITL only: run the clock S times faster (same S as usv-sim)")
    p.add_argument("--duration", type=float, default=None,
                   help="exit after this many (simulated) seconds; default: run until stopped")
    p.add_argument("--check", action="store_true",
                   help="report the vehicle's heartbeat, mode, GPS fix and telemetry rates, then exit")
    p.add_argument("--check-timeout", type=float, default=5.0, help="seconds --check waits for the vehicle")
    p.add_argument("--log-dir", type=Path, default=None, help="also log to DIR/onboard-VESSEL.log")
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)")
    p.add_argument("-q", "--quiet", action="store_true", help="warnings only")
    return p


def run_check(cfg: OnboardConfig, connection: str, timeout_s: float) -> int:
    """Open the vehicle link, listen for timeout_s, report what the autopilot says."""
    import time

    from onboard.relay import MSG_ATTITUDE, MSG_GLOBAL_POSITION_INT
    from usv_common.mavlink.ids import MODE_NAMES
    from onboard.vehicle import VehicleLink

    vessel = cfg.vessel
    link = VehicleLink(connection, vessel + 1)
    t0 = time.monotonic()
    counts = {"GLOBAL_POSITION_INT": 0, "ATTITUDE": 0}
    first: dict[str, float] = {}
    asked = False
    next_hb = 0.0
    try:
        while time.monotonic() - t0 < timeout_s:
            now = time.monotonic()
            if now >= next_hb:
                link.heartbeat()    # a UDP autopilot learns where we are from our first packet
                next_hb = now + 1.0
            for m in link.poll(now):
                k = m.get_type()
                if k in counts and link.view.sysid is not None and m.get_srcSystem() == link.view.sysid:
                    counts[k] += 1
                    first.setdefault(k, now)
            if link.view.sysid is not None and not asked:
                for mid in (MSG_GLOBAL_POSITION_INT, MSG_ATTITUDE):
                    link.request_interval(mid, 10.0)
                asked = True
            time.sleep(0.01)
    finally:
        link.close()
    v = link.view
    if v.sysid is None:
        print(f"usv-onboard --check: no vehicle heartbeat on {connection} within {timeout_s:.0f} s", file=sys.stderr)
        return EXIT_FAIL
    mode = MODE_NAMES.get(v.mode, str(v.mode)) if v.mode is not None else "unknown"
    print(f"vehicle      system {v.sysid} component {v.compid} on {connection}")
    print(f"mode         {mode} ({v.mode}), {'armed' if v.armed else 'disarmed'}")
    fix = {None: "no GPS_RAW_INT seen", 0: "no GPS", 1: "no fix", 2: "2D", 3: "3D", 4: "DGPS", 5: "RTK float",
           6: "RTK fixed"}.get(v.gps_fix_type, str(v.gps_fix_type))
    print(f"gps fix      {fix}")
    import math
    if math.isfinite(v.lat_deg):
        print(f"position     {v.lat_deg:.7f}, {v.lon_deg:.7f}  heading {math.degrees(v.yaw_rad) % 360:.1f} deg")
    for k, n in counts.items():
        span = time.monotonic() - first[k] if k in first else 0.0
        rate = (n - 1) / span if n > 1 and span > 0 else 0.0
        print(f"{k:<20} {rate:5.1f} Hz ({n} messages)")
    ok = all(n > 0 for n in counts.values())
    if not ok:
        print("usv-onboard --check: telemetry missing (see above)", file=sys.stderr)
    return EXIT_OK if ok else EXIT_FAIL


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    from onboard.config import load_onboard
    try:
        cfg = load_onboard(args.config)
    except ConfigError as exc:
        print(f"usv-onboard: config refused: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if not args.speedup > 0:
        print("usv-onboard: --speedup must be > 0", file=sys.stderr)
        return EXIT_USAGE
    from onboard.config import VEHICLE_MODES
    from usv_common.connection import check_connection, check_fleet_connection
    try:
        vehicle = check_connection(args.vehicle, "--vehicle", "", VEHICLE_MODES, serial=True).text \
            if args.vehicle is not None else cfg.vehicle
        fleet = check_fleet_connection(args.fleet, "--fleet", "").text if args.fleet is not None else cfg.fleet
    except ConfigError as exc:
        print(f"usv-onboard: refused: {exc}", file=sys.stderr)
        return EXIT_USAGE
    log_file = args.log_dir / f"onboard-{cfg.vessel}.log" if args.log_dir else None
    setup_logging(args.verbose, args.quiet, log_file)
    if args.check:
        return run_check(cfg, vehicle, args.check_timeout)

    from onboard.process import Onboard
    from onboard.vehicle import VehicleLink
    from usv_common.clock import MonotonicClock, ScaledClock
    from usv_common.mavlink.transports import open_fleet_link

    # before the links: a radio's RADIO_STATUS is stamped on the process's clock
    clock = ScaledClock(args.speedup) if args.speedup != 1.0 else MonotonicClock()
    key = None
    key_file = args.key or cfg.key_file
    try:
        if key_file:
            from usv_common.mavlink.signing import load_key
            key = load_key(key_file)
        # the signing stream table survives a restart: a replay of what this vessel accepted before is refused
        streams = f"{key_file}.onboard-{cfg.vessel}.streams" if key_file else None
        fleet_sock = open_fleet_link(fleet, key=key, stream_state_path=streams, clock=clock.now)
    except ConfigError as exc:
        print(f"usv-onboard: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        print(f"usv-onboard: cannot open the fleet link {fleet}: {exc}", file=sys.stderr)
        return EXIT_FAIL
    try:
        link = VehicleLink(vehicle, cfg.vessel + 1)
    except Exception as exc:  # pymavlink raises many kinds for a bad device
        print(f"usv-onboard: cannot open the vehicle link {vehicle}: {exc}", file=sys.stderr)
        return EXIT_FAIL
    from usv_common.mavlink.budget import settings_of
    node = Onboard(cfg.node, link, fleet_sock, clock, cfg.link.state_rate_hz, cfg.link.telemetry_rate_hz,
                   cfg.link.gcs_rate_hz, cfg.link.gcs_status_rate_hz, airtime=settings_of(cfg.link, cfg.source))
    if key is not None:
        fleet_sock.sign_outgoing(node.codec.mav)
    stop = {"flag": False}

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop["flag"] = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    log.info("vessel %d: vehicle %s, fleet %s, setting %s", cfg.vessel, vehicle, fleet, cfg.setting)
    try:
        node.run(args.duration, lambda: stop["flag"])
    finally:
        st = node.loop.stats
        log.info("loop: %d ticks, %d overruns (%.3f %%), lateness p99 %.1f ms, inbox rejected %s",
                 st.ticks, st.overruns, 100 * st.overrun_fraction(), 1000 * st.lateness_p99_s(),
                 dict(node.inbox.rejected))
        fc = fleet_sock.counters
        print(f"usv-onboard vessel {cfg.vessel} loop ticks {st.ticks} overruns {st.overruns} "
              f"lateness_p99_ms {1000 * st.lateness_p99_s():.2f} busy_s {st.busy_s:.3f} "
              f"signing_rejected {getattr(fc, 'rx_rejected_signing', 0)} "
              f"inbox_rejected {sum(node.inbox.rejected.values())} "
              f"max_cmd_speed {node.counters.max_cmd_speed_m_s:.3f} "
              f"max_cmd_yaw_rate {node.counters.max_cmd_yaw_rate_rad_s:.3f} "
              f"feeds_slow {node.counters.extra.get('feeds_slow', 0)} "
              f"gcs_rate_requests_kept {node.counters.extra.get('gcs_rate_requests_kept', 0)} "
              f"gcs_rate_requests_restored {node.counters.extra.get('gcs_rate_requests_restored', 0)} "
              f"fleet_shared {int(fleet_sock.shared)} rx_duplicate {fc.rx_duplicate} tx_dropped {fc.tx_dropped}",
              flush=True)
        link.close()
        fleet_sock.close()
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
