"""The fleet dialect and codec: round trips, validation, chunking, the inbox's handlers, tlogs."""
import math

import numpy as np
import pytest

from onboard.inbox import GCS_TO_VEHICLE, GS_SYSID, FleetInbox
from usv_common.mavlink import dialect
from usv_common.mavlink.codec import FleetCodec, ShapeAssembler, decode_state, decode_structure
from usv_common.messages import MissionState, ShapeAnnouncement, StructureBroadcast, VesselState
from usv_common.virtual_structure import Shape, StructureFrame

FRAME = StructureFrame(10.0, -3.0, 1.0, 0.5, 0.01, 0.0, 0.3, 0.02, 0.0, 0.7, 0.02)


def roundtrip(src: FleetCodec, dst: FleetCodec, msg):
    out = dst.parse(src.pack(msg))
    assert len(out) == 1
    return out[0]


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


# what the inbox acts on (HEARTBEAT and USV_SHAPE_ACK it takes and ignores), and types it does not know
INBOX_KINDS = ("USV_STRUCTURE", "USV_SHAPE", "GPS_GLOBAL_ORIGIN", "USV_STATE", "USV_COMMAND") + GCS_TO_VEHICLE
UNKNOWN_KINDS = ("SYS_STATUS", "GLOBAL_POSITION_INT", "MISSION_ITEM_INT")


def garbage_frame(mod, rng, kind: str, src: int) -> bytes:
    """A well-framed MAVLink 2 packet (length and CRC right) of a kind, with random payload bytes."""
    cls = mod.mavlink_map[getattr(mod, f"MAVLINK_MSG_ID_{kind}")]
    payload = bytes(rng.integers(0, 256, cls.unpacker.size, dtype=np.uint8))
    msgid = cls.id
    header = bytes([253, len(payload), 0, 0, int(rng.integers(0, 256)), src, int(rng.integers(0, 256)),
                    msgid & 0xFF, (msgid >> 8) & 0xFF, msgid >> 16])
    crc = mod.x25crc(header[1:] + payload)
    crc.accumulate(bytes([cls.crc_extra]))
    return header + payload + crc.crc.to_bytes(2, "little")


def test_inbox_accepts_no_garbage_and_counts_every_rejection(codecs):
    """Random bytes, and well-framed packets of every kind the inbox handles with random fields, none from
    the ground station: nothing is taken, each message is counted once as rejected or unknown, and no
    handler raised (FleetInbox.handle contains an exception and counts it as a "handler error")."""
    gs, v = codecs
    box = FleetInbox(0, v)
    rng = np.random.default_rng(0)
    fed = 0
    kinds = INBOX_KINDS + UNKNOWN_KINDS
    for k in range(4000):
        if k % 2:
            data = bytes(rng.integers(0, 256, rng.integers(1, 300), dtype=np.uint8))
        else:
            data = garbage_frame(v.mod, rng, kinds[k // 2 % len(kinds)], int(rng.integers(1, GS_SYSID)))
        for m in v.parse(data):
            if m.get_type() == "BAD_DATA":
                continue
            if m.get_type() == "USV_STATE" and m.get_srcSystem() == m.vessel + 1:
                continue   # a state from the vessel it names is not garbage: its fields decide
            box.handle(m, 0.0)
            fed += 1
    counted = sum(box.rejected.values()) + sum(box.unknown.values())
    assert fed > 1000, f"only {fed} messages reached the inbox: the test tests little"
    assert {k.split(":")[0] for k in box.rejected} >= {"USV_STRUCTURE", "USV_SHAPE", "USV_STATE", "COMMAND_LONG"}
    assert not [k for k in box.rejected if "handler error" in k], box.rejected
    assert counted == fed, (fed, box.rejected, box.unknown)
    assert set(UNKNOWN_KINDS) <= set(box.unknown)   # and the unknown ids random bytes made
    assert box.broadcast is None and box.origin is None and not box.neighbours and not box.formations
    assert box.outbox == [] and box.to_vehicle == [] and not box.release_requested


