"""The navigator (route + DWA + guards) driving a unicycle reference point in lockstep."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from collections.abc import Callable

import numpy as np
import pytest

from planner.dwa import DwaParams, DwaState
from planner.navigator import NavOutput, nav_init, nav_step

# The paper's 4.6 formation as one vessel: slots 5 m out, hull 0.5 m, margin 0.5 m; a vessel's top speed 2 m/s.
BODY_M = 5.0 + 0.5 + 0.5
RIM_M = 5.0
RIM_SPEED_M_S = 2.0

ObstacleFn = Callable[[float], np.ndarray]


@dataclass
class Drive:
    """What a lockstep run of the navigator produced."""

    t_s: float = 0.0
    status: str = ""
    reason: str = ""
    xy: list[tuple[float, float]] = field(default_factory=list)
    yaw: list[float] = field(default_factory=list)
    statuses: list[str] = field(default_factory=list)
    min_clearance_m: float = math.inf
    path_m: float = 0.0
    reversals: int = 0
    last: NavOutput | None = None


def drive(start: DwaState, goal: tuple[float, float], obstacles: ObstacleFn, params: DwaParams,
          time_limit_s: float, body_m: float = BODY_M, rim_m: float = RIM_M,
          frozen: bool = False) -> Drive:
    """Eq. (15) at the planning period with the navigator's commands (or not moving when frozen)."""
    dt = params.plan_period_s
    st = start
    nav = nav_init(st, goal, obstacles(0.0), body_m, params)
    out = Drive()
    for k in range(int(round(time_limit_s / dt)) + 1):
        t = k * dt
        nav, cmd = nav_step(nav, st, goal, obstacles(t), body_m, rim_m, RIM_SPEED_M_S, params, t)
        out.t_s, out.status, out.reason, out.last = t, cmd.status, cmd.reason, cmd
        out.statuses.append(cmd.status)
        if cmd.status in ("reached", "unreachable"):
            break
        v, w = (0.0, 0.0) if frozen else (cmd.speed_m_s, cmd.yaw_rate_rad_s)
        st = DwaState(st.x_m + v * dt * math.cos(st.yaw_rad), st.y_m + v * dt * math.sin(st.yaw_rad),
                      st.yaw_rad + w * dt, v, w)
        out.path_m += v * dt
        out.xy.append((st.x_m, st.y_m))
        out.yaw.append(st.yaw_rad)
        o = obstacles(t + dt)
        if len(o):
            c = np.hypot(o[:, 0] - st.x_m, o[:, 1] - st.y_m) - o[:, 2] - body_m
            out.min_clearance_m = min(out.min_clearance_m, float(c.min()))
    out.reversals = nav.reversals
    return out


def u_trap() -> np.ndarray:
    """A U of 2 m circles whose bottom (x = 40) faces the goal at (70, 0); it opens toward the start."""
    rows = [(40.0, float(y)) for y in np.arange(-15.0, 15.1, 3.0)]
    for x in np.arange(22.0, 40.0, 3.0):
        rows += [(float(x), -15.0), (float(x), 15.0)]
    return np.array([[x, y, 2.0, 0.0, 0.0] for x, y in rows])


def static(obs: np.ndarray) -> ObstacleFn:
    return lambda t: obs


def test_paper_4_6_reaches_the_goal_braked_without_circling_and_keeps_the_margin(record_property) -> None:
    p = DwaParams()
    run = drive(DwaState(0.0, 0.0, math.pi / 4, 0.0, 0.0), (50.0, 50.0),
                static(np.array([[20.0, 20.0, 4.0, 0.0, 0.0]])), p, 150.0)
    record_property("time_to_goal_s", round(run.t_s, 1))
    record_property("min_body_clearance_m", round(run.min_clearance_m, 2))
    record_property("path_length_m", round(run.path_m, 1))
    assert run.status == "reached"
    x, y = run.xy[-1]
    assert math.hypot(50.0 - x, 50.0 - y) <= 1.0
    assert run.t_s <= 150.0
    assert run.min_clearance_m >= 1.0
    # No circling: the heading never strays a half turn, the path is the detour, not loops.
    assert max(run.yaw) - min(run.yaw) < math.pi / 2
    assert run.path_m < 1.1 * math.hypot(50.0, 50.0)
    assert run.reversals <= 2
    # Stopped there: zero command and sticky.
    assert run.last is not None and (run.last.speed_m_s, run.last.yaw_rate_rad_s) == (0.0, 0.0)


def test_same_inputs_give_the_same_run() -> None:
    p = DwaParams()
    args = (DwaState(0.0, 0.0, math.pi / 4, 0.0, 0.0), (50.0, 50.0),
            static(np.array([[20.0, 20.0, 4.0, 0.0, 0.0]])), p, 30.0)
    assert drive(*args).xy == drive(*args).xy


def test_u_trap_in_the_straight_path_is_escaped_via_the_route() -> None:
    p = DwaParams()
    run = drive(DwaState(0.0, 0.0, 0.0, 0.0, 0.0), (70.0, 0.0), static(u_trap()), p, 200.0)
    assert run.status == "reached"
    assert run.min_clearance_m >= 1.0
    assert "stuck" not in run.statuses
    # It never went into the cup (x beyond its mouth at 22 m while between the arms).
    assert not any(22.0 < x < 40.0 and abs(y) < 15.0 for x, y in run.xy)


@pytest.mark.parametrize("side", [1.0, -1.0])
@pytest.mark.parametrize("lead_m", [25.0, 20.0, 15.0])
def test_crossing_vessel_is_avoided(side: float, lead_m: float) -> None:
    p = DwaParams()

    def boat(t: float) -> np.ndarray:   # crosses the path at x = 25 m at 1 m/s
        return np.array([[25.0, side * (-lead_m + t), 1.5, 0.0, side * 1.0]])

    run = drive(DwaState(0.0, 0.0, 0.0, 0.0, 0.0), (60.0, 0.0), boat, p, 150.0)
    assert run.status == "reached"
    assert run.min_clearance_m >= 1.0
    assert run.t_s < 100.0


def test_goal_inside_an_obstacle_is_reported_at_once() -> None:
    run = drive(DwaState(0.0, 0.0, 0.0, 0.0, 0.0), (20.0, 20.0), static(np.array([[20.0, 20.0, 4.0, 0.0, 0.0]])),
                DwaParams(), 60.0)
    assert run.status == "unreachable" and run.t_s == 0.0
    assert "inside obstacle" in run.reason
    assert run.last is not None and run.last.speed_m_s == 0.0


def test_enclosed_goal_is_reported_at_once() -> None:
    ring = np.array([[50 + 14 * math.cos(a), 50 + 14 * math.sin(a), 2.5, 0.0, 0.0]
                     for a in np.linspace(0.0, 2 * math.pi, 16, endpoint=False)])
    run = drive(DwaState(0.0, 0.0, 0.0, 0.0, 0.0), (50.0, 50.0), static(ring), DwaParams(), 60.0, body_m=2.0,
                rim_m=1.0)
    assert run.status == "unreachable" and run.t_s == 0.0 and "enclosed" in run.reason


def test_no_progress_is_stuck_then_unreachable_within_60_s() -> None:
    # The reference does not move (a jammed vessel): stuck, re-planned, then given up.
    run = drive(DwaState(0.0, 0.0, 0.0, 0.0, 0.0), (50.0, 0.0), static(np.zeros((0, 5))), DwaParams(), 60.0,
                frozen=True)
    assert run.status == "unreachable"
    assert run.t_s <= 60.0
    assert run.statuses.count("stuck") == DwaParams().max_replans
    assert "no progress" in run.reason


def test_a_new_goal_restarts_the_navigator() -> None:
    p = DwaParams()
    st = DwaState(0.0, 0.0, 0.0, 0.0, 0.0)
    nav = nav_init(st, (20.0, 20.0), np.array([[20.0, 20.0, 4.0, 0.0, 0.0]]), BODY_M, p)
    assert nav.status == "unreachable"
    nav, out = nav_step(nav, st, (40.0, 0.0), np.array([[20.0, 20.0, 4.0, 0.0, 0.0]]), BODY_M, RIM_M,
                        RIM_SPEED_M_S, p, 0.0)
    assert out.status == "moving" and out.subgoal_xy == (40.0, 0.0) and out.speed_m_s > 0.0
