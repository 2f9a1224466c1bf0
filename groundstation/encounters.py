"""The metrics of a run's encounters with moving vessels (the ``encounters`` list of the metrics JSON).

One entry per moving obstacle (speed above the navigator's static_speed_m_s):

- ``obstacle``: its index in the scenario;
- ``situation``: as the navigator classified it (planner/colregs.py,
  from the run's decisions); when the navigator did not (rules off), by the
  same classification at the first tick its rule would have seen a risk
  (the direct course to the goal at the DWA's top speed); "none" when it
  never was a risk;
- ``passed_side``: on which side of the formation's reference (relative to
  its heading at the closest approach) the obstacle passed: "port" or
  "starboard";
- ``cpa_m``: the closest any hull centre came to the obstacle's edge (m);
- ``compliant``: judged from the tracks (not from the planner's state) for
  that situation: hulls at least MIN_CLEARANCE_M clear; head-on: it passed
  on our port side and the first alteration of more than ALTERATION_DEG was
  to starboard; give way: that first alteration to starboard and we passed
  astern of it; stand-on: no alteration to port before the closest approach
  and none at all earlier than stand_on_act_s + ACT_SLACK_S before it;
  overtaking: kept clear (the clearance).
"""
from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from planner.colregs import (
    GIVE_WAY,
    HEAD_ON,
    OVERTAKEN,
    SITUATIONS,
    STAND_ON,
    classify,
    cpa,
    keep_m,
)

MIN_CLEARANCE_M = 1.0
ALTERATION_DEG = 10.0      # a heading change beyond this from the heading when first classified is an alteration
ACT_SLACK_S = 10.0         # stand-on: the action may come this much earlier than stand_on_act_s before the CPA
_EVENT = re.compile(r"obstacle (\d+): (" + "|".join(SITUATIONS) + r") \(")


def _situations(decisions: list) -> dict[int, tuple[float, str]]:
    """obstacle -> (t_s, situation) of its first classification among the decisions [(t_s, text)]."""
    out: dict[int, tuple[float, str]] = {}
    for t, text in decisions or ():
        m = _EVENT.search(text)
        if m and int(m.group(1)) not in out:
            out[int(m.group(1))] = (float(t), m.group(2))
    return out


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _first_risk(rec: Any, k: int, px: np.ndarray, py: np.ndarray, v: tuple[float, float],
                radius_m: float) -> tuple[float | None, str]:
    """(t_s, situation) where the rule's risk test first holds for obstacle k, else (None, "none")."""
    sc = rec.scenario
    p, dwa = sc.params.colregs, sc.params.dwa
    goal = getattr(sc.path, "goal_xy", None)
    if goal is None:
        return None, "none"
    from groundstation.goal_guidance import body_radius_m
    cfg = sc.gs_config()
    keep = keep_m(radius_m, body_radius_m(cfg, sc.shapes[sc.shape], sc.scale), dwa.inflation_m, p)
    for j in range(0, len(rec.t_s), max(1, rec.gs_every)):
        xy = (float(rec.ref_xy[j, 0]), float(rec.ref_xy[j, 1]))
        course = math.atan2(goal[1] - xy[1], goal[0] - xy[0])
        run_v = (dwa.v_max_m_s * math.cos(course), dwa.v_max_m_s * math.sin(course))
        ap = cpa(xy, run_v, (float(px[j]), float(py[j])), v)
        if 0.0 < ap.t_s <= p.lookahead_s and ap.d_m < keep:
            return float(rec.t_s[j]), classify(xy, course, dwa.v_max_m_s, (float(px[j]), float(py[j])), v, p)
    return None, "none"


def encounter_metrics(rec: Any) -> list[dict[str, Any]]:
    """The encounters of a RunRecord (see the module docstring); [] without moving obstacles."""
    sc = rec.scenario
    obs = sc.obstacles
    if obs.shape[0] == 0 or rec.ref_yaw is None:
        return []
    static = sc.params.dwa.static_speed_m_s
    act_s = sc.params.colregs.stand_on_act_s
    t = rec.t_s
    seen = _situations(rec.decisions or [])
    out = []
    for k, (ox, oy, r, vx, vy) in enumerate(obs.tolist()):
        if math.hypot(vx, vy) <= static:
            continue
        px, py = ox + vx * t, oy + vy * t                                         # (T,)
        edge = np.hypot(rec.hull_xy[:, :, 0] - px[:, None], rec.hull_xy[:, :, 1] - py[:, None]) - r
        cpa_m = float(np.nanmin(edge))
        rx, ry = px - rec.ref_xy[:, 0], py - rec.ref_xy[:, 1]
        kc = int(np.nanargmin(np.hypot(rx, ry)))                                  # the reference's CPA
        bearing = float(_wrap(np.array(math.atan2(ry[kc], rx[kc]) - rec.ref_yaw[kc])))
        side = "starboard" if bearing > 0.0 else "port"
        t0, situation = seen.get(k, (None, "none"))
        if t0 is None:
            t0, situation = _first_risk(rec, k, px, py, (vx, vy), r)
        ok = cpa_m >= MIN_CLEARANCE_M
        if t0 is not None:
            k0 = int(np.searchsorted(t, t0))
            dyaw = np.degrees(_wrap(rec.ref_yaw[k0:kc + 1] - rec.ref_yaw[k0]))
            big = np.flatnonzero(np.abs(dyaw) > ALTERATION_DEG)
            first = 0.0 if big.size == 0 else float(np.sign(dyaw[big[0]]))
            t_first = None if big.size == 0 else float(t[k0 + big[0]])
            if situation == HEAD_ON:
                ok &= side == "port" and first > 0.0
            elif situation == GIVE_WAY:
                astern = (rec.ref_xy[kc, 0] - px[kc]) * vx + (rec.ref_xy[kc, 1] - py[kc]) * vy < 0.0
                ok &= bool(astern) and first > 0.0
            elif situation in (STAND_ON, OVERTAKEN):
                ok &= first >= 0.0 and (t_first is None or t_first >= float(t[kc]) - act_s - ACT_SLACK_S)
        out.append({"obstacle": k, "situation": situation, "passed_side": side, "cpa_m": cpa_m,
                    "compliant": bool(ok)})
    return out
