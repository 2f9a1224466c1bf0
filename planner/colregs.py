"""The rules of the road for the formation's reference point (COLREGs rules 8 and 13-17), as pure functions.

Frame: x north, y east (m); courses and bearings clockwise from north
(rad), so starboard is +: a relative bearing in (0, pi) is on our starboard
side, an alteration of +delta is a turn to starboard.

The formation is one vessel of radius body_radius_m (as for the DWA).  An
encounter with a moving obstacle (speed above static_speed_m_s) exists when
our intended run (the straight line to the route's subgoal at the DWA's top
speed) and the other's constant velocity bring the two within keep_m (its
radius + body + inflation + pass margin) within lookahead_s.  It is
classified once, when first seen, and kept until it is over:

- overtaking (rule 13): we come up on it from more than 22.5 deg abaft its
  beam (its relative bearing of us beyond 112.5 deg): keep clear, either side;
- head-on (rule 14): it is within head_on_bearing_deg of our bow on a
  course within head_on_course_deg of our reciprocal: alter to starboard,
  pass port to port;
- crossing, give-way (rules 15-16): it is on our starboard side: alter to
  starboard and pass astern of it;
- stand-on (rule 17): crossing from our port side, or overtaking us: keep
  course and speed; when the time to the closest approach falls below
  stand_on_act_s and it has not acted (the approach is still too close),
  act, and not to port: keep the course and slow to stand_on_speed_m_s when
  that lets it pass by keep_m (a formation turns too slowly for a late
  starboard turn not to run alongside a crossing vessel), else alter to
  starboard (one closing on us, one overtaking us).

At rest on its goal, the formation steps aside (rule 17(b)) for a vessel
that would run into it (aside_point), holds that point until it has gone
by (still_coming), then returns.

An action (rule 8: early, large enough to be readily apparent, not a
succession of small alterations) is one course alteration of at least
min_alteration_deg, the smallest in steps of alteration_step_deg that gives
a closest approach of keep_m (and, giving way, passes astern), chosen once
and held until resuming the straight run to the subgoal is clear (the other
is past, or the run passes it by keep_m, astern when giving way).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from usv_common.geometry import wrap_pi
from usv_common.params import param

HEAD_ON = "head_on"
GIVE_WAY = "crossing_give_way"
STAND_ON = "crossing_stand_on"
OVERTAKING = "overtaking"
OVERTAKEN = "overtaken"         # the other overtakes us: we stand on (rules 13, 17)
SITUATIONS = (HEAD_ON, GIVE_WAY, STAND_ON, OVERTAKING, OVERTAKEN)
# Rule 13: more than 22.5 deg abaft the beam.
ABAFT_BEAM_RAD = math.radians(112.5)
_AHEAD_M = 200.0                # an altered course is steered at a point this far along it


@dataclass(frozen=True)
class ColregsParams:
    """The rules of the road for moving vessels (navigator)."""

    enabled: bool = param(True, "-", None, None, "classify encounters with moving vessels and act by COLREGs 8, "
                                                 "13-17 (false: the navigator's plain give-way astern)")
    lookahead_s: float = param(60.0, "s", 1.0, 600.0, "an encounter exists when the closest approach is too close "
                                                      "within this")
    pass_margin_m: float = param(1.5, "m", 0.0, 50.0, "closest approach sought beyond obstacle radius + body + "
                                                      "inflation")
    head_on_bearing_deg: float = param(22.5, "deg", 0.0, 90.0, "head-on: the other within this of our bow ...")
    head_on_course_deg: float = param(15.0, "deg", 0.0, 90.0, "... on a course within this of our reciprocal")
    min_alteration_deg: float = param(30.0, "deg", 0.0, 90.0, "smallest course alteration (rule 8: readily "
                                                              "apparent)")
    max_alteration_deg: float = param(90.0, "deg", 10.0, 180.0, "largest course alteration tried")
    alteration_step_deg: float = param(5.0, "deg", 1.0, 45.0, "alterations are tried in steps of this")
    stand_on_act_s: float = param(20.0, "s", 0.0, 300.0, "stand-on: act when the closest approach is this near in "
                                                         "time and still too close")
    turn_penalty: float = param(1.0, "-", 0.0, 10.0, "DWA score penalty of a turn against the alteration while "
                                                     "one is held")
    turn_rate_rad_s: float = param(0.15, "rad/s", 0.01, 3.0, "while turning onto an altered course, the DWA's top "
                                                             "speed leaves the outermost slot room for this turn "
                                                             "rate (rule 8: readily apparent)")
    stand_on_speed_m_s: float = param(0.3, "m/s", 0.0, 5.0, "stand-on acting on a crossing vessel: keep the "
                                                          "course, slow to this (rule 17: not to port) until "
                                                          "the run is clear")
    on_course_deg: float = param(5.0, "deg", 0.5, 45.0, "within this of the altered course, the top speed is "
                                                        "restored")


@dataclass(frozen=True)
class Encounter:
    """One encounter as the navigator keeps it: which obstacle, the situation, the action held (if any)."""

    obstacle: int
    situation: str
    t_first_s: float
    course_rad: float | None = None      # the altered course held, None while not acting
    t_act_s: float | None = None
    done: bool = False                   # resumed the course; kept (not classified again) until it is past
    slow: bool = False                   # the action is a speed reduction on the course (stand-on)


@dataclass(frozen=True)
class Approach:
    """Closest point of approach of two constant velocities: time (s, may be < 0) and distance (m)."""

    t_s: float
    d_m: float
    rel_x_m: float          # the other relative to us at the closest approach (north, east)
    rel_y_m: float


def cpa(own_xy: tuple[float, float], own_v: tuple[float, float], other_xy: tuple[float, float],
        other_v: tuple[float, float]) -> Approach:
    """Closest approach of the other to us, both at constant velocity (t_s clipped at 0 when opening)."""
    rx, ry = other_xy[0] - own_xy[0], other_xy[1] - own_xy[1]
    vx, vy = other_v[0] - own_v[0], other_v[1] - own_v[1]
    vv = vx * vx + vy * vy
    t = -(rx * vx + ry * vy) / vv if vv > 1e-12 else 0.0
    t = max(0.0, t)
    ex, ey = rx + vx * t, ry + vy * t
    return Approach(t, math.hypot(ex, ey), ex, ey)


def relative_bearing(own_xy: tuple[float, float], heading_rad: float, other_xy: tuple[float, float]) -> float:
    """Bearing of the other from our bow (rad, (-pi, pi], + starboard)."""
    return wrap_pi(math.atan2(other_xy[1] - own_xy[1], other_xy[0] - own_xy[0]) - heading_rad)


def classify(own_xy: tuple[float, float], course_rad: float, own_speed_m_s: float, other_xy: tuple[float, float],
             other_v: tuple[float, float], p: ColregsParams) -> str:
    """The situation of an encounter from relative bearing and course (rules 13-15)."""
    o_course = math.atan2(other_v[1], other_v[0])
    o_speed = math.hypot(other_v[0], other_v[1])
    bearing = relative_bearing(own_xy, course_rad, other_xy)          # it, from our bow
    bearing_of_us = relative_bearing(other_xy, o_course, own_xy)       # us, from its bow
    if abs(bearing_of_us) > ABAFT_BEAM_RAD and own_speed_m_s > o_speed:
        return OVERTAKING
    if abs(bearing) > ABAFT_BEAM_RAD and o_speed > own_speed_m_s:
        return OVERTAKEN
    reciprocal = abs(wrap_pi(o_course - course_rad - math.pi))
    if abs(bearing) <= math.radians(p.head_on_bearing_deg) and reciprocal <= math.radians(p.head_on_course_deg):
        return HEAD_ON
    return GIVE_WAY if bearing > 0.0 else STAND_ON


def passes_astern(own_xy: tuple[float, float], own_v: tuple[float, float], other_xy: tuple[float, float],
                  other_v: tuple[float, float]) -> bool:
    """Whether we are behind the other (along its course) when we cross its track, or never cross it ahead."""
    ap = cpa(own_xy, own_v, other_xy, other_v)
    # at the closest approach, our position relative to it, along its velocity: behind is negative
    return (-ap.rel_x_m * other_v[0] - ap.rel_y_m * other_v[1]) <= 0.0


def side_ok(situation: str, own_xy: tuple[float, float], own_v: tuple[float, float], other_xy: tuple[float, float],
            other_v: tuple[float, float]) -> bool:
    """The side a pass must take: head-on port to port (it on our port side), giving way astern of it."""
    if situation == GIVE_WAY:
        return passes_astern(own_xy, own_v, other_xy, other_v)
    if situation == HEAD_ON:
        ap = cpa(own_xy, own_v, other_xy, other_v)
        course = math.atan2(own_v[1], own_v[0])
        return wrap_pi(math.atan2(ap.rel_y_m, ap.rel_x_m) - course) <= 0.0
    return True


def keep_m(other_radius_m: float, body_radius_m: float, inflation_m: float, p: ColregsParams) -> float:
    """The closest approach an action seeks (m)."""
    return other_radius_m + body_radius_m + inflation_m + p.pass_margin_m


def _velocity(course_rad: float, speed_m_s: float) -> tuple[float, float]:
    return speed_m_s * math.cos(course_rad), speed_m_s * math.sin(course_rad)


def choose_alteration(situation: str, own_xy: tuple[float, float], course_rad: float, speed_m_s: float,
                      other_xy: tuple[float, float], other_v: tuple[float, float], keep: float,
                      p: ColregsParams) -> float:
    """The altered course (rad): the smallest alteration >= min that passes by keep (astern when giving way).

    Starboard only, except overtaking (either side; starboard on a tie).  When
    none suffices: the largest alteration (the DWA's clearance does the rest).
    """
    step = math.radians(p.alteration_step_deg)
    lo, hi = math.radians(p.min_alteration_deg), math.radians(p.max_alteration_deg)
    sides = (1.0, -1.0) if situation == OVERTAKING else (1.0,)
    delta = lo
    while delta <= hi + 1e-9:
        for side in sides:
            c = course_rad + side * delta
            v = _velocity(c, speed_m_s)
            if cpa(own_xy, v, other_xy, other_v).d_m < keep:
                continue
            if not side_ok(situation, own_xy, v, other_xy, other_v):
                continue
            return wrap_pi(c)
        delta += step
    return wrap_pi(course_rad + hi)


def run_clear(situation: str, own_xy: tuple[float, float], run_v: tuple[float, float],
              other_xy: tuple[float, float], other_v: tuple[float, float], keep: float) -> bool:
    """Whether the straight run (velocity run_v) is clear of the other: it passes by keep (astern when giving way)."""
    ap = cpa(own_xy, run_v, other_xy, other_v)
    if ap.t_s <= 0.0:
        return True            # opening: it is past
    if ap.d_m < keep:
        return False
    return side_ok(situation, own_xy, run_v, other_xy, other_v)


def _slowing_works(own_xy: tuple[float, float], course_rad: float, other_xy: tuple[float, float],
                   other_v: tuple[float, float], keep: float, p: ColregsParams) -> bool:
    """Whether keeping the course at stand_on_speed_m_s lets the other pass by keep (it crosses, not closes)."""
    return cpa(own_xy, _velocity(course_rad, p.stand_on_speed_m_s), other_xy, other_v).d_m >= keep


@dataclass(frozen=True)
class ColregsOutput:
    """What the navigator steers for: a subgoal override (or None) and the turn side to prefer."""

    subgoal_xy: tuple[float, float] | None
    prefer_turn_sign: int
    reason: str
    course_rad: float | None = None      # the altered course held
    speed_cap_m_s: float | None = None   # a speed reduction held (stand-on)


def colregs_step(encounters: tuple[Encounter, ...], own_xy: tuple[float, float], run_course_rad: float,
                 run_speed_m_s: float, obstacles: np.ndarray, body_radius_m: float, inflation_m: float,
                 static_speed_m_s: float, p: ColregsParams, t_s: float
                 ) -> tuple[tuple[Encounter, ...], ColregsOutput, list[str]]:
    """Update the encounters for this tick; return them, the steering and the decisions made (text).

    obstacles (K, 5): north_m, east_m, radius_m, v_north_m_s, v_east_m_s, where
    they are now; an obstacle is identified by its row.  run_course_rad,
    run_speed_m_s: our intended straight run (to the route's subgoal).
    """
    run_v = _velocity(run_course_rad, run_speed_m_s)
    held = {e.obstacle: e for e in encounters}
    kept: list[Encounter] = []
    events: list[str] = []
    for k, row in enumerate(obstacles.tolist()):
        ox, oy, r, vx, vy = row
        if math.hypot(vx, vy) <= static_speed_m_s:
            continue
        o_xy, o_v = (ox, oy), (vx, vy)
        keep = keep_m(r, body_radius_m, inflation_m, p)
        e = held.get(k)
        ap = cpa(own_xy, run_v, o_xy, o_v)
        if e is None:
            if not (0.0 < ap.t_s <= p.lookahead_s and ap.d_m < keep):
                continue
            e = Encounter(k, classify(own_xy, run_course_rad, run_speed_m_s, o_xy, o_v, p), t_s)
            events.append(f"t={t_s:.1f} s: obstacle {k}: {e.situation} (closest approach {ap.d_m:.1f} m in "
                          f"{ap.t_s:.0f} s)")
        clear = run_clear(e.situation, own_xy, run_v, o_xy, o_v, keep)
        if ap.t_s <= 0.0 and clear:
            if not e.done:
                events.append(f"t={t_s:.1f} s: obstacle {k}: {e.situation} past")
            continue                                   # past: forgotten
        if e.done:
            if clear:
                kept.append(e)
                continue
            e = dataclasses.replace(e, done=False, course_rad=None, slow=False)   # it closes again: act again
        elif e.course_rad is not None and clear:
            events.append(f"t={t_s:.1f} s: obstacle {k}: {e.situation}: the run is clear, resuming the course")
            kept.append(dataclasses.replace(e, done=True, course_rad=None, slow=False))
            continue
        must_act = e.situation in (HEAD_ON, GIVE_WAY, OVERTAKING) or ap.t_s <= p.stand_on_act_s
        if e.course_rad is None and must_act and not clear:
            if e.situation == STAND_ON and _slowing_works(own_xy, run_course_rad, o_xy, o_v, keep, p):
                # rule 17(c): not to port for a vessel on our port side; a late starboard turn of a
                # slow-turning formation may run alongside it, so keep the course and slow: it passes ahead
                e = dataclasses.replace(e, course_rad=run_course_rad, t_act_s=t_s, slow=True)
                events.append(f"t={t_s:.1f} s: obstacle {k}: {e.situation}: it has not given way; course kept, "
                              f"speed reduced to {p.stand_on_speed_m_s:.1f} m/s")
            else:
                c = choose_alteration(e.situation, own_xy, run_course_rad, run_speed_m_s, o_xy, o_v, keep, p)
                e = dataclasses.replace(e, course_rad=c, t_act_s=t_s)
                events.append(f"t={t_s:.1f} s: obstacle {k}: {e.situation}: course altered "
                              f"{math.degrees(wrap_pi(c - run_course_rad)):+.0f} deg")
        kept.append(e)
    acting = [e for e in kept if e.course_rad is not None and not e.done]
    if not acting:
        return tuple(kept), ColregsOutput(None, 0, ""), events
    # the earliest action rules (one alteration at a time)
    e = min(acting, key=lambda x: (x.t_act_s if x.t_act_s is not None else t_s, x.obstacle))
    c = e.course_rad if e.course_rad is not None else run_course_rad
    goal = (own_xy[0] + _AHEAD_M * math.cos(c), own_xy[1] + _AHEAD_M * math.sin(c))
    side = 1 if wrap_pi(c - run_course_rad) >= 0.0 else -1
    cap = p.stand_on_speed_m_s if e.slow else None
    return (tuple(kept), ColregsOutput(goal, side, f"COLREGs: {e.situation} with obstacle {e.obstacle}", c, cap),
            events)


def _coming(own_xy: tuple[float, float], obstacles: np.ndarray, body_radius_m: float, inflation_m: float,
            static_speed_m_s: float, p: ColregsParams) -> list[tuple[float, int, float, float, float, float, float]]:
    """Moving vessels whose track passes within keep_m of us and that have not yet passed us.

    Rows (t_cpa_s, index, keep_m, ux, uy, off_x, off_y): its unit velocity and our offset from its track.
    """
    out = []
    for k, (ox, oy, r, vx, vy) in enumerate(obstacles.tolist()):
        sp = math.hypot(vx, vy)
        if sp <= static_speed_m_s:
            continue
        keep = keep_m(r, body_radius_m, inflation_m, p)
        ux, uy = vx / sp, vy / sp
        rx, ry = own_xy[0] - ox, own_xy[1] - oy
        along = rx * ux + ry * uy            # > 0: we are ahead of it on its track
        px, py = rx - along * ux, ry - along * uy
        if along > 0.0 and math.hypot(px, py) < keep:
            out.append((along / sp, k, keep, ux, uy, px, py))
    return out


def aside_point(own_xy: tuple[float, float], heading_rad: float, obstacles: np.ndarray, body_radius_m: float,
                inflation_m: float, static_speed_m_s: float, p: ColregsParams
                ) -> tuple[tuple[float, float] | None, str]:
    """A formation at rest (at its goal) that a moving vessel will not keep clear of: where to step aside.

    Rule 17(b): the stand-on vessel acts when the give-way alone cannot avoid
    collision.  A vessel whose track passes within keep_m of us and that
    reaches us within stand_on_act_s makes the subgoal a point keep_m plus
    the pass margin off its track on our side of it (to starboard of its
    course when on it), as far again along its track in the direction we
    face (a formation turns slowly).  The caller holds that point until
    still_coming() is false, then returns to the goal.  None when none threatens.
    """
    coming = [c for c in _coming(own_xy, obstacles, body_radius_m, inflation_m, static_speed_m_s, p)
              if c[0] <= p.stand_on_act_s]
    if not coming:
        return None, ""
    _, k, keep, ux, uy, px, py = min(coming)
    off = math.hypot(px, py)
    nx, ny = (px / off, py / off) if off > 1e-6 else (-uy, ux)
    need = keep + p.pass_margin_m - off
    ahead = need if (math.cos(heading_rad) * ux + math.sin(heading_rad) * uy) >= 0.0 else -need
    goal = (own_xy[0] + nx * need + ux * ahead, own_xy[1] + ny * need + uy * ahead)
    return goal, f"COLREGs: at rest, stepping aside for obstacle {k} (it does not keep clear)"


def still_coming(own_xy: tuple[float, float], obstacles: np.ndarray, body_radius_m: float, inflation_m: float,
                 static_speed_m_s: float, p: ColregsParams) -> bool:
    """Whether some moving vessel has yet to pass us within keep_m (hold the point aside)."""
    return bool(_coming(own_xy, obstacles, body_radius_m, inflation_m, static_speed_m_s, p))
