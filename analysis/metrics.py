"""Metrics of a run, from its time series (lockstep record or, later, a tlog).

Definitions (SI; all distances hull centre to hull centre unless stated):
- time_to_form_s: first time after which, until the first shape or scale
  change (or the end), every pair's distance stays within
  max(0.1 m, 2 %) of its design value.  For a single vessel (no pairs):
  first time after which the hull stays within 0.5 m of its steady tracking
  error (the median over the second half of the run), so a setting with a
  steady trail still has a steady window.  null if never.
- steady window: ticks from 30 s after time_to_form_s (formation generation
  is treated as the first change of shape), excluding each later change from
  its start to 30 s after its end.
- formation_error_m {max, rms}: |pair distance - design| over the steady window.
- tracking_error_m {max, rms}: hull to its structure point, steady window.
- min_separation_m: smallest pair distance over the whole run.
- min_obstacle_clearance_m: smallest hull-centre to obstacle-centre distance
  minus the obstacle's radius (moving obstacles predicted at their velocity).
- settle_times_s: per change, time from its end until every pair stays within
  the tolerance until the next change (null if never).
- avoidance_formation_error_m {max, rms}: |pair distance - design| while any
  hull is within 10 m of an obstacle's edge, from the first tick at which the
  formation was within tolerance (the paper's Figure 22b); null without
  obstacles.
- encounters: one entry per moving obstacle, {obstacle, situation,
  passed_side, cpa_m, compliant} (analysis/encounters.py).
- decisions: the ground station's planner decisions, "t=... s: ..." (text).
- reference_distance_error_m: largest | |hull - reference| - design | over the
  steady window (the paper's figures 13 and 16).
- late_formation_error_m {max, rms}: |pair distance - design| over the last
  half of the run (or of the part before the first change), whether or not
  the formation counts as formed: with a wandering receiver the tolerance of
  time_to_form_s may never hold, and this is the figure to read then.
- receiver_error_m {max, rms}: |reported fix - true hull| over the same ticks
  (lockstep only; null from a tlog, which has no truth).
- receiver_pair_error_m {max, rms}: | |fix_i - fix_j| - |hull_i - hull_j| |:
  the part of a pair's distance error that the receivers cause; beside
  late_formation_error_m it says how much of the formation error is the
  receivers' and how much the controller's.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from analysis.encounters import encounter_metrics
from simulation.lockstep import RunRecord
from groundstation.reference import GoalPath, WaypointPath

STEADY_EXCLUDE_S = 30.0
SINGLE_FORM_TOL_M = 0.5
AVOIDANCE_RANGE_M = 10.0


def design_distances(rec: RunRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Pair index arrays, design pair distances (T, P) and design reference distances (T, N)."""
    n = rec.hull_xy.shape[1]
    ii, jj = np.triu_indices(n, k=1)
    versions = sorted(rec.formations)
    # slot coordinates of each vessel's assigned slot, per version
    slots = {v: np.array([rec.formations[v].shape.slots[s] for s in rec.formations[v].assignment], dtype=float)
             for v in versions}
    unit_pairs = {v: np.hypot(*(s[ii] - s[jj]).T) if len(ii) else np.zeros(0) for v, s in slots.items()}
    unit_ref = {v: np.hypot(s[:, 0], s[:, 1]) for v, s in slots.items()}
    T = rec.t_s.shape[0]
    d_pair = np.zeros((T, len(ii)))
    d_ref = np.zeros((T, n))
    for v in versions:
        m = rec.shape_version == v
        d_pair[m] = rec.scale[m, None] * unit_pairs[v][None, :]
        d_ref[m] = rec.scale[m, None] * unit_ref[v][None, :]
    return ii, jj, d_pair, d_ref


def _stays_from(ok: np.ndarray) -> int | None:
    """Index from which ok is True through the end, or None."""
    if ok.size == 0 or not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return 0 if bad.size == 0 else int(bad[-1]) + 1


def _stats(x: np.ndarray) -> dict[str, float | None]:
    if x.size == 0:
        return {"max": None, "rms": None}
    return {"max": float(np.max(x)), "rms": float(np.sqrt(np.mean(x * x)))}


def compute_metrics(rec: RunRecord) -> dict[str, Any]:
    """The metrics dictionary of one run (the keys of the JSON output)."""
    t = rec.t_s
    n = rec.hull_xy.shape[1]
    ii, jj, d_pair, d_ref = design_distances(rec)
    dist = np.hypot(*(rec.hull_xy[:, ii] - rec.hull_xy[:, jj]).transpose(2, 0, 1)) if len(ii) else np.zeros((len(t), 0))
    pair_err = np.abs(dist - d_pair)
    tol = np.maximum(0.1, 0.02 * d_pair)
    track = np.hypot(*(rec.hull_xy - rec.slot_xy).transpose(2, 0, 1))
    if len(ii):
        ok_tick = np.all(pair_err <= tol, axis=1)
    else:
        steady_level = np.median(track[len(t) // 2:], axis=0)
        ok_tick = np.all(track <= steady_level[None, :] + SINGLE_FORM_TOL_M, axis=1)

    first_change = rec.changes[0][0] if rec.changes else math.inf
    win = t < first_change
    k0 = _stays_from(ok_tick[win])
    time_to_form = float(t[win][k0]) if k0 is not None else None

    steady = np.zeros(len(t), dtype=bool)
    if time_to_form is not None:
        steady = t >= time_to_form + STEADY_EXCLUDE_S
        for a, b in rec.changes:
            steady &= ~((t >= a) & (t <= b + STEADY_EXCLUDE_S))

    settle: list[float | None] = []
    for ci, (_a, b) in enumerate(rec.changes):
        nxt = rec.changes[ci + 1][0] if ci + 1 < len(rec.changes) else math.inf
        m = (t >= b) & (t < nxt)
        k = _stays_from(ok_tick[m])
        settle.append(float(t[m][k] - b) if k is not None else None)

    ref_dist = np.hypot(*(rec.hull_xy - rec.ref_xy[:, None, :]).transpose(2, 0, 1))
    ref_err = np.abs(ref_dist - d_ref)

    clearance = None
    avoid: dict[str, float | None] | None = None
    obs = rec.scenario.obstacles
    if obs.shape[0]:
        cx = obs[None, :, 0] + obs[None, :, 3] * t[:, None]           # (T, K)
        cy = obs[None, :, 1] + obs[None, :, 4] * t[:, None]
        dx = rec.hull_xy[:, :, None, 0] - cx[:, None, :]               # (T, N, K)
        dy = rec.hull_xy[:, :, None, 1] - cy[:, None, :]
        edge = np.hypot(dx, dy) - obs[None, None, :, 2]
        clearance = float(np.nanmin(edge))
        first_ok = np.flatnonzero(ok_tick)
        near = np.nanmin(edge, axis=(1, 2)) < AVOIDANCE_RANGE_M
        if first_ok.size and len(ii):
            near &= np.arange(len(t)) >= first_ok[0]
            avoid = _stats(pair_err[near].ravel())

    # the last half before the first change (or of the run): defined even when never formed
    late = (t >= 0.5 * min(first_change, t[-1])) & win if len(t) else np.zeros(0, dtype=bool)
    receiver = receiver_pair = None
    if rec.fix_xy is not None:
        rx_err = np.hypot(*(rec.fix_xy - rec.hull_xy).transpose(2, 0, 1))
        receiver = _stats(rx_err[late].ravel())
        if len(ii):
            fd = np.hypot(*(rec.fix_xy[:, ii] - rec.fix_xy[:, jj]).transpose(2, 0, 1))
            receiver_pair = _stats(np.abs(fd - dist)[late].ravel())

    has_goal = isinstance(rec.scenario.path, (GoalPath, WaypointPath))
    active = rec.active
    sat_frac = float(np.sum(rec.saturated & active) / max(1, np.sum(active)))
    duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    final = {f"{i}-{j}": float(dist[-1, k]) for k, (i, j) in enumerate(zip(ii, jj, strict=True))}
    return {
        "scenario": rec.scenario.name,
        "setting": rec.scenario.setting,
        "seed": rec.seed,
        "vessels": n,
        "duration_s": duration,
        "wall_time_s": rec.wall_time_s,
        "realtime_factor": duration / rec.wall_time_s if rec.wall_time_s > 0 else None,
        "time_to_form_s": time_to_form,
        "formation_error_m": _stats(pair_err[steady].ravel()),
        "tracking_error_m": _stats(track[steady].ravel()),
        "min_separation_m": float(np.nanmin(dist)) if dist.size and np.isfinite(dist).any() else None,
        "min_obstacle_clearance_m": clearance,
        "reached_goal": (rec.reached_time_s is not None) if has_goal else None,
        "time_to_goal_s": rec.reached_time_s,
        "reference_path_length_m": rec.path_length_m,
        "commands_saturated_fraction": sat_frac,
        "settle_times_s": settle,
        "avoidance_formation_error_m": avoid,
        "reference_distance_error_m": float(np.max(ref_err[steady])) if np.any(steady) else None,
        "late_formation_error_m": _stats(pair_err[late].ravel()) if len(ii) else None,
        "receiver_error_m": receiver,
        "receiver_pair_error_m": receiver_pair,
        "final_distances_m": final,
        "status": rec.status,
        "reason": rec.reason,
        "schedule_refusals": list(rec.errors),
        "encounters": encounter_metrics(rec),
        "decisions": [text for _, text in (rec.decisions or [])],
    }
