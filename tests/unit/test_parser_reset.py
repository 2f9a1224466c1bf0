"""usv_common.mavlink.parser.reset_parser: the parser as new, and a truncated packet no longer
swallows the next one."""
from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as apm

from usv_common.mavlink.parser import reset_parser

PARSER_FIELDS = ("buf", "buf_index", "expected_length", "have_prefix_error")


def _heartbeat(mav: apm.MAVLink) -> bytes:
    return bytes(apm.MAVLink_heartbeat_message(apm.MAV_TYPE_SURFACE_BOAT, apm.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                               0, 0, apm.MAV_STATE_ACTIVE, 3).pack(mav))


def test_a_reset_parser_is_in_the_state_of_a_new_one() -> None:
    mav = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.robust_parsing = True
    packet = _heartbeat(mav)
    assert mav.parse_buffer(packet[:7]) is None         # half a packet held back
    assert mav.buf_len() == 7
    reset_parser(mav)
    fresh = apm.MAVLink(None)
    assert {f: getattr(mav, f) for f in PARSER_FIELDS} == {f: getattr(fresh, f) for f in PARSER_FIELDS}


def test_without_the_reset_a_truncated_packet_swallows_the_next() -> None:
    tx = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    whole = _heartbeat(tx)
    for reset in (False, True):
        rx = apm.MAVLink(None)
        rx.robust_parsing = True
        rx.parse_buffer(whole[:-3])                      # a datagram cut short
        if reset:
            reset_parser(rx)
        got = [m.get_type() for m in rx.parse_buffer(whole) or []]
        assert (got == ["HEARTBEAT"]) is reset, got
