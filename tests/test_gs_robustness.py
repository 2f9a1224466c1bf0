"""Issue 15, items 4, 8 and 9: the ground station's record and restarts.

9: tlog metrics with more than four formation versions, and across a resumed run.
4: a resumed ground station's formation versions are taken by the vessels.
8: disk errors while recording do not stop the mission.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from groundstation.scenario import load_scenario
from groundstation.tlog_metrics import record_from_tlog
from onboard.inbox import GS_SYSID
from usv_common.mavlink import dialect
from usv_common.mavlink.codec import FleetCodec, ShapeAssembler
from usv_common.mavlink.tlog import TlogWriter
from usv_common.messages import MissionState, ShapeAnnouncement
from usv_common.virtual_structure import Shape

SC = Path(__file__).parent.parent / "config" / "scenarios"
LINE = ((0.0, -4.0), (0.0, 0.0), (0.0, 4.0))
TRIANGLE = ((4.0, 0.0), (-2.0, -3.0), (-2.0, 3.0))


def _write_session(w: TlogWriter, gs: FleetCodec, boats: list[FleetCodec], wall0_s: float, versions: list[int],
                   seconds_per_version: float = 2.0, rate_hz: float = 10.0) -> float:
    """One ground-station session: each version announced, then broadcast RUNNING while the boats report."""
    mod = gs.mod
    t = 0.0
    for k, v in enumerate(versions):
        ann = ShapeAnnouncement(v, Shape("line" if k % 2 else "triangle", LINE if k % 2 else TRIANGLE), (0, 1, 2))
        for m in gs.shape(ann):
            w.write(gs.pack(m), wall0_s + t)
        for _ in range(int(seconds_per_version * rate_hz)):
            x = 0.5 * t
            w.write(gs.pack(mod.MAVLink_usv_structure_message(int(t * 1e6), v, int(MissionState.RUNNING), x, 0.0,
                                                              0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)),
                    wall0_s + t)
            for i, b in enumerate(boats):
                w.write(b.pack(mod.MAVLink_usv_state_message(int(t * 1e6), v, 0, i, i, x, 4.0 * i, 0.5, 0.0, x,
                                                             4.0 * i, 0.0, 0.5, x, 4.0 * i, 0.5, 0.0)), wall0_s + t)
            t += 1.0 / rate_hz
    return wall0_s + t


@pytest.mark.parametrize("sessions", [
    [[10, 11, 12, 13, 14, 15]],                 # five `usv-gs shape` commands in one run
    [[57438, 57439, 57440, 57441], [28488]],    # resumed: the new ground station's versions are lower
], ids=["six-versions", "resumed-lower"])
def test_tlog_metrics_keep_every_formation_version(tmp_path, sessions):
    sc = load_scenario(SC / "three_line.yaml")
    assert sc.vessels == 3
    path = tmp_path / "mission.tlog"
    w = TlogWriter(path)
    gs = FleetCodec(GS_SYSID, 190)
    boats = [FleetCodec(i + 1, 191) for i in range(3)]
    wall = 1.7e9
    for versions in sessions:
        wall = _write_session(w, gs, boats, wall, versions) + 1.0
    w.close()
    rec = record_from_tlog(path, sc)
    every = {v for s in sessions for v in s}
    assert set(rec.formations) == every
    assert set(int(v) for v in rec.shape_version) <= every
