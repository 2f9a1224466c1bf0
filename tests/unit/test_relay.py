"""The onboard relay's decisions (onboard/relay.py) and the framing of every sender (sequence numbers)."""
import pytest

from onboard.relay import MSG_ATTITUDE, MSG_GLOBAL_POSITION_INT, addressed_here, guard_rate_request, slow_feeds
from usv_common.mavlink import dialect
from usv_common.mavlink.codec import FleetCodec, pack_with_seq

MOD = dialect.load()
KEPT = {MSG_GLOBAL_POSITION_INT: 20.0, MSG_ATTITUDE: 20.0}


def parsed(msg, sysid=255, compid=190, seq=7):
    mav = MOD.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    return MOD.MAVLink(None).parse_buffer(pack_with_seq(msg, mav, seq))[0]


@pytest.mark.parametrize("stream, rate, start, restore", [
    (0, 4, 1, (33, 30)),       # MAVProxy on connect: every stream at 4 Hz
    (0, 50, 1, ()),            # faster than the loop needs: nothing to restore
    (6, 4, 1, (33,)),          # MAV_DATA_STREAM_POSITION holds GLOBAL_POSITION_INT
    (10, 2, 1, (30,)),         # EXTRA1 holds ATTITUDE
    (10, 50, 0, (30,)),        # stop
    (2, 1, 1, ()),             # EXTENDED_STATUS: nothing of ours
    (0, 0, 1, (33, 30)),       # rate 0 stops
])
def test_request_data_stream_is_relayed_then_the_loops_feeds_restored(stream, rate, start, restore):
    req = parsed(MOD.MAVLink_request_data_stream_message(2, 1, stream, rate, start))
    g = guard_rate_request(req, KEPT, MOD)
    assert g.forward is req and set(g.restore) == set(restore) and not g.changed


@pytest.mark.parametrize("msg_id, interval_us, sent_us, changed", [
    (33, 250_000, 50_000, True),     # 4 Hz asked: the loop's 20 Hz kept
    (33, -1, 50_000, True),          # off
    (30, 0, 50_000, True),           # default rate (1 Hz on ArduPilot)
    (33, 20_000, 20_000, False),     # 50 Hz: faster is fine
    (33, 50_000, 50_000, False),     # the same
    (24, 1_000_000, 1_000_000, False),   # GPS_RAW_INT: not the loop's
])
@pytest.mark.parametrize("kind", ["COMMAND_LONG", "COMMAND_INT"])
def test_set_message_interval_never_slows_the_loops_feeds(kind, msg_id, interval_us, sent_us, changed):
    if kind == "COMMAND_LONG":
        m = MOD.MAVLink_command_long_message(2, 1, 511, 0, msg_id, interval_us, 0, 0, 0, 0, 0)
    else:
        m = MOD.MAVLink_command_int_message(2, 1, 0, 511, 0, 0, msg_id, interval_us, 0, 0, 0, 0, 0)
    req = parsed(m)
    g = guard_rate_request(req, KEPT, MOD)
    assert g.changed is changed and g.restore == ()
    assert g.forward.param2 == pytest.approx(sent_us)
    # what reaches the autopilot is still the GCS's: its ids and its sequence number
    assert (g.forward.get_srcSystem(), g.forward.get_srcComponent(), g.forward.get_seq()) == (255, 190, 7)
    assert g.forward.get_type() == kind and g.forward.target_system == 2


@pytest.mark.parametrize("target, expect", [((2, 191), True), ((2, 0), True), ((255, 190), False), ((0, 0), False),
                                            ((2, 1), False)])
def test_answers_to_the_companion_stay_on_board(target, expect):
    ack = MOD.MAVLink_command_ack_message(176, 0, 0, 0, *target)
    assert addressed_here(ack, 2, 191) is expect
    assert addressed_here(MOD.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0), 2, 191) is False


@pytest.mark.parametrize("then, now, dt, slow", [
    ({33: 0, 30: 0}, {33: 20, 30: 20}, 1.0, {}),
    ({33: 0, 30: 0}, {33: 4, 30: 20}, 1.0, {33: 4.0}),         # 4 Hz of 20: slow
    ({33: 0, 30: 0}, {33: 0, 30: 4}, 1.0, {30: 4.0}),          # nothing at all is stale, not slow
    ({33: 10, 30: 10}, {33: 25, 30: 25}, 1.0, {}),             # 15 Hz: within the 75 % allowed
    ({}, {33: 4}, 0.0, {}),                                    # no window yet
])
def test_a_feed_that_arrives_too_slowly_is_found(then, now, dt, slow):
    assert slow_feeds((33, 30), then, now, dt, 20.0) == slow


def test_every_codec_numbers_its_packets():
    c = FleetCodec(3, 191)
    parser = MOD.MAVLink(None)
    seqs = [parser.parse_buffer(c.pack(c.shape_ack(1, 2)))[0].get_seq() for _ in range(300)]
    assert seqs[:3] == [0, 1, 2] and seqs[256] == 0 and all((b - a) % 256 == 1 for a, b in zip(seqs, seqs[1:]))
