"""The onboard process's drive decision (onboard/modes.py drive_decision): which mode to ask for, when to arm,
and whether a speed and turn-rate command goes out, as a table of what the mission and the vehicle say."""
from __future__ import annotations

import pytest

from onboard.modes import MODE_GUIDED, MODE_HOLD, MODE_LOITER, MODE_MANUAL, Drive, drive_decision
from usv_common.messages import MissionState

R, I, H, A, D = MissionState.RUNNING, MissionState.IDLE, MissionState.HOLD, MissionState.ABORTED, MissionState.DONE
G, L = MODE_GUIDED, MODE_LOITER

# mission, aborted, fence, override, known, vehicle mode, armed, retry due, active -> the decision (failsafe LOITER)
TABLE = [
    # not started: leave the vehicle alone, send nothing
    (I, False, False, False, True, MODE_MANUAL, False, True, False, Drive(None)),
    # running: ask for GUIDED, then arm, then command
    (R, False, False, False, True, MODE_MANUAL, False, True, True, Drive(G, set_mode=True)),
    (R, False, False, False, True, G, False, True, True, Drive(G, arm=True)),
    (R, False, False, False, True, G, True, True, True, Drive(G, send=True, zero=False)),
    # GUIDED and armed but the node is not active: zeros go out
    (R, False, False, False, True, G, True, True, False, Drive(G, send=True, zero=True)),
    # the retry is not due: nothing asked again
    (R, False, False, False, True, MODE_MANUAL, False, False, True, Drive(G)),
    (R, False, False, False, True, G, False, False, True, Drive(G)),
    # the vehicle not heard yet: nothing asked, nothing sent
    (R, False, False, False, False, None, False, True, True, Drive(G)),
    (R, False, False, False, False, G, True, True, True, Drive(G)),
    # every stop is the failsafe mode; a GUIDED, armed vehicle gets zeros until it leaves GUIDED
    (H, False, False, False, True, G, True, True, True, Drive(L, set_mode=True, send=True, zero=True)),
    (D, False, False, False, True, L, True, True, True, Drive(L)),
    (R, False, True, False, True, G, True, True, True, Drive(L, set_mode=True, send=True, zero=True)),   # fence
    # an abort latches: still the failsafe mode after the broadcast says RUNNING again
    (A, False, False, False, True, G, True, True, True, Drive(L, set_mode=True, send=True, zero=True, aborted=True)),
    (R, True, False, False, True, L, True, True, True, Drive(L, aborted=True)),
    # a stale broadcast: stop a vehicle we were moving, leave any other alone
    (None, False, False, False, True, G, True, True, True, Drive(L, set_mode=True, send=True, zero=True)),
    (None, False, False, False, True, MODE_MANUAL, True, True, True, Drive(None)),
    # the operator has it: nothing asked, nothing sent, whatever the mission says; the abort still latches
    (R, False, False, True, True, G, True, True, True, Drive(None, send=False)),
    (A, False, False, True, True, MODE_MANUAL, True, True, True, Drive(None, aborted=True)),
]


@pytest.mark.parametrize("mission, aborted, fence, override, known, mode, armed, due, active, want", TABLE)
def test_drive_decision(mission: MissionState | None, aborted: bool, fence: bool, override: bool, known: bool,
                        mode: int | None, armed: bool, due: bool, active: bool, want: Drive) -> None:
    assert drive_decision(mission, aborted, fence, override, known, mode, armed, due, active, MODE_LOITER) == want


def test_the_failsafe_mode_is_the_configured_one() -> None:
    d = drive_decision(H, False, False, False, True, G, True, True, True, MODE_HOLD)
    assert d == Drive(MODE_HOLD, set_mode=True, send=True, zero=True)


def test_never_asks_for_mode_and_arm_in_one_tick() -> None:
    for row in TABLE:
        d = drive_decision(*row[:9], MODE_LOITER)
        assert not (d.set_mode and d.arm), row
