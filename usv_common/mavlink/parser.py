"""The one place that writes pymavlink's private parser fields.

pymavlink's ``MAVLink`` object keeps a partial packet between ``parse_buffer`` calls (``buf``,
``buf_index``, ``expected_length``) and has no public way to drop it.  A datagram holds whole
packets, so a truncated one must not swallow the start of the next datagram; a TCP peer that went
away, a parser exception or a tlog record boundary likewise leaves bytes that belong to nothing.
:func:`reset_parser` puts the parser back in the state ``MAVLink.__init__`` leaves it in (checked
against the installed pymavlink by a unit test), for any generated dialect.
"""
from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import common as _mav

# A mavgen dialect starts waiting for a MAVLink 1 header plus its checksum (the same in every dialect).
_IDLE_EXPECTED_LENGTH = _mav.HEADER_LEN_V1 + 2


def reset_parser(mav: Any) -> None:
    """Drop whatever partial packet ``mav`` (a pymavlink MAVLink object) holds; the next byte starts a packet."""
    mav.buf = bytearray()
    mav.buf_index = 0
    mav.expected_length = _IDLE_EXPECTED_LENGTH
    mav.have_prefix_error = False
