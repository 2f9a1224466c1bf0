"""`usv-sitl`: a whole fleet as separate OS processes on 127.0.0.1.

    usv-sitl SCENARIO.yaml [--speedup S] [--seed N] [--setting paper|default] [--run-dir DIR]
                           [--radio sik57|sik250|mesh]

Starts the ground station (`usv-gs run`), one simulated vessel (`usv-sim`)
and one onboard process (`usv-onboard`) per vessel, on ports the OS picks;
shows a live status line; writes every process's log, the onboard configs and
the mission tlog into a run folder; stops everything on Ctrl-C or when the
mission ends, leaving no process behind; computes the metrics from the tlog
and exits 0 only if the mission succeeded (completed, goal reached if it has
one).

With ``--radio PRESET`` every fleet process (the ground station and each
onboard) reaches the others through one emulated shared radio channel
(``python -m sitl.radio``, its report in ``radio.json``): a pty per process
for the SiK presets (``serial:/dev/pts/N:BAUD``), a UDP port for the mesh
(``udpmesh:127.0.0.1:PORT``), instead of the UDP unicast links.
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import IO, Any
from collections.abc import Sequence

import yaml

from usv_common.errors import ConfigError
from usv_common.radio_model import PRESETS

log = logging.getLogger(__name__)
EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2
_GS_PORT = re.compile(r"^usv-gs fleet udpin:127\.0\.0\.1:(\d+)")
_GS_CONTROL = re.compile(r"^usv-gs control (\S+) udpin:127\.0\.0\.1:(\d+)")
_GS_GCS = re.compile(r"^usv-gs gcs (\S+)")
DEFAULT_GCS = "udpin:127.0.0.1:0"   # a port of the OS's choosing: two runs on one machine never collide
_SIM_PORT = re.compile(r"^usv-sim instance (\d+) sysid (\d+) link udpin:127\.0\.0\.1:(\d+)")
_GS_FLEET = re.compile(r"^usv-gs fleet (\S+)")                        # whatever link it opened (--radio)
_RADIO_LINE = re.compile(r"^usv-radio (?:node (\S+) (\S+)|(ready) (\S+))$")
RADIO_NODE_GS = "groundstation"


def _die_with_parent() -> None:
    """In the child: get SIGTERM if the launcher dies (Linux), so nothing is left behind."""
    try:
        import ctypes
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    os.setsid()


class Child:
    """One child process; its stdout is read by a thread into a log file and a queue."""

    def __init__(self, name: str, argv: list[str], run_dir: Path) -> None:
        self.name = name
        self.argv = argv
        self.log_path = run_dir / f"{name}.out"
        self.err_path = run_dir / f"{name}.err"
        self.lines: queue.Queue[str] = queue.Queue()
        self._err = open(self.err_path, "wb")
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=self._err, stdin=subprocess.DEVNULL,
                                     preexec_fn=_die_with_parent, text=True, bufsize=1)
        self._thread = threading.Thread(target=self._pump, args=(self.proc.stdout,), daemon=True)
        self._thread.start()

    def _pump(self, stream: IO[str] | None) -> None:
        assert stream is not None
        with open(self.log_path, "w") as out:
            for line in stream:
                out.write(line)
                out.flush()
                self.lines.put(line.rstrip("\n"))

    def wait_line(self, pattern: re.Pattern[str], timeout_s: float) -> re.Match[str]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                if self.proc.poll() is not None:
                    break
                continue
            m = pattern.match(line)
            if m:
                return m
        err = self.err_path.read_text(errors="replace")[-2000:] if self.err_path.exists() else ""
        raise RuntimeError(f"{self.name} did not report its port within {timeout_s:.0f} s "
                           f"(exit {self.proc.poll()}): {err.strip()}")

    def stop(self, grace_s: float = 5.0) -> None:
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            try:
                self.proc.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(self.proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                self.proc.wait(timeout=grace_s)
        self._thread.join(timeout=2.0)
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        self._err.close()


class Fleet:
    """Every process of one SITL run."""

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = run_dir
        self.children: list[Child] = []

    def start(self, name: str, argv: list[str]) -> Child:
        c = Child(name, argv, self.run_dir)
        self.children.append(c)
        return c

    def stop_all(self) -> None:
        # onboard first (they put their vehicles in HOLD on a stale broadcast), then sims, then the rest;
        # the radio last, so its radio.json counts everything the others sent
        order = sorted(self.children, key=lambda c: (c.name == "radio", not c.name.startswith("onboard"),
                                                     c.name.startswith("groundstation")))
        for c in order:
            c.stop()

    def pids(self) -> list[int]:
        return [c.proc.pid for c in self.children]


class SitlRun:
    """The processes of one SITL mission, started step by step (tests use the steps directly)."""

    def __init__(self, scenario_path: str, speedup: float, seed: int | None, setting: str | None,
                 run_dir: Path, extra_gs: Sequence[str] = (), signing: bool = True,
                 key_file: Path | None = None, gcs: str = DEFAULT_GCS, name: str | None = None,
                 radio: str | None = None) -> None:
        from groundstation.scenario import load_scenario

        self.scenario_path = scenario_path
        self.sc = load_scenario(scenario_path, setting)
        self.speedup = speedup
        self.seed = self.sc.seed if seed is None else seed
        self.setting = setting
        self.run_dir = run_dir
        self.extra_gs = list(extra_gs)
        self.gcs = gcs
        self.name = name
        self.gcs_address: str | None = None   # what the ground station opened for a GCS (port chosen)
        self.poses = self.sc.start_poses(self.seed)
        # behind an emulated radio every process knows its link's capacity: the scenario's, else the preset's
        declared = str((self.sc.raw_params.get("link") or {}).get("capacity", "none"))
        self.link_capacity: str | None = declared if declared != "none" else radio
        run_dir.mkdir(parents=True, exist_ok=True)
        self.fleet = Fleet(run_dir)
        self.gs: Child | None = None
        self.gs_port: int | None = None
        self.gs_name: str | None = None
        self.sim_ports: dict[int, int] = {}
        self.radio = radio                          # a sitl.radio preset, or None for UDP unicast
        self.radio_links: dict[str, str] = {}       # node name -> the fleet connection the emulator gave it
        self.metrics_error = ""
        self.hull_cfg = run_dir / "hull.yaml"
        self.hull_cfg.write_text(yaml.safe_dump(dict(self.sc.raw_params.get("hull") or {})))
        # MAVLink 2 signing on the fleet link, on by default: a fresh key per run, owner-only
        self.key_file: Path | None = key_file
        if signing and key_file is None:
            from usv_common.mavlink.signing import keygen
            self.key_file = run_dir / "fleet.key"
            if not self.key_file.exists():
                keygen(self.key_file)

    def start_radio(self) -> Child:
        """The radio emulator, one node per fleet process; fills radio_links from what it reports."""
        assert self.radio is not None
        argv = [sys.executable, "-m", "sitl.radio", "--preset", self.radio, "--speedup", str(self.speedup),
                "--run-dir", str(self.run_dir), "--seed", str(self.seed)]
        for node in [RADIO_NODE_GS] + [f"onboard-{i}" for i in range(self.sc.vessels)]:
            argv += ["--node", node]
        child = self.fleet.start("radio", argv)
        while True:
            m = child.wait_line(_RADIO_LINE, 30.0)
            if m.group(3):
                return child
            self.radio_links[m.group(1)] = m.group(2)

    def gs_fleet_link(self) -> str:
        """The ground station's --fleet: its radio node, else UDP (the same port again after a restart)."""
        if self.radio is not None:
            return self.radio_links[RADIO_NODE_GS]
        return "udpin:127.0.0.1:0" if self.gs_port is None else f"udpin:127.0.0.1:{self.gs_port}"

    def onboard_fleet_link(self, i: int, fleet_port: int | None = None) -> str:
        """Vessel i's fleet link: its radio node, else UDP to fleet_port (e.g. a relay) or the ground station."""
        if self.radio is not None and fleet_port is None:
            return self.radio_links[f"onboard-{i}"]
        port = fleet_port if fleet_port is not None else self.gs_port
        assert port is not None
        return f"udpout:127.0.0.1:{port}"

    def start_gs(self, name: str = "groundstation", resume: bool = False) -> Child:
        """The ground station (again on the same port, and resuming, after a restart)."""
        argv = [sys.executable, "-m", "usv_cli.main", "run", self.scenario_path, "--fleet", self.gs_fleet_link(),
                "--speedup", str(self.speedup), "--run-dir", str(self.run_dir)] + self.extra_gs
        if self.setting:
            argv += ["--setting", self.setting]
        if "--gcs" not in self.extra_gs:
            # a restarted ground station keeps the address a GCS already talks to
            argv += ["--gcs", self.gcs if self.gcs_address is None or self.gcs == "none" else self.gcs_address]
        if self.name and "--name" not in self.extra_gs:
            argv += ["--name", self.name]
        if resume:
            argv.append("--resume")
        if self.link_capacity is not None and "--link-capacity" not in self.extra_gs:
            argv += ["--link-capacity", self.link_capacity]
        if self.key_file is not None:
            argv += ["--key", str(self.key_file)]
        if self.gs is not None and name == "groundstation":
            name = f"groundstation-{len(self.fleet.children)}"
        self.gs = self.fleet.start(name, argv)
        if self.radio is not None:
            self.gs.wait_line(_GS_FLEET, 30.0)
        else:
            self.gs_port = int(self.gs.wait_line(_GS_PORT, 30.0).group(1))
        self.gs_name = self.gs.wait_line(_GS_CONTROL, 30.0).group(1)
        return self.gs

    def wait_gcs_address(self) -> str | None:
        """The GCS output of the ground station (udpin:HOST:PORT with its port, or udpout:...); None if off."""
        if self.gcs_address is None and self.gs is not None and (self.gcs != "none" or "--gcs" in self.extra_gs):
            self.gcs_address = self.gs.wait_line(_GS_GCS, 30.0).group(1)
        return self.gcs_address

    def start_sim(self, i: int) -> int:
        x, y, yaw = self.poses[i]
        lat, lon = self.sc.origin.to_global(x, y)
        home = f"{lat:.9f},{lon:.9f},{self.sc.origin.alt_m:.2f},{math.degrees(yaw) % 360.0:.3f}"
        sim = self.fleet.start(f"sim-{i}", [sys.executable, "-m", "sim_vehicle.cli", "--instance", str(i),
                                            f"--home={home}", "--link", "udpin:127.0.0.1:0", "--speedup",
                                            str(self.speedup), "--seed", str(self.seed * 1000 + i), "--config",
                                            str(self.hull_cfg), "-q"])
        self.sim_ports[i] = int(sim.wait_line(_SIM_PORT, 30.0).group(3))
        return self.sim_ports[i]

    def start_onboard(self, i: int, vehicle_port: int | None = None, fleet_port: int | None = None,
                      name: str | None = None) -> Child:
        """The onboard process of vessel i (to its sim, or to vehicle_port / fleet_port, e.g. a relay)."""
        vport = vehicle_port if vehicle_port is not None else self.sim_ports[i]
        doc = self.sc.onboard_document(i, f"udpout:127.0.0.1:{vport}", self.onboard_fleet_link(i, fleet_port),
                                       str(self.key_file) if self.key_file else None)
        if self.link_capacity is not None:
            doc["params"].setdefault("link", {})["capacity"] = self.link_capacity
        cfg_path = self.run_dir / f"onboard-{i}.yaml"
        cfg_path.write_text(yaml.safe_dump(doc, sort_keys=False))
        return self.fleet.start(name or f"onboard-{i}", [sys.executable, "-m", "onboard.cli", str(cfg_path),
                                                         "--speedup", str(self.speedup), "--log-dir",
                                                         str(self.run_dir), "-q"])

    def start_all(self) -> None:
        if self.radio is not None:
            self.start_radio()
        self.start_gs()
        for i in range(self.sc.vessels):
            self.start_sim(i)
            self.start_onboard(i)

    def metrics(self) -> dict[str, Any] | None:
        from analysis.tlog_metrics import metrics_from_tlog

        tlog = self.run_dir / "mission.tlog"
        if not tlog.exists():
            self.metrics_error = f"no tlog at {tlog}"
            return None
        try:
            m = metrics_from_tlog(tlog, self.sc)
        except (ValueError, OSError) as exc:   # e.g. a recording cut short by a full disk
            self.metrics_error = f"cannot judge {tlog}: {exc}"
            return None
        try:
            (self.run_dir / "metrics.json").write_text(json.dumps(m, indent=2) + "\n")
        except OSError as exc:
            log.warning("cannot write %s: %s", self.run_dir / "metrics.json", exc.strerror or exc)
        return m


def launch(scenario_path: str, speedup: float, seed: int | None, setting: str | None, run_dir: Path,
           timeout_s: float, live: bool, extra_gs: Sequence[str] = (),
           signing: bool = True, key_file: Path | None = None, gcs: str = DEFAULT_GCS,
           name: str | None = None, radio: str | None = None) -> tuple[int, dict[str, Any] | None, Fleet]:
    """Run one SITL mission; returns (exit code, metrics, the fleet of stopped processes)."""
    run = SitlRun(scenario_path, speedup, seed, setting, run_dir, extra_gs, signing, key_file, gcs, name, radio)
    fleet = run.fleet
    stop = {"flag": False}

    def on_signal(signum: int, frame: object) -> None:
        stop["flag"] = True

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    code = EXIT_FAIL
    metrics = None
    try:
        run.start_all()
        gs = run.gs
        assert gs is not None
        if gcs != "none" and live:
            addr = run.wait_gcs_address()
            mode, host, port = (addr or "::").split(":")
            hint = f"udpout:{host}:{port}" if mode == "udpin" else f"udpin:{host}:{port}"
            print(f"usv-sitl: GCS output {addr} (e.g. mavproxy.py --master={hint})", flush=True)
        t0 = time.monotonic()
        while not stop["flag"]:
            try:
                line = gs.lines.get(timeout=0.2)
                if live:
                    print(line, flush=True)
            except queue.Empty:
                pass
            if gs.proc.poll() is not None:
                break
            if time.monotonic() - t0 > timeout_s:
                print(f"usv-sitl: mission did not end within {timeout_s:.0f} s; stopping", file=sys.stderr)
                break
            dead = [c.name for c in fleet.children if c.proc.poll() is not None and c is not gs]
            if dead:
                print(f"usv-sitl: {', '.join(dead)} exited early; stopping (see {run_dir})", file=sys.stderr)
                break
        gs_code = gs.proc.poll()
        fleet.stop_all()
        while not gs.lines.empty():
            line = gs.lines.get()
            if live or line.startswith(("usv-gs result", "usv-gs recording FAILED")):
                print(line, flush=True)
        metrics = run.metrics()
        if metrics is None:
            print(f"usv-sitl: no metrics: {run.metrics_error}", file=sys.stderr)
        ok = gs_code == 0 and metrics is not None and metrics.get("reached_goal") is not False
        code = EXIT_OK if ok else EXIT_FAIL
    finally:
        fleet.stop_all()
        for s, h in old.items():
            signal.signal(s, h)
    return code, metrics, fleet


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="usv-sitl", description="run a scenario as separate processes (SITL) on 127.0.0.1",
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("scenario", help="scenario YAML (the same files as usv-gs simulate)")
    p.add_argument("--speedup", type=float, default=1.0, help="simulated seconds per wall second, for every process")
    p.add_argument("--seed", type=int, default=None, help="seed of the random start (default: the file's)")
    p.add_argument("--setting", choices=("default", "paper"), default=None, help="override the file's setting")
    p.add_argument("--run-dir", type=Path, default=None, help="run folder (default runs/NAME-TIME)")
    p.add_argument("--timeout", type=float, default=None,
                   help="wall seconds before giving up (default: 2x the mission + 60)")
    p.add_argument("--json", default=None, help="also write the metrics to this file")
    p.add_argument("--no-signing", action="store_true", help="leave the fleet link unsigned (signing is on by default)")
    p.add_argument("--key", type=Path, default=None, metavar="FILE",
                   help="use this fleet key file (default: a fresh key in the run folder)")
    p.add_argument("--gcs", default=DEFAULT_GCS,
                   help="the ground station's GCS output, as usv-gs run --gcs: the default listens on a port the OS "
                        "chooses (printed; a GCS connects with udpout:127.0.0.1:PORT), so two runs do not collide; "
                        "udpout:127.0.0.1:14550 for a QGroundControl listening there; 'none' = off")
    p.add_argument("--name", default=None,
                   help="the ground station's name for operator commands (usv-gs --gs NAME); default the mission's")
    p.add_argument("--radio", choices=sorted(PRESETS), default=None,
                   help="put every fleet process behind one emulated shared radio channel (sitl.radio; report in "
                        "the run folder's radio.json); default: UDP unicast on 127.0.0.1")
    p.add_argument("-v", "--verbose", action="count", default=0, help="more output")
    p.add_argument("-q", "--quiet", action="store_true", help="no live status, only the result")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from analysis.report import summary_lines
    from groundstation.scenario import load_scenario
    try:
        sc = load_scenario(args.scenario, args.setting)   # refuse bad config before anything starts
    except ConfigError as exc:
        print(f"usv-sitl: config refused: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if not args.speedup > 0:
        print("usv-sitl: --speedup must be > 0", file=sys.stderr)
        return EXIT_USAGE
    if args.key is not None:
        from usv_common.mavlink.signing import load_key
        try:
            load_key(args.key)           # refuse a missing, malformed or readable key before anything starts
        except ConfigError as exc:
            print(f"usv-sitl: key refused: {exc}", file=sys.stderr)
            return EXIT_USAGE
    run_dir = args.run_dir or Path("runs") / f"{sc.name}-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"
    timeout = args.timeout or (2.0 * sc.duration_s / args.speedup + 60.0)
    try:
        code, metrics, _ = launch(args.scenario, args.speedup, args.seed, args.setting, run_dir, timeout,
                                  not args.quiet, signing=not args.no_signing, key_file=args.key, gcs=args.gcs,
                                  name=args.name, radio=args.radio)
    except RuntimeError as exc:
        print(f"usv-sitl: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except (OSError, ConfigError) as exc:   # e.g. a read-only or full run folder (ConfigError: its key file)
        if isinstance(exc, OSError) and exc.filename:
            print(f"usv-sitl: cannot write {exc.filename} (run folder {run_dir}): {exc.strerror}", file=sys.stderr)
        else:
            print(f"usv-sitl: run folder {run_dir}: {exc}", file=sys.stderr)
        return EXIT_FAIL
    if metrics is not None:
        for line in summary_lines(metrics):
            print(line)
        if args.json:
            Path(args.json).write_text(json.dumps(metrics, indent=2) + "\n")
    if args.radio is not None:
        try:
            r = json.loads((run_dir / "radio.json").read_text())
            print(f"usv-sitl: radio {r['preset']}: utilisation {r['utilisation']:.3f} over {r['interval_s']:.0f} s "
                  f"(busiest {r['utilisation_window_s']:g} s: {r['utilisation_max_window']:.3f}), "
                  f"{r['frames']} frames, {r['dropped_frames']} dropped (radio.json)")
        except (OSError, ValueError, KeyError) as exc:
            print(f"usv-sitl: no radio report: {exc}", file=sys.stderr)
    print(f"usv-sitl: run folder {run_dir}; {'mission succeeded' if code == 0 else 'mission FAILED'}")
    return code


if __name__ == "__main__":
    sys.exit(main())
