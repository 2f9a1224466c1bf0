"""Issue 5: a ground control station (here a plain pymavlink-style client) on the GCS port
sees every vessel by its own system id, at its position, and its commands reach one vessel."""
import json
import math
import socket
import subprocess
import sys
import time

from sitl.launcher import SitlRun
from tests.helpers.scenario import SC
from tests.helpers.sitl import SPEEDUP, assert_no_orphans, wait_sim, wait_until
from usv_common.mavlink import dialect
from usv_common.mavlink.parser import reset_parser

UNDER_WAY_S = 65.0   # on vessel 2's clock (s since its boot): the moment 12 wall seconds at 5x gave before


class RelayedClock:
    """The simulated time of one vessel, from the GLOBAL_POSITION_INT the ground station relays to the GCS."""

    def __init__(self, gpi: dict[int, object], sysid: int) -> None:
        self.gpi, self.sysid = gpi, sysid

    @property
    def sim_s(self) -> float:
        m = self.gpi.get(self.sysid)
        return m.time_boot_ms * 1e-3 if m is not None else 0.0


def test_gcs_sees_the_fleet_and_reaches_one_vessel(tmp_path):
    mod = dialect.load()
    rx = mod.MAVLink(None)
    rx.robust_parsing = True
    gcs_mav = mod.MAVLink(None, srcSystem=255, srcComponent=190)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.05)
    port = sock.getsockname()[1]
    run = SitlRun(str(SC / "obstacle_avoidance.yaml"), SPEEDUP, None, None, tmp_path / "run",
                  extra_gs=["--gcs", f"udpout:127.0.0.1:{port}"])
    heartbeats: dict[int, int] = {}
    gpi: dict[int, object] = {}
    acks = []
    gs_addr = None

    def pump(seconds: float = 0.05) -> None:
        """Take what arrives for a moment (wall seconds; the waits are on simulated time)."""
        nonlocal gs_addr
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                data, addr = sock.recvfrom(65535)
            except TimeoutError:
                continue
            gs_addr = addr
            for m in rx.parse_buffer(data) or []:
                reset_parser(rx)
                k = m.get_type()
                if k == "HEARTBEAT" and m.get_srcComponent() == 1:
                    heartbeats[m.get_srcSystem()] = m.type
                elif k == "GLOBAL_POSITION_INT":
                    gpi[m.get_srcSystem()] = m
                elif k == "COMMAND_ACK" and m.command == 512:
                    acks.append((m.get_srcSystem(), m.result))
    try:
        run.start_all()
        clock = RelayedClock(gpi, 2)
        # every vessel's heartbeat and position relayed (the clock starts with vessel 2's first position)
        wait_until(lambda: heartbeats == {1: 11, 2: 11, 3: 11} and len(gpi) == 3, "every vessel at the GCS",
                   clock=clock, sim_s=60, each=pump)
        wait_until(lambda: clock.sim_s >= UNDER_WAY_S, "the fleet under way", clock=clock, sim_s=UNDER_WAY_S, each=pump)
        assert heartbeats == {1: 11, 2: 11, 3: 11}, heartbeats
        # positions match what the ground station holds for each vessel
        out = subprocess.run([sys.executable, "-m", "usv_cli.main", "status", "--gs", run.gs_name, "--json"],
                             capture_output=True, text=True, timeout=20)
        rows = {r["sysid"]: r for r in json.loads(out.stdout)["vessels"]}
        wait_sim(clock, 6.0, each=pump)               # the positions relayed meanwhile, as the status answered
        for sysid in (1, 2, 3):
            m = gpi[sysid]
            x, y = run.sc.origin.to_local(m.lat * 1e-7, m.lon * 1e-7)
            err = math.hypot(x - rows[sysid]["x_m"], y - rows[sysid]["y_m"])
            print(f"figure: sysid {sysid} GCS position vs fleet state {err:.2f} m")
            assert err < 3.0   # positions are relayed at 1 Hz while the vessel moves at up to 2 m/s
        # a GCS command to vessel 2 only: MAV_CMD_REQUEST_MESSAGE (512) for SYS_STATUS (1)
        cmd = mod.MAVLink_command_long_message(2, 1, 512, 0, 1.0, 0, 0, 0, 0, 0, 0)
        sock.sendto(bytes(cmd.pack(gcs_mav)), gs_addr)
        wait_until(lambda: (2, 0) in acks, "vessel 2's COMMAND_ACK", clock=clock, sim_s=15, each=pump)
        wait_sim(clock, 5, each=pump)                 # and then no answer from another vessel
        assert (2, 0) in acks and all(s == 2 for s, _ in acks), acks
    finally:
        run.fleet.stop_all()
        sock.close()
    assert_no_orphans(run.fleet.pids())
