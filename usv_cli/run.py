"""usv-gs run: the ground station over the fleet link, with its GCS output, control link and tlog; and
keygen, the fleet signing key a run uses.
"""
from __future__ import annotations

import argparse
import logging
import sys

from usv_common.errors import ConfigError
from usv_cli.common import EXIT_FAIL, EXIT_OK, EXIT_USAGE, _number

log = logging.getLogger(__name__)


def cmd_run(args: argparse.Namespace) -> int:
    import os
    import signal
    from pathlib import Path

    from groundstation.process import GroundStation
    from groundstation.scenario import load_scenario
    from usv_common.clock import MonotonicClock, ScaledClock
    from usv_common.mavlink.fleet_link import FleetSocket
    from usv_common.mavlink.tlog import TlogWriter
    from usv_common.mavlink.transports import open_fleet_link

    from groundstation import control as ctl
    from usv_common.connection import check_connection, check_fleet_connection

    sc = load_scenario(args.mission, args.setting)
    if not args.speedup > 0:
        print("usv-gs run: --speedup must be > 0", file=sys.stderr)
        return EXIT_USAGE
    # every link checked before anything opens (ConfigError: exit 2); the control link is for local users only
    check_fleet_connection(args.fleet, "--fleet", "", allow_port_0=True)
    check_connection(args.control, "--control", "", ("udpin",), allow_port_0=True, loopback_only=True)
    if args.gcs != "none":
        check_connection(args.gcs, "--gcs", "", ("udpin", "udpout"), allow_port_0=True)
    if args.link_capacity is not None:
        from usv_common.airtime import parse_capacity
        parse_capacity(args.link_capacity, "--link-capacity", "")   # ConfigError (exit 2) before anything opens
    try:
        ctl.secure_registry(create=True)
    except ctl.RegistryRefused as exc:
        print(f"usv-gs run: refused: {exc}", file=sys.stderr)
        return EXIT_FAIL
    run_dir = Path(args.run_dir)
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        _file_log(run_dir / "groundstation.log")
    except OSError as exc:   # read-only, full or not a folder: say so before anything starts
        print(f"usv-gs run: cannot write to the run folder {run_dir}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_FAIL
    key = None
    if args.key:
        from usv_common.mavlink.signing import load_key
        key = load_key(args.key)      # ConfigError (exit 2) for a missing, malformed or readable key file
    # before the links: a radio's RADIO_STATUS is stamped on the process's clock
    clock = ScaledClock(args.speedup) if args.speedup != 1.0 else MonotonicClock()
    try:
        fleet = open_fleet_link(args.fleet, key=key, clock=clock.now)
    except OSError as exc:
        print(f"usv-gs run: cannot open the fleet link {args.fleet}: {exc}", file=sys.stderr)
        return EXIT_FAIL
    gcs = None
    if args.gcs != "none":
        from groundstation.gcs_link import GcsLink, parse_sysids
        from usv_common.mavlink.signing import load_key
        try:
            gcs_key = load_key(args.gcs_key) if args.gcs_key else None   # the GCS link's own key, not the fleet's
            gcs = GcsLink(FleetSocket(args.gcs, key=gcs_key), parse_sysids(args.gcs_sysids), gcs_key)
        except (OSError, ConfigError) as exc:
            print(f"usv-gs run: cannot open the GCS output {args.gcs}: {exc}", file=sys.stderr)
            return EXIT_USAGE
    # operator commands must be signed with this run's key, kept in the 0600 registry entry (README: Security)
    control_key = ctl.new_control_key()
    try:
        control = FleetSocket(args.control, key=control_key)
    except OSError as exc:
        print(f"usv-gs run: cannot open the control link {args.control}: {exc}", file=sys.stderr)
        return EXIT_FAIL
    name = args.name or sc.name
    try:
        if any(g["name"] == name for g in ctl.running()):
            name = f"{name}-{os.getpid()}"
        reg = ctl.register(name, int(control.address.rsplit(":", 1)[1]), run_dir, control_key)
    except (ctl.RegistryRefused, OSError) as exc:
        print(f"usv-gs run: refused: cannot register the control link: {exc}", file=sys.stderr)
        control.close()
        fleet.close()
        return EXIT_FAIL
    try:
        tlog = TlogWriter(args.tlog or run_dir / "mission.tlog")
        # the mission beside its record, so `usv-gs metrics RUN/mission.tlog` can judge it alone
        (run_dir / "scenario.yaml").write_text(Path(args.mission).read_text())
    except OSError as exc:
        ctl.unregister(reg)
        print(f"usv-gs run: cannot write the mission record in {run_dir}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_FAIL
    print(f"usv-gs fleet {fleet.address}", flush=True)
    print(f"usv-gs control {name} {control.address}", flush=True)
    if gcs is not None:
        print(f"usv-gs gcs {gcs.sock.address}", flush=True)
    stop = {"flag": False}

    def on_signal(signum: int, frame: object) -> None:
        stop["flag"] = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    status = (lambda line: print(line, flush=True)) if not args.quiet else None
    gs = GroundStation(sc, fleet, clock, sc.origin, tlog, args.wait_timeout, status,
                       checkpoint=run_dir / "checkpoint.json", resume=args.resume, control=control, gcs=gcs,
                       link_capacity=args.link_capacity)
    if key is not None:
        fleet.sign_outgoing(gs.codec.mav)
        log.info("fleet link signed (MAVLink 2 signing)")
    try:
        result = gs.run(lambda: stop["flag"])
    finally:
        ctl.unregister(reg)
        tlog.close()
        fleet.close()
        control.close()
        if gcs is not None:
            gcs.close()
    c = gs.counters
    fc = fleet.counters
    cc = control.counters
    (log.warning if cc.rx_rejected_signing else log.info)(
        "control link: %d operator commands refused (unsigned %d, bad signature %d, replayed %d, stale %d)",
        cc.rx_rejected_signing, cc.rx_unsigned, cc.rx_bad_signature, cc.rx_replayed, cc.rx_stale)
    print(f"usv-gs result {result or 'stopped'} broadcasts {c.broadcasts} broadcast_bytes {c.broadcast_bytes} "
          f"forwarded_bytes {c.forwarded_bytes} announce_bytes {c.announce_bytes} rejected {sum(c.rejected.values())} "
          f"signing_rejected {getattr(fc, 'rx_rejected_signing', 0)} unsigned {getattr(fc, 'rx_unsigned', 0)} "
          f"bad_signature {getattr(fc, 'rx_bad_signature', 0)} replayed {getattr(fc, 'rx_replayed', 0)} "
          f"gcs_rejected {gs.link_rejections().get('gcs', 0)} control_rejected {gs.link_rejections()['control']} "
          f"fleet_shared {int(fleet.shared)} rx_duplicate {fc.rx_duplicate} tx_dropped {fc.tx_dropped}",
          flush=True)
    if gs.recording_failed:
        # stdout: usv-sitl reads it; the mission itself went on
        print(f"usv-gs recording FAILED: {gs.recording_failed} ({tlog.dropped} packets not recorded)", flush=True)
    return EXIT_OK if result == "completed" else EXIT_FAIL


def _file_log(path: object) -> None:
    fh = logging.FileHandler(str(path))
    fh.setLevel(logging.INFO)
    fh.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger()
    root.addHandler(fh)
    if root.level > logging.INFO:
        for h in root.handlers:
            if h is not fh and h.level == logging.NOTSET:
                h.setLevel(root.level)
        root.setLevel(logging.INFO)


def _run_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("mission", help="mission or scenario YAML (its mission part is used)")
    p.add_argument("--fleet", default="udpin:127.0.0.1:14600",
                   help="fleet link: udpin:HOST:PORT to bind (port 0 lets the OS choose and prints it); on a "
                        "radio serial:DEVICE:BAUD, udpbcast:ADDR:PORT, mcast:GROUP:PORT[:IFACE_ADDR] or "
                        "udpmesh:HOST:PORT (shared media: each packet sent once, no forwarding)")
    p.add_argument("--setting", choices=("default", "paper"), default=None, help="override the file's setting")
    p.add_argument("--speedup", type=_number(0.0, 1000.0, "--speedup", lo_open=True), default=1.0,
                   help="SITL only: run the clock S times faster (same S for every process)")
    p.add_argument("--run-dir", default="runs/gs", help="folder for the log and the tlog")
    p.add_argument("--tlog", default=None, help="tlog path (default RUN_DIR/mission.tlog)")
    p.add_argument("--wait-timeout", type=_number(0.0, 1e6, "--wait-timeout", lo_open=True), default=60.0,
                   help="seconds (simulated) to wait for every vessel before giving up")
    p.add_argument("--key", default=None, metavar="FILE",
                   help="fleet signing key (usv-gs keygen FILE): sign everything sent, drop unsigned/forged/replayed")
    p.add_argument("--gcs", default="udpout:127.0.0.1:14550",
                   help="ground control station output (QGroundControl/MAVProxy): every vessel's heartbeat, "
                        "position, attitude, status and text; its requests to one vessel reach it, taken only from "
                        "this endpoint (udpin: the first GCS heard) and --gcs-sysids; 'none' = off")
    p.add_argument("--gcs-sysids", default="255,254", metavar="IDS",
                   help="GCS system ids whose requests are taken (comma-separated); others are dropped and counted")
    p.add_argument("--gcs-key", default=None, metavar="FILE",
                   help="MAVLink 2 signing on the GCS link with this key (not the fleet's): telemetry to the GCS "
                        "signed, unsigned or forged GCS input refused")
    p.add_argument("--control", default="udpin:127.0.0.1:0",
                   help="local control link for the operator's commands (udpin on 127.0.0.1 only; port 0: the "
                        "OS chooses); commands must be signed with the run's key from the registry")
    p.add_argument("--name", default=None, help="name the operator's commands use (--gs NAME); default the mission's")
    p.add_argument("--resume", action="store_true",
                   help="resume the mission of RUN_DIR/checkpoint.json (after a ground-station restart)")
    p.add_argument("--link-capacity", default=None, metavar="CAP",
                   help="the fleet link's capacity for the airtime allocation: none, bytes per second (5760) or a "
                        "radio preset (sik57, sik250, mesh); default the scenario's params.link.capacity; every "
                        "vessel must declare the same (README: Airtime)")


def cmd_keygen(args: argparse.Namespace) -> int:
    from usv_common.mavlink.signing import keygen
    keygen(args.file)
    print(f"wrote a new 32-byte fleet key to {args.file} (mode 0600); copy it to every vessel over a secure channel")
    return EXIT_OK


def _keygen_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="the key file to create (refused if it exists)")
