"""The operator's authority over one boat (issue 11): a GCS takes vessel 2, the software never takes it back.

A pymavlink client on the ground station's GCS output, as MAVProxy or QGroundControl would be,
sends HOLD (or a disarm) to system id 2 while the formation runs.  The takeover must stick for
60 s of simulated time, the other two must go on and keep clear of it, `usv-gs status --json`
must show the override on vessel 2 only, and handing it back (GUIDED from the GCS, or
`usv-gs release 2`) must bring it back into the formation.
"""
import json
import math
import socket
import subprocess
import sys
import time

import pytest

from sitl.launcher import SitlRun
from tests.helpers.scenario import SC, write_scenario
from tests.helpers.sitl import (MODE_GUIDED, MODE_HOLD, SPEEDUP, UdpTap, assert_no_orphans, gpi_positions,
                                position_at, wait_sim, wait_until)
from usv_common.mavlink import dialect


class Gcs:
    """A GCS on a UDP port: learns the ground station's address, keeps what it hears."""

    def __init__(self) -> None:
        self.mod = dialect.load()
        self.rx = self.mod.MAVLink(None)
        self.rx.robust_parsing = True
        self.tx = self.mod.MAVLink(None, srcSystem=255, srcComponent=190)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.02)
        self.port = self.sock.getsockname()[1]
        self.gs = None
        self.texts: list[str] = []

    def pump(self, seconds: float = 0.02) -> None:
        """Take what arrives for a moment (wall seconds; the waits are on simulated time)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                data, addr = self.sock.recvfrom(65535)
            except TimeoutError:
                continue
            self.gs = addr
            for m in self.rx.parse_buffer(data) or []:
                if m.get_type() == "STATUSTEXT":
                    self.texts.append(m.text)

    def command(self, target: int, command: int, p1: float, p2: float = 0.0) -> None:
        msg = self.mod.MAVLink_command_long_message(target, 1, command, 0, p1, p2, 0, 0, 0, 0, 0)
        self.sock.sendto(bytes(msg.pack(self.tx)), self.gs)


def _status(run: SitlRun) -> dict:
    out = subprocess.run([sys.executable, "-m", "usv_cli.main", "status", "--gs", run.gs_name, "--json"],
                         capture_output=True, text=True, timeout=20)
    assert out.returncode == 0, out.stderr
    return {r["sysid"]: r for r in json.loads(out.stdout)["vessels"]}


@pytest.mark.parametrize("how", ["hold", "disarm"])
def test_gcs_takes_one_boat_and_keeps_it(tmp_path, how):
    mission = write_scenario(tmp_path / "m.yaml", SC / "obstacle_avoidance.yaml", duration_s=260)
    gcs = Gcs()
    run = SitlRun(str(mission), SPEEDUP, None, None, tmp_path / "run",
                  extra_gs=["--gcs", f"udpout:127.0.0.1:{gcs.port}"])
    taps = []
    try:
        run.start_gs()
        for i in range(run.sc.vessels):
            tap = UdpTap(run.start_sim(i))
            taps.append(tap)
            run.start_onboard(i, vehicle_port=tap.port)
        tap2 = taps[1]
        wait_until(lambda: all(t.messages("SET_POSITION_TARGET_LOCAL_NED", "up") for t in taps),
                   "the fleet to be commanded", clock=tap2, sim_s=90)
        wait_sim(tap2, 20, each=gcs.pump)                     # under way toward the obstacle
        assert gcs.gs is not None, "nothing heard on the GCS output"
        if how == "hold":
            gcs.command(2, 176, 1.0, float(MODE_HOLD))        # MAV_CMD_DO_SET_MODE, HOLD
        else:
            gcs.command(2, 400, 0.0)                          # MAV_CMD_COMPONENT_ARM_DISARM, disarm
        t_take, wall_take = tap2.sim_s, time.monotonic()
        wait_sim(tap2, 30, each=gcs.pump)
        rows = _status(run)
        assert rows[2]["override"] and not rows[1]["override"] and not rows[3]["override"], rows
        wait_sim(tap2, 31, each=gcs.pump)
        wall_end = time.monotonic()
        # the takeover sticks: no command to vessel 2 a second after it, and its vehicle stays as the operator left it
        late = tap2.messages("SET_POSITION_TARGET_LOCAL_NED", "up", since=t_take + 1.0)
        assert not late, f"{len(late)} commands to vessel 2 after the takeover"
        hbs = [m for _, m in tap2.messages("HEARTBEAT", "down", since=t_take + 2.0) if m.type == 11]
        assert hbs, "no heartbeat from vessel 2"
        if how == "hold":
            assert all(m.custom_mode == MODE_HOLD for m in hbs), {m.custom_mode for m in hbs}
        else:
            assert all(not m.base_mode & 128 for m in hbs), "vessel 2 re-armed by the software"
        assert any("takeover" in t for t in gcs.texts), gcs.texts
        # the others went on, and kept clear of it (on the wall clock: each vehicle's simulated clock
        # started at a different moment; a wall second is SPEEDUP simulated seconds)
        origin = run.sc.origin
        pos = [gpi_positions(t, origin, t.sim_at(wall_take), wall=True) for t in taps]
        moved = [math.dist(position_at(p, wall_take + 1.0 / SPEEDUP), position_at(p, wall_end)) for p in pos]
        print(f"figure: {how}: moved during the takeover {moved[0]:.1f} / {moved[1]:.1f} / {moved[2]:.1f} m")
        assert moved[0] > 10.0 and moved[2] > 10.0
        gaps = [math.dist(position_at(pos[1], t), position_at(pos[j], t)) for j in (0, 2) for t, _x, _y in pos[1]]
        gaps = [g for g in gaps if math.isfinite(g)]
        assert gaps
        closest = min(gaps)
        print(f"figure: {how}: closest approach to the taken vessel {closest:.2f} m")
        assert closest >= 2.5
        # hand back: GUIDED from the GCS (hold), or usv-gs release 2 (disarm)
        if how == "hold":
            gcs.command(2, 176, 1.0, float(MODE_GUIDED))
        else:
            out = subprocess.run([sys.executable, "-m", "usv_cli.main", "release", "2", "--gs", run.gs_name],
                                 capture_output=True, text=True, timeout=20)
            assert out.returncode == 0, out.stdout + out.stderr
        t_back = tap2.sim_s

        def formed() -> bool:
            gcs.pump(0.2)
            r = _status(run)
            return not r[2]["override"] and all(
                v["neighbour_error_m"] is not None and v["neighbour_error_m"] < 0.2 for v in r.values())
        wait_until(formed, "the formation to re-form with vessel 2", clock=tap2, sim_s=60)
        print(f"figure: {how}: re-formed {tap2.sim_s - t_back:.0f} s (sim) after the hand-back")
    finally:
        for t in taps:
            t.close()
        run.fleet.stop_all()
        gcs.sock.close()
    assert_no_orphans(run.fleet.pids())
