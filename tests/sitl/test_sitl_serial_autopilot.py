"""Issue 12, fresh install: the onboard's serial autopilot link, against usv-sim on a pseudo-terminal.

``usv-sim --pty`` serves the simulated Rover's MAVLink on the master end of a
new pty and prints the slave's path; the onboard's VehicleLink opens that path
as ``/dev/pts/N,57600`` through pymavlink's serial link (pyserial), as it would
/dev/serial0 on a companion computer.  Heartbeat seen, GUIDED set, armed, and a
speed setpoint moves the simulated boat.  usv-onboard --check does the same over
its CLI.  Every wait is bounded; usv-sim is stopped and reaped.
"""
from __future__ import annotations

import contextlib
import math
import os
import selectors
import subprocess
import sys
import time
from pathlib import Path
from typing import Any
from collections.abc import Callable, Iterator

import pytest

from onboard.modes import MODE_GUIDED
from onboard.process import MSG_ATTITUDE, MSG_GLOBAL_POSITION_INT
from onboard.vehicle import VehicleLink
from usv_common.connection import check_connection
from usv_common.geo import Origin

SPEEDUP = 2.0
HOME = Origin(-35.3632621, 149.1652374, 584.0)
ROOT = Path(__file__).resolve().parents[2]


@contextlib.contextmanager
def usv_sim_on_a_pty(tmp_path: Path, duration_s: float = 120.0) -> Iterator[tuple[subprocess.Popen[str], str]]:
    """usv-sim --pty as a real process; (process, slave path); stopped and reaped afterwards."""
    errlog = open(tmp_path / "usv-sim.stderr", "w")
    env = dict(os.environ, PYTHONUNBUFFERED="1", PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(
        [sys.executable, "-m", "sim_vehicle.cli", "--pty", "--speedup", str(SPEEDUP), "--duration", str(duration_s),
         f"--home={HOME.lat_deg},{HOME.lon_deg},{HOME.alt_m},0", "--seed", "3"],
        stdout=subprocess.PIPE, stderr=errlog, text=True, env=env)
    try:
        assert proc.stdout is not None
        sel = selectors.DefaultSelector()
        sel.register(proc.stdout, selectors.EVENT_READ)
        ready = sel.select(timeout=20.0)
        sel.close()
        line = proc.stdout.readline() if ready else ""
        errlog.flush()
        assert line.startswith("usv-sim instance 0 sysid 1 link /dev/"), \
            (line, (tmp_path / "usv-sim.stderr").read_text())
        yield proc, line.split()[-1]
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
        if proc.stdout is not None:
            proc.stdout.close()
        errlog.close()


def wait_until(link: VehicleLink, cond: Callable[[], bool], wall_s: float, each: Callable[[], None] | None = None,
               ) -> bool:
    """Poll the link (and call each every 50 ms) until cond() or wall_s have passed."""
    deadline = time.monotonic() + wall_s
    next_each = 0.0
    while time.monotonic() < deadline:
        now = time.monotonic()
        link.poll(now)
        if cond():
            return True
        if each is not None and now >= next_each:
            each()
            next_each = now + 0.05
        time.sleep(0.01)
    return False


def local(view: Any) -> tuple[float, float]:
    return HOME.to_local(view.lat_deg, view.lon_deg)


@pytest.mark.sitl
def test_serial_vehicle_link_to_usv_sim_on_a_pty(tmp_path: Path) -> None:
    with usv_sim_on_a_pty(tmp_path) as (proc, path):
        connection = check_connection(f"{path},57600", "--vehicle", "", ("udpout",), serial=True)
        assert connection.mode == "serial" and connection.port == 57600
        link = VehicleLink(connection.text, 1)
        try:
            assert type(link.conn).__name__ == "mavserial"          # pymavlink's serial link, on pyserial
            v = link.view
            # heartbeat seen
            assert wait_until(link, lambda: v.sysid == 1 and v.mode is not None, 20.0, link.heartbeat), \
                (tmp_path / "usv-sim.stderr").read_text()
            for mid in (MSG_GLOBAL_POSITION_INT, MSG_ATTITUDE):
                link.request_interval(mid, 10.0)
            assert wait_until(link, lambda: math.isfinite(v.lat_deg) and math.isfinite(v.yaw_rad), 10.0)
            x0, y0 = local(v)
            # GUIDED set, then armed
            assert wait_until(link, lambda: v.mode == MODE_GUIDED, 10.0, lambda: link.set_mode(MODE_GUIDED))
            assert wait_until(link, lambda: v.armed, 10.0, lambda: link.arm(True))
            # a setpoint moves the simulated boat: 1.5 m/s for 4 simulated seconds (2 wall seconds)
            t_end = time.monotonic() + 4.0 / SPEEDUP
            wait_until(link, lambda: time.monotonic() > t_end, 10.0,
                       lambda: link.speed_yaw_rate(1.5, 0.0, int(time.monotonic() * 1000)))
            x1, y1 = local(v)
            moved = math.hypot(x1 - x0, y1 - y0)
            assert moved > 2.0, (moved, v)
            assert v.speed_m_s > 0.5 and link.bad == 0 and not link.rejected
            # stop and disarm: the boat answers over the same serial link
            assert wait_until(link, lambda: not v.armed, 10.0, lambda: link.arm(False))
        finally:
            link.close()
        assert proc.poll() is None                               # usv-sim still serving
    assert proc.returncode == 0                                  # SIGTERM: a clean stop, reaped


@pytest.mark.sitl
def test_usv_onboard_check_over_a_serial_device(tmp_path: Path) -> None:
    """The fresh-install path end to end: usv-onboard's CLI opens /dev/pts/N,57600 and reports the vehicle."""
    import yaml

    from groundstation.scenario import load_scenario

    sc = load_scenario(str(ROOT / "config" / "scenarios" / "three_line.yaml"))
    with usv_sim_on_a_pty(tmp_path) as (proc, path):
        cfg = tmp_path / "onboard.yaml"
        cfg.write_text(yaml.safe_dump(sc.onboard_document(0, f"{path},57600", "udpout:127.0.0.1:14600")))
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        out = subprocess.run([sys.executable, "-m", "onboard.cli", str(cfg), "--check", "--check-timeout", "4"],
                             capture_output=True, text=True, timeout=60, env=env)
        assert out.returncode == 0, (out.stdout, out.stderr)
        assert f"vehicle      system 1 component 1 on {path},57600" in out.stdout
        assert "GLOBAL_POSITION_INT" in out.stdout and "No module named" not in out.stderr


@pytest.mark.parametrize("argv, links", [(["--pty"], ["pty"]), (["--pty", "--count", "2"], ["pty", "pty"])])
def test_usv_sim_pty_gives_each_hull_its_own_pty(argv: list[str], links: list[str]) -> None:
    from sim_vehicle import cli
    assert [s.link for s in cli.plan_hulls(cli.make_parser().parse_args(argv))] == links


def test_usv_sim_pty_and_link_together_are_refused() -> None:
    from sim_vehicle import cli
    with pytest.raises(cli.SimConfigError, match="--pty or --link"):
        cli.plan_hulls(cli.make_parser().parse_args(["--pty", "--link", "udpin:127.0.0.1:0"]))


def test_pyserial_is_a_declared_dependency() -> None:
    """The fresh-install failure ("No module named 'serial'") came from pyserial missing from the dependencies."""
    import re

    text = (ROOT / "pyproject.toml").read_text()
    block = re.search(r"^dependencies = \[(.*?)^\]", text, re.S | re.M)   # tomllib is 3.11+, the project 3.10+
    assert block is not None and re.search(r'^\s*"pyserial\b', block.group(1), re.M), block
