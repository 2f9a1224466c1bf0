"""An independent judge of COLREGs compliance, from a ``usv-gs simulate --record`` CSV alone.

Nothing here uses the planner's classification or its state: the CSV is read with the csv module,
and each encounter is classified and judged from the tracks of the formation's reference point,
its hulls and the boats, with textbook numbers (rule 13: more than 22.5 deg abaft the beam; rule 14:
nearly reciprocal, nearly ahead; rule 8: an alteration large enough to be apparent, made early).
Used by tests/lockstep/test_colregs_record.py and benchmarks/planner_figures.py.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import yaml

from usv_common.errors import UsvError

COLUMNS = ["t_s", "kind", "id", "x_m", "y_m", "yaw_rad", "speed_m_s"]
RISK_M = 20.0              # a closest approach nearer than this (centres) ...
RISK_WITHIN_S = 90.0       # ... within this is an encounter
HEAD_ON_DEG = 15.0         # ahead within this, on a course within this of the reciprocal
ABAFT_DEG = 112.5          # rule 13
APPARENT_DEG = 20.0        # the alteration must reach this ...
EARLY_S = 15.0             # ... and begin at least this long before the closest approach
STEADY_DEG = 5.0           # a heading within this of the heading at the encounter's start is unaltered
STAND_ON_HOLD_S = 30.0     # stand-on: unaltered until this long before the closest approach
MIN_CLEARANCE_M = 1.0
CRUISE_M_S = 1.0           # the risk is judged at least at this speed


class JudgeError(UsvError, ValueError):
    """The record cannot be judged: wrong columns, or a boat that never was an encounter."""


def wrap_deg(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def read_csv(path):
    """kind -> id -> (t, x, y, yaw, speed) arrays."""
    out: dict = {}
    with open(path, newline="") as fh:
        r = csv.DictReader(fh)
        if r.fieldnames != COLUMNS:
            raise JudgeError(f"{path}: columns {r.fieldnames}, expected {COLUMNS}")
        for row in r:
            vals = [float(row[k]) if row[k] != "" else math.nan for k in ("t_s", "x_m", "y_m", "yaw_rad", "speed_m_s")]
            out.setdefault(row["kind"], {}).setdefault(int(row["id"]), []).append(vals)
    return {k: {i: np.array(v) for i, v in ids.items()} for k, ids in out.items()}


def judge(rows, k, radius_m, goal_xy):
    """(situation, compliant, why) for boat k, from the tracks alone.

    Our course without the encounter is the direct course to the goal; an
    alteration is the heading's departure from it.  The risk is judged for
    that course at our speed (at least CRUISE_M_S).
    """
    ref, boat = rows["reference"][0], rows["obstacle"][k]
    t = ref[:, 0]
    direct = np.arctan2(goal_xy[1] - ref[:, 2], goal_xy[0] - ref[:, 1])
    # the boat's velocity from its track (finite difference), ours along the direct course
    bv = np.gradient(boat[:, 1:3], t, axis=0)
    sp = np.maximum(ref[:, 4], CRUISE_M_S)
    rv = np.column_stack([sp * np.cos(direct), sp * np.sin(direct)])
    rel = boat[:, 1:3] - ref[:, 1:3]
    vrel = bv - rv
    vv = np.maximum((vrel * vrel).sum(axis=1), 1e-9)
    t_cpa = -(rel * vrel).sum(axis=1) / vv
    d_cpa = np.hypot(*(rel + vrel * np.maximum(t_cpa, 0.0)[:, None]).T)
    risk = np.flatnonzero((t_cpa > 0.0) & (t_cpa < RISK_WITHIN_S) & (d_cpa < RISK_M))
    if not risk.size:
        raise JudgeError(f"boat {k}: never an encounter (closest {np.hypot(*rel.T).min():.1f} m)")
    k0 = int(risk[0])
    yaw0 = math.degrees(direct[k0])
    bearing = float(wrap_deg(math.degrees(math.atan2(rel[k0, 1], rel[k0, 0])) - yaw0))
    b_course = math.degrees(math.atan2(bv[k0, 1], bv[k0, 0]))
    us_from_it = float(wrap_deg(math.degrees(math.atan2(-rel[k0, 1], -rel[k0, 0])) - b_course))
    if abs(us_from_it) > ABAFT_DEG and sp[k0] > np.hypot(*bv[k0]):
        situation = "overtaking"
    elif abs(bearing) <= HEAD_ON_DEG and abs(wrap_deg(b_course - yaw0 - 180.0)) <= HEAD_ON_DEG:
        situation = "head_on"
    else:
        situation = "give_way" if bearing > 0.0 else "stand_on"

    dist = np.hypot(*rel.T)
    kc = int(np.argmin(dist))
    t_c = t[kc]
    side = float(wrap_deg(math.degrees(math.atan2(rel[kc, 1], rel[kc, 0]) - ref[kc, 3])))   # + starboard
    dyaw = wrap_deg(np.degrees(ref[k0:kc + 1, 3] - direct[k0:kc + 1]))
    tw = t[k0:kc + 1]
    moved = np.flatnonzero(np.abs(dyaw) > STEADY_DEG)
    first_sign = 0.0 if moved.size == 0 else float(np.sign(dyaw[moved[0]]))
    t_first = math.inf if moved.size == 0 else float(tw[moved[0]])
    hulls = rows["hull"]
    clearance = min(float(np.nanmin(np.hypot(h[:, 1] - boat[:, 1], h[:, 2] - boat[:, 2]))) for h in hulls.values())
    clearance -= radius_m
    why = []
    if clearance < MIN_CLEARANCE_M:
        why.append(f"clearance {clearance:.2f} m")
    if situation in ("head_on", "give_way"):
        if first_sign <= 0.0:
            why.append("first alteration not to starboard" if first_sign < 0 else "no alteration")
        if dyaw.max() < APPARENT_DEG:
            why.append(f"largest starboard alteration {dyaw.max():.0f} deg")
        if t_first > t_c - EARLY_S:
            why.append(f"alteration began {t_c - t_first:.0f} s before the closest approach")
    if situation == "head_on" and side >= 0.0:
        why.append("passed starboard to starboard")
    if situation == "give_way":
        behind = float(np.dot(ref[kc, 1:3] - boat[kc, 1:3], bv[kc]))
        if behind >= 0.0:
            why.append("crossed ahead of it")
    if situation == "stand_on":
        held = tw < t_c - STAND_ON_HOLD_S
        if np.any(np.abs(dyaw[held]) > STEADY_DEG):
            why.append("did not keep its course")
        if dyaw.min() < -STEADY_DEG:
            why.append("altered to port for a vessel on its port side")
    return situation, not why, "; ".join(why)


def radii(scenario: Path):
    return [float(o["radius_m"]) for o in yaml.safe_load(scenario.read_text())["obstacles"]]


def goal(scenario: Path):
    return tuple(float(c) for c in yaml.safe_load(scenario.read_text())["path"]["goal"])
