"""Issue 15, items 4, 8 and 9: the ground station's record and restarts.

9: tlog metrics with more than four formation versions, and across a resumed run.
4: a resumed ground station's formation versions are taken by the vessels.
8: disk errors while recording do not stop the mission.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from groundstation.scenario import load_scenario
from analysis.tlog_metrics import record_from_tlog
from onboard.inbox import GS_SYSID
from usv_common.mavlink import dialect
from usv_common.mavlink.codec import FleetCodec, ShapeAssembler
from usv_common.mavlink.tlog import TlogWriter
from usv_common.messages import MissionState, ShapeAnnouncement
from usv_common.virtual_structure import Shape

SC = Path(__file__).resolve().parents[2] / "config" / "scenarios"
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
    assert {int(v) for v in rec.shape_version} <= every


# ---------------------------------------------------------------- item 4: --resume at speedup 1
class _StillClock:
    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.t += max(0.0, seconds)


def _station(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, random_version: int, resume: bool):
    from groundstation import process
    from usv_common.mavlink.fleet_link import FleetSocket

    monkeypatch.setattr(process.secrets, "randbelow", lambda n: random_version)
    sc = load_scenario(SC / "shape_change.yaml")
    fleet = FleetSocket("udpin:127.0.0.1:0")
    gs = process.GroundStation(sc, fleet, _StillClock(), sc.origin, None, checkpoint=tmp_path / "checkpoint.json",
                               resume=resume)
    return gs, fleet


def _announcements(gs) -> list[bytes]:
    from groundstation.station import current
    o = gs.origin
    return [gs.codec.pack(gs.codec.origin(o.lat_deg, o.lon_deg, o.alt_m))] + [
        gs.codec.pack(m) for m in gs.codec.shape(current(gs.gs))]


def _acked_versions(inbox, packets: list[bytes], now_s: float) -> set[int]:
    mod = dialect.load()
    rx = FleetCodec(1, 191, mod)
    inbox.outbox.clear()
    for p in packets:
        for m in rx.parse(p):
            inbox.handle(m, now_s)
    acks = set()
    for p in inbox.outbox:
        acks |= {int(m.version) for m in rx.parse(p) if m.get_type() == "USV_SHAPE_ACK"}
    return acks


def test_a_resumed_ground_station_is_acknowledged_by_the_vessels(tmp_path, monkeypatch):
    from groundstation.station import request_shape
    from onboard.inbox import FleetInbox

    # the first ground station: versions 57438..57441 (three shape changes), acknowledged, checkpointed
    old, f1 = _station(tmp_path, monkeypatch, 57438, resume=False)
    f1.close()
    inbox = FleetInbox(0, FleetCodec(1, 191))
    assert _acked_versions(inbox, _announcements(old), 1.0) == {57438}
    for k, shape in enumerate(("line", "triangle", "line")):
        old.gs = request_shape(old.gs, old.cfg, shape, [(0.0, -8.0), (0.0, 0.0), (0.0, 8.0)])
        assert _acked_versions(inbox, _announcements(old), 2.0 + k) == {57439 + k}
    old._save_checkpoint(30.0)
    # restarted with --resume at speedup 1 (the clock did not go back); the random draw is lower
    new, f2 = _station(tmp_path, monkeypatch, 28488, resume=True)
    f2.close()
    assert new.mission.resume_mt_s == 30.0
    v = new.gs.shape_version
    assert _acked_versions(inbox, _announcements(new), 10.0) == {v}
    assert v in inbox.formations


def test_the_assembler_takes_a_new_version_lower_than_the_ones_it_holds():
    # e.g. the uint16 formation version wrapped, or a fresh ground station drew a lower start
    gs = FleetCodec(GS_SYSID, 190)
    asm = ShapeAssembler(3)
    for v in (65532, 65533, 65534, 65535, 3):
        for m in gs.shape(ShapeAnnouncement(v, Shape("line", LINE), (0, 1, 2))):
            asm.add(m)
    assert 3 in asm.done and len(asm.done) == 4


@pytest.mark.parametrize("draw, checkpoint, want", [
    (28488, None, 28488),              # fresh: the random draw
    (28488, 57441, 57441 + 64),        # resumed: beyond the old versions, whatever the draw
    (28488, 0, 64),
    (28488, 65000, 28488 % 64),        # no room left below 65535: low again (the assembler takes it)
])
def test_starting_version(draw, checkpoint, want):
    from groundstation.process import VERSION_MAX, starting_version
    v = starting_version(draw, checkpoint)
    assert v == want and 0 <= v <= VERSION_MAX


# ---------------------------------------------------------------- item 8: disk errors
class _FullDisk:
    """A file that takes a few writes, then fails as a full disk does."""

    def __init__(self, ok_writes: int = 3) -> None:
        self.ok_writes = ok_writes
        self.writes = 0

    def write(self, data: bytes) -> int:
        self.writes += 1
        if self.writes > self.ok_writes:
            raise OSError(28, "No space left on device")
        return len(data)

    def flush(self) -> None:
        raise OSError(28, "No space left on device")

    def close(self) -> None:
        raise OSError(28, "No space left on device")


def test_a_full_disk_stops_the_recording_not_the_writer(tmp_path, caplog):
    w = TlogWriter(tmp_path / "x.tlog")
    w._fh.close()
    w._fh = _FullDisk()
    with caplog.at_level("ERROR"):
        for _ in range(100):
            w.write(b"\xfd" + bytes(20))
        w.flush()
        w.close()
    assert w.failed is not None and "No space left on device" in w.failed
    assert w.dropped == 97
    assert len([r for r in caplog.records if r.levelname == "ERROR"]) == 1   # said once


def test_the_ground_station_flies_on_when_the_tlog_and_checkpoint_cannot_be_written(tmp_path, monkeypatch):
    from groundstation import process
    from usv_common.mavlink.fleet_link import FleetSocket

    sc = load_scenario(SC / "three_line.yaml")
    fleet = FleetSocket("udpin:127.0.0.1:0")
    clock = _StillClock()
    tlog = TlogWriter(tmp_path / "mission.tlog")
    tlog._fh.close()
    tlog._fh = _FullDisk()
    # a checkpoint in a folder that is gone (as a read-only or removed run folder)
    gs = process.GroundStation(sc, fleet, clock, sc.origin, tlog, checkpoint=tmp_path / "gone" / "checkpoint.json")
    try:
        for k in range(20):
            clock.t = 0.1 * k
            assert gs.tick(clock.t)          # before: OSError out of the loop
        gs._save_checkpoint(1.0)
        gs.run(lambda: clock.t > 3.0)        # its last flush fails too
    finally:
        fleet.close()
    assert getattr(gs, "recording_failed", None) and "No space left" in gs.recording_failed
    assert "RECORDING FAILED" in gs.status_line(clock.t)


def test_usv_gs_run_refuses_an_unwritable_run_folder_with_a_message(tmp_path, capsys):
    from usv_cli.main import main
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code = main(["run", str(SC / "three_line.yaml"), "--run-dir", str(blocker / "run"), "--fleet",
                 "udpin:127.0.0.1:0", "--gcs", "none", "-q"])
    assert code == 1
    assert "cannot write to the run folder" in capsys.readouterr().err


def test_usv_sitl_ends_with_a_message_on_an_unwritable_run_folder(tmp_path, capsys):
    from sitl.launcher import main
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code = main([str(SC / "three_line.yaml"), "--run-dir", str(blocker / "run"), "-q"])
    assert code == 1
    assert "usv-sitl: cannot write" in capsys.readouterr().err


def test_usv_sitl_says_why_a_cut_short_recording_has_no_metrics(tmp_path):
    from sitl.launcher import SitlRun
    run = SitlRun(str(SC / "three_line.yaml"), 1.0, None, None, tmp_path / "run", signing=False)
    (tmp_path / "run" / "mission.tlog").write_bytes(b"\x00" * 7)   # the disk filled at once
    assert run.metrics() is None
    assert "no USV_STRUCTURE" in run.metrics_error
