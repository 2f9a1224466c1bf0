"""Multi-process SITL in real time: onboard loop overruns and jitter at 20 Hz for 3, 12 and 24 vessels.

Run: .venv/bin/python benchmarks/bench_sitl.py [--sizes 3,12,24] [--keep]

For each fleet size, sitl.launcher.launch (what `usv-sitl` runs) starts
the ground station, N usv-sim and N usv-onboard processes on 127.0.0.1 at
speedup 1 (real time), on a scenario written here: a grid of slots 6 m apart,
vessels starting in formation, a straight line north at 1 m/s, a short
mission (45 s; 40 s for 24 vessels; the metrics' steady window opens 30 s
after forming).  Afterwards each onboard's final stdout line (`usv-onboard
vessel I loop ticks T overruns O lateness_p99_ms L busy_s B`, in
RUN/onboard-I.out) gives the fleet's overrun fraction (sum O /
sum T) and the per-vessel p99 start lateness (period jitter) at 20 Hz; the
metrics come from the tlog (analysis.tlog_metrics, as usv-sitl prints
them).  A sampler thread reads utime+stime of every process of the run from
/proc (matched by the run folder in its command line) to split the CPU
between ground station, simulators and onboards.  After each run, no process
of the run may be left: the launched pids and any process naming the run
folder are checked (and, if any were left, stopped by pid and reported).
The run folders live in a temporary directory (kept with --keep).
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import re
import signal
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _fleet  # noqa: E402

import yaml  # noqa: E402

from sitl.launcher import launch  # noqa: E402

LINE = re.compile(r"^usv-onboard vessel (\d+) loop ticks (\d+) overruns (\d+) lateness_p99_ms ([\d.]+) busy_s ([\d.]+)")
DURATION_S = {3: 45.0, 12: 45.0, 24: 40.0}
CLK = os.sysconf("SC_CLK_TCK")


def pid_alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def procs_naming(text: str) -> list[int]:
    """Pids of live processes whose command line contains text (our own run folder)."""
    out = []
    me = os.getpid()
    for d in os.listdir("/proc"):
        if not d.isdigit() or int(d) == me:
            continue
        try:
            with open(f"/proc/{d}/cmdline", "rb") as fh:
                cmd = fh.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if text in cmd and pid_alive(int(d)):
            out.append(int(d))
    return out


class CpuSampler(threading.Thread):
    """Samples utime+stime of the run's processes every second; keeps the last value per pid."""

    def __init__(self, run_dir: Path) -> None:
        super().__init__(daemon=True)
        self.run_dir = str(run_dir)
        self.cpu_s: dict[int, float] = {}
        self.kind: dict[int, str] = {}
        self.stop_flag = threading.Event()

    def run(self) -> None:
        while not self.stop_flag.wait(1.0):
            self.sample()

    def sample(self) -> None:
        for d in os.listdir("/proc"):
            if not d.isdigit():
                continue
            pid = int(d)
            try:
                with open(f"/proc/{d}/cmdline", "rb") as fh:
                    cmd = fh.read().replace(b"\0", b" ").decode(errors="replace")
                if self.run_dir not in cmd:
                    continue
                with open(f"/proc/{d}/stat") as fh:
                    f = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            self.cpu_s[pid] = (int(f[11]) + int(f[12])) / CLK
            self.kind[pid] = ("onboard" if "onboard.cli" in cmd else "sim" if "sim_vehicle.cli" in cmd
                              else "groundstation" if "usv_cli.main" in cmd else "other")


def run_size(n: int, root: Path) -> dict[str, Any]:
    run_dir = root / f"sitl-{n}"
    run_dir.mkdir(parents=True)
    doc = _fleet.fleet_document(n, "line", DURATION_S[n], name=f"bench_sitl_{n}")
    scenario = root / f"bench_sitl_{n}.yaml"
    scenario.write_text(yaml.safe_dump(doc, sort_keys=False))
    sampler = CpuSampler(run_dir)
    sampler.start()
    w0 = time.monotonic()
    code, metrics, fleet = launch(str(scenario), 1.0, None, None, run_dir, 2.0 * DURATION_S[n] + 90.0, False)
    wall = time.monotonic() - w0
    sampler.stop_flag.set()
    sampler.join()
    # nothing of this run may be left
    left = [p for p in fleet.pids() if pid_alive(p)] + procs_naming(str(run_dir))
    left = sorted(set(left))
    for p in left:
        try:
            os.kill(p, signal.SIGKILL)
        except ProcessLookupError:
            pass
    rows = []
    for i in range(n):
        path = run_dir / f"onboard-{i}.out"
        lines = [x for x in path.read_text().splitlines() if LINE.match(x)] if path.exists() else []
        if lines:
            m = LINE.match(lines[-1])
            assert m is not None
            rows.append({"vessel": int(m[1]), "ticks": int(m[2]), "overruns": int(m[3]),
                         "lateness_p99_ms": float(m[4]), "busy_s": float(m[5])})
    cpu: dict[str, float] = {}
    for pid, c in sampler.cpu_s.items():
        cpu[sampler.kind[pid]] = cpu.get(sampler.kind[pid], 0.0) + c
    return {"n": n, "code": code, "metrics": metrics, "rows": rows, "wall_s": wall, "left": left,
            "cpu": cpu, "run_dir": run_dir, "signed": (run_dir / "fleet.key").exists()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="3,12,24", help="fleet sizes to run, comma-separated (from 3, 12, 24)")
    ap.add_argument("--keep", action="store_true", help="keep the run folders (printed)")
    args = ap.parse_args()
    _fleet.print_header()
    sizes = [int(x) for x in args.sizes.split(",")]
    logging.basicConfig(level=logging.WARNING)
    root = Path(tempfile.mkdtemp(prefix="bench_sitl_"))
    print(f"machine_cores: {os.cpu_count()}")
    try:
        for n in sizes:
            load0 = os.getloadavg()[0]
            r = run_size(n, root)
            rows, m = r["rows"], r["metrics"] or {}
            ticks = sum(x["ticks"] for x in rows)
            over = sum(x["overruns"] for x in rows)
            p99 = [x["lateness_p99_ms"] for x in rows]
            busy = [x["busy_s"] / (x["ticks"] * 0.05) for x in rows if x["ticks"]]
            p = f"vessels_{n}"
            print(f"{p}_mission_s: {DURATION_S[n]:.0f} (speedup 1, line path, start in formation)")
            print(f"{p}_fleet_signing: {'on' if r['signed'] else 'off'} (usv-sitl's default)")
            print(f"{p}_exit_code: {r['code']} ({'mission succeeded' if r['code'] == 0 else 'mission FAILED'})")
            print(f"{p}_wall_s: {r['wall_s']:.1f} (launch to all stopped; load average before {load0:.2f})")
            print(f"{p}_onboard_reports: {len(rows)}/{n}")
            if ticks:
                print(f"{p}_overrun_fraction: {over / ticks:.4f} ({over} of {ticks} ticks)")
                print(f"{p}_lateness_p99_ms: max {max(p99):.2f}, median {statistics.median(p99):.2f} "
                      f"(per-vessel p99 of tick start minus deadline; period 50 ms)")
                print(f"{p}_onboard_busy_fraction_wall_pct: mean {100 * statistics.mean(busy):.2f}, "
                      f"max {100 * max(busy):.2f}")
            cpu = r["cpu"]
            span = r["wall_s"]
            print(f"{p}_cpu_cores_used: " + ", ".join(f"{k} {v / span:.3f}" for k, v in sorted(cpu.items()))
                  + f", total {sum(cpu.values()) / span:.2f} of {os.cpu_count()} (mean over the wall time)")
            if m:
                fe = (m.get("formation_error_m") or {}).get("max")
                print(f"{p}_min_separation_m: {m.get('min_separation_m'):.2f}")
                print(f"{p}_formation_error_max_m: {fe:.3f}" if fe is not None else f"{p}_formation_error_max_m: n/a")
                ttf = m.get("time_to_form_s")
                print(f"{p}_time_to_form_s: {ttf:.1f}" if ttf is not None else f"{p}_time_to_form_s: n/a")
                print(f"{p}_duration_from_tlog_s: {m.get('duration_s', 0.0):.1f}")
            ok = (r["code"] == 0 and bool(m) and m.get("min_separation_m", 0.0) >= 2.5 and ticks > 0
                  and over / ticks < 0.01)
            print(f"{p}_target_under_1pct_overruns_and_separation_ge_2.5m: {'PASS' if ok else 'FAIL'}")
            stopped = f" (stopped now: {r['left']})" if r['left'] else ""
            print(f"{p}_processes_left_behind: {len(r['left'])}{stopped}")
            if m:
                (root / f"metrics-{n}.json").write_text(json.dumps(m, indent=2))
    finally:
        if args.keep:
            print(f"run_folders: {root}")
        else:
            import shutil
            shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
