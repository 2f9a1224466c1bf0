"""The fleet dialect and codec: round trips, validation, chunking, the inbox's handlers, tlogs."""
import math
import subprocess
import sys

import numpy as np
import pytest

from onboard.inbox import GS_SYSID, FleetInbox
from usv_common.mavlink import dialect
from usv_common.mavlink.codec import FleetCodec, ShapeAssembler, decode_state, decode_structure
from usv_common.mavlink.tlog import TlogWriter, read_tlog
from usv_common.messages import MissionState, ShapeAnnouncement, StructureBroadcast, VesselState
from usv_common.virtual_structure import Shape, StructureFrame

FRAME = StructureFrame(10.0, -3.0, 1.0, 0.5, 0.01, 0.0, 0.3, 0.02, 0.0, 0.7, 0.02)


def roundtrip(src: FleetCodec, dst: FleetCodec, msg):
    out = dst.parse(src.pack(msg))
    assert len(out) == 1
    return out[0]


@pytest.fixture(scope="module")
def codecs():
    return FleetCodec(GS_SYSID, 190), FleetCodec(1, 191)


def test_private_ids_and_generated_outside_site_packages():
    mod = dialect.load()
    assert 40100 <= mod.MAVLINK_MSG_ID_USV_STRUCTURE < 40200
    assert "site-packages" not in str(dialect.generated_path())


def test_structure_roundtrip(codecs):
    gs, v = codecs
    bc = StructureBroadcast(12.5, MissionState.RUNNING, 3, FRAME)
    got = decode_structure(roundtrip(gs, v, gs.structure(bc)))
    assert got.mission == MissionState.RUNNING and got.shape_version == 3
    np.testing.assert_allclose([got.frame.x_m, got.frame.heading_rad, got.frame.scale], [10.0, 0.3, 0.7], rtol=1e-6)
    assert got.time_s == pytest.approx(12.5)


def test_structure_size_does_not_depend_on_the_fleet(codecs):
    gs, _ = codecs
    assert len(gs.pack(gs.structure(StructureBroadcast(1.0, MissionState.RUNNING, 1, FRAME)))) <= 80


@pytest.mark.parametrize("field, value", [("x", math.nan), ("vx", math.inf), ("scale", 0.0), ("scale", -1.0),
                                          ("x", 1e30), ("mission", 9), ("heading_rate", 1e9)])
def test_structure_rejects_bad_fields(codecs, field, value):
    gs, v = codecs
    m = roundtrip(gs, v, gs.structure(StructureBroadcast(1.0, MissionState.RUNNING, 1, FRAME)))
    setattr(m, field, value)
    assert decode_structure(m) is None


def test_shape_chunks_reassemble_in_any_order(codecs):
    gs, v = codecs
    ann = ShapeAnnouncement(4, Shape("grid", tuple((float(i), -2.0 * i) for i in range(30))),
                            tuple(reversed(range(30))))
    msgs = [roundtrip(gs, v, m) for m in gs.shape(ann)]
    assert len(msgs) == 3
    asm = ShapeAssembler()
    assert asm.add(msgs[2]) is None and asm.add(msgs[0]) is None
    assert asm.add(msgs[1]) == ann


def test_shape_with_a_bad_assignment_is_refused(codecs):
    gs, v = codecs
    ann = ShapeAnnouncement(1, Shape("t", ((5.0, 0.0), (0.0, 5.0))), (0, 1))
    m = roundtrip(gs, v, gs.shape(ann)[0])
    m.assignment = [0, 0] + [0] * 10   # two vessels in one slot
    asm = ShapeAssembler()
    assert asm.add(m) is None and asm.rejected == 1


def test_state_roundtrip_keeps_nan_for_no_fix(codecs):
    gs, v = codecs
    vs = VesselState(2.0, 0, -1, math.nan, math.nan, 0.0, 0.0, math.nan, math.nan, math.nan, 0.0, 2, 0)
    got = decode_state(roundtrip(v, gs, v.state(vs)))
    assert got is not None and got.slot == -1 and math.isnan(got.hull_x_m)


def test_inbox_accepts_the_ground_station_only_and_counts_rejections(codecs):
    gs, v = codecs
    box = FleetInbox(0, v)
    impostor = FleetCodec(7, 190)
    bc = StructureBroadcast(1.0, MissionState.RUNNING, 0, FRAME)
    box.handle(roundtrip(impostor, v, impostor.structure(bc)), 0.0)
    assert box.broadcast is None and sum(box.rejected.values()) == 1
    box.handle(roundtrip(gs, v, gs.structure(bc)), 0.0)
    assert box.broadcast is not None
    # a replayed (older) broadcast is dropped
    box.handle(roundtrip(gs, v, gs.structure(StructureBroadcast(0.5, MissionState.HOLD, 0, FRAME))), 0.1)
    assert box.broadcast.mission == MissionState.RUNNING


def test_inbox_acks_a_complete_shape_once_the_origin_is_known(codecs):
    gs, v = codecs
    box = FleetInbox(1, v)
    ann = ShapeAnnouncement(2, Shape("t", ((5.0, 0.0), (0.0, 5.0), (0.0, -5.0))), (2, 0, 1))
    box.handle(roundtrip(gs, v, gs.origin(-35.0, 149.0, 10.0)), 0.0)
    for m in gs.shape(ann):
        box.handle(roundtrip(gs, v, m), 0.0)
    assert box.formations[2].slot_of(1) == 0
    acks = [m for p in box.outbox for m in gs.parse(p)]
    assert [(a.get_type(), a.version, a.vessel) for a in acks] == [("USV_SHAPE_ACK", 2, 1)]


def test_inbox_survives_random_garbage(codecs):
    gs, v = codecs
    box = FleetInbox(0, v)
    rng = np.random.default_rng(0)
    for _ in range(2000):
        for m in v.parse(bytes(rng.integers(0, 256, rng.integers(1, 300), dtype=np.uint8))):
            if m.get_type() != "BAD_DATA":
                box.handle(m, 0.0)


def test_tlog_reads_back_and_mavlogdump_decodes_it(tmp_path, codecs):
    gs, v = codecs
    path = tmp_path / "x.tlog"
    w = TlogWriter(path)
    w.write(gs.pack(gs.structure(StructureBroadcast(1.0, MissionState.RUNNING, 0, FRAME))), 1.7e9)
    w.write(v.pack(v.state(VesselState(1.0, 0, 0, 1, 2, 0, 0, 1, 2, 0, 0, 0, 0))), 1.7e9 + 0.1)
    w.close()
    kinds = [m.get_type() for _, m in read_tlog(path)]
    assert kinds == ["USV_STRUCTURE", "USV_STATE"]
    out = subprocess.run([sys.executable, "-m", "usv_cli.main", "tlogdump", str(path)], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "USV_STRUCTURE" in out.stdout and "USV_STATE" in out.stdout and "UNKNOWN" not in out.stdout
