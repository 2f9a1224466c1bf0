"""The operator's authority over each vehicle: takeover, never reverted, hand-back."""
from types import SimpleNamespace as NS

import pytest

from onboard.modes import (MODE_GUIDED, MODE_HOLD, MODE_LOITER, MODE_MANUAL, Authority, authority_step,
                           operator_request, release, request)

ENGAGED = Authority(engaged=True, last_mode=MODE_GUIDED, last_armed=True, requested_mode=MODE_GUIDED)


def test_engages_only_on_a_mode_it_asked_for():
    a = Authority(last_mode=MODE_HOLD)
    a, ev = authority_step(a, MODE_MANUAL, False)          # the operator plays before the mission: not ours yet
    assert not a.engaged and not a.override and ev is None
    a = request(a, MODE_GUIDED)
    a, ev = authority_step(a, MODE_MANUAL, False)          # not yet switched
    assert not a.engaged and ev is None
    a, ev = authority_step(a, MODE_GUIDED, False)
    assert a.engaged and not a.override and ev is None


@pytest.mark.parametrize("mode, armed, asked, why", [
    (MODE_HOLD, True, None, "HOLD from a GCS or RC"),
    (MODE_MANUAL, True, None, "MANUAL from the RC switch"),
    (MODE_LOITER, True, None, "LOITER it did not ask for"),
    (MODE_GUIDED, False, None, "disarmed by someone else"),
    (MODE_GUIDED, True, "manual control (MANUAL_CONTROL) from a GCS", "manual control seen on the relay"),
])
def test_takeover(mode, armed, asked, why):
    a, ev = authority_step(ENGAGED, mode, armed, asked)
    assert a.override and ev is not None and ev.startswith("takeover"), why


def test_own_failsafe_is_not_a_takeover():
    a = request(ENGAGED, MODE_LOITER)
    a, ev = authority_step(a, MODE_LOITER, True)
    assert not a.override and ev is None


def test_override_sticks_until_guided_again():
    a, _ = authority_step(ENGAGED, MODE_HOLD, True)
    for mode in (MODE_HOLD, MODE_MANUAL, MODE_LOITER, MODE_HOLD):
        a, ev = authority_step(a, mode, True)
        assert a.override and (ev is None or not ev.startswith("handed"))
    a, ev = authority_step(a, MODE_GUIDED, True)
    assert not a.override and ev is not None and ev.startswith("handed back")
    # handed back: engaged again only once it has asked for a mode and seen it
    assert not a.engaged


def test_handback_asked_from_a_gcs_after_a_disarm():
    a, _ = authority_step(ENGAGED, MODE_GUIDED, False)          # disarmed: the mode never changed
    assert a.override
    a, ev = authority_step(a, MODE_GUIDED, False, handback_asked=True)
    assert not a.override and ev.startswith("handed back")


def test_release_by_the_ground_station():
    a, _ = authority_step(ENGAGED, MODE_HOLD, True)
    assert not release(a).override


def _cmd(command, p1=0.0, p2=0.0):
    return NS(get_type=lambda: "COMMAND_LONG", command=command, param1=p1, param2=p2)


@pytest.mark.parametrize("msg, takeover", [
    (_cmd(176, 1.0, float(MODE_HOLD)), True),
    (_cmd(176, 1.0, float(MODE_GUIDED)), False),
    (_cmd(176, 1.0, float("nan")), True),
    (_cmd(400, 0.0), True),                 # disarm
    (_cmd(400, 1.0), False),                # arm
    (_cmd(511, 33.0, 1e5), False),          # a stream rate: not the operator's authority
    (NS(get_type=lambda: "SET_MODE", custom_mode=MODE_MANUAL), True),
    (NS(get_type=lambda: "SET_MODE", custom_mode=MODE_GUIDED), False),
    (NS(get_type=lambda: "MANUAL_CONTROL"), True),
    (NS(get_type=lambda: "RC_CHANNELS_OVERRIDE"), True),
    (NS(get_type=lambda: "PARAM_SET"), False),
])
def test_operator_request(msg, takeover):
    assert (operator_request(msg) is not None) == takeover
