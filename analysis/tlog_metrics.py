"""The core's metrics from a recorded run (a .tlog), so SITL and lockstep runs
are judged by one yardstick.

From the ground station's tlog: USV_STRUCTURE (what it broadcast: reference,
scale, formation version, mission state), USV_SHAPE (the formations) and
every vessel's USV_STATE (hull, leader, structure point, command, health).
Times are simulated seconds: the tlog's wall timestamps scaled by the run's
speed-up, which is fitted against the ground station's own clock (time_usec of
its broadcasts) per ground-station session, so a record spans restarts.  Samples are
on a grid at the vessel state rate, each vessel's latest state held; t = 0 is the
mission start (first RUNNING broadcast).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from simulation.lockstep import RunRecord
from analysis.metrics import compute_metrics
from groundstation.reference import GoalPath, WaypointPath
from groundstation.scenario import Scenario
from usv_common.mavlink.ids import GS_SYSID
from usv_common.mavlink.codec import ShapeAssembler
from usv_common.mavlink.tlog import read_tlog
from usv_common.messages import Health, MissionState, ShapeAnnouncement

SCALE_RATE_EPS = 1e-6


def _state_times(rows: list[tuple[float, Any]], to_sim: Any) -> np.ndarray:
    """Simulated times of one vessel's states (as logged, unsorted).

    Each state is placed at the time the vessel measured it: its own clock plus an
    offset, the smallest-latency (5th percentile) difference to when the ground
    station received it, so the ground station's receive jitter does not show up
    as formation error.
    """
    if not rows:
        return np.zeros(0)
    rx = np.array([to_sim(w) for w, _ in rows])
    own = np.array([m.time_usec * 1e-6 for _, m in rows])
    sessions = np.split(np.arange(len(rows)), np.flatnonzero(np.diff(own) < 0.0) + 1)  # process restarts
    tv = rx.copy()
    for seg in sessions:
        if len(seg) >= 5:
            tv[seg] = own[seg] + np.percentile(rx[seg] - own[seg], 5)
    return tv


def record_from_tlog(path: str | Path, sc: Scenario) -> RunRecord:
    """A RunRecord rebuilt from the tlog of a mission of scenario sc."""
    n = sc.vessels
    struct_rows: list[tuple[float, float, int, int, float, float, float, float]] = []
    states: list[list[tuple[float, Any]]] = [[] for _ in range(n)]
    asm = ShapeAssembler(max(n, 1))
    # every version ever completed: the assembler itself keeps only a vessel's few latest
    formations: dict[int, ShapeAnnouncement] = {}
    for wall, m in read_tlog(path):
        kind = m.get_type()  # type: ignore[attr-defined]
        src = m.get_srcSystem()  # type: ignore[attr-defined]
        if kind == "USV_STRUCTURE" and src == GS_SYSID:
            struct_rows.append((wall, m.time_usec * 1e-6, m.mission, m.shape_version, m.x, m.y, m.scale,  # type: ignore[attr-defined]
                                m.scale_rate))  # type: ignore[attr-defined]
        elif kind == "USV_SHAPE" and src == GS_SYSID:
            ann = asm.add(m)
            if ann is not None:
                formations[ann.version] = ann
        elif kind == "USV_STATE" and 1 <= src <= n and m.vessel == src - 1:  # type: ignore[attr-defined]
            states[src - 1].append((wall, m))
    if not struct_rows:
        raise ValueError(f"{path}: no USV_STRUCTURE from the ground station")
    S = np.array(struct_rows, dtype=float)
    running = np.flatnonzero(S[:, 2] == int(MissionState.RUNNING))
    if running.size == 0:
        raise ValueError(f"{path}: the mission never started")
    # simulated time from the wall timestamps: the slope is the speed-up, fitted per ground-station
    # session (a restarted ground station's clock starts again), so the record spans restarts
    wall_s = S[:, 0]
    breaks = np.flatnonzero(np.diff(S[:, 1]) < 0.0) + 1
    slopes = []
    for seg in np.split(np.arange(len(S)), breaks):
        if len(seg) > 10:
            slopes.append(np.polyfit(wall_s[seg] - wall_s[seg[0]], S[seg, 1], 1)[0])
    slope = float(np.median(slopes)) if slopes else 1.0

    def to_sim(w: float) -> float:
        return float(slope * (w - wall_s[0]))
    sim_s = slope * (wall_s - wall_s[0])
    t0 = sim_s[running[0]]
    t_end = sim_s[running[-1]]
    rate = sc.params.link.state_rate_hz
    per_vessel = [_state_times(rows, to_sim) for rows in states]
    if all(tv.size for tv in per_vessel):
        # the grid ends where every vessel's states still cover it: states are interpolated, never
        # extrapolated, so a grid point after a vessel's last state would be NaN (up to one state period
        # before the last broadcast) and turn the steady-window statistics into nan
        t_end = min(t_end, min(float(tv[-1]) for tv in per_vessel))
    grid = np.arange(0.0, max(0.0, t_end - t0) + 1e-9, 1.0 / rate)
    grid = grid[grid + t0 <= t_end]
    T = len(grid)

    def interp(times: np.ndarray, values: np.ndarray) -> np.ndarray:
        # positions move continuously: interpolate between a vessel's states (which are not in phase
        # with the other vessels'), never extrapolate
        out = np.empty((T, values.shape[1]))
        for c in range(values.shape[1]):
            out[:, c] = np.interp(grid + t0, times, values[:, c], left=np.nan, right=np.nan)
        return out

    def hold(times: np.ndarray, values: np.ndarray) -> np.ndarray:
        idx = np.searchsorted(times, grid + t0, side="right") - 1
        out = values[np.clip(idx, 0, None)].astype(float)
        out[idx < 0] = np.nan
        return out

    ref = interp(sim_s, S[:, 4:6])
    scale = hold(sim_s, S[:, 6])
    version = hold(sim_s, S[:, 3]).astype(int)
    scale_rate = hold(sim_s, S[:, 7])
    hull = np.full((T, n, 2), np.nan)
    leader = np.full((T, n, 2), np.nan)
    target = np.full((T, n, 2), np.nan)
    yaw = np.full((T, n), np.nan)
    cmd = np.zeros((T, n, 2))
    sat = np.zeros((T, n), dtype=bool)
    act = np.zeros((T, n), dtype=bool)
    for v in range(n):
        rows = states[v]
        if not rows:
            raise ValueError(f"{path}: no USV_STATE of vessel {v}")
        tv = per_vessel[v]
        order = np.argsort(tv, kind="stable")
        rows = [rows[k] for k in order]
        tv = tv[order]
        vals = np.array([(m.hull_x, m.hull_y, m.leader_x, m.leader_y, m.target_x, m.target_y, m.yaw,
                          m.cmd_speed, m.cmd_yaw_rate, m.health) for _, m in rows], dtype=float)
        h = hold(tv, vals)
        p = interp(tv, vals[:, 0:6])
        # between a state with a structure point and the next without (the mission just ended), the
        # interpolation is NaN: the latest state the vessel reported holds there instead
        p = np.where(np.isnan(p) & np.isfinite(h[:, 0:6]), h[:, 0:6], p)
        hull[:, v], leader[:, v], target[:, v] = p[:, 0:2], p[:, 2:4], p[:, 4:6]
        yaw[:, v] = h[:, 6]
        cmd[:, v] = h[:, 7:9]
        health = np.nan_to_num(h[:, 9], nan=0.0).astype(int)
        act[:, v] = np.isfinite(h[:, 4])
        sat[:, v] = (health & int(Health.SATURATED)) != 0
    # changes: a new formation version during the run is a shape change; a scale ramp is a change
    changes: list[tuple[float, float]] = []
    for k in range(1, T):
        if version[k] != version[k - 1]:
            changes.append((float(grid[k]), float(grid[k])))
    ramp = np.abs(np.nan_to_num(scale_rate)) > SCALE_RATE_EPS
    k = 0
    while k < T:
        if ramp[k]:
            j = k
            while j + 1 < T and ramp[j + 1]:
                j += 1
            changes.append((float(grid[k]), float(grid[j])))
            k = j + 1
        else:
            k += 1
    changes.sort()
    # the path: length and whether its goal was reached (reference within tolerance)
    steps = np.hypot(*np.diff(ref, axis=0).T) if T > 1 else np.zeros(0)
    length = float(np.nansum(steps))
    reached = None
    goal = sc.path.goal_xy if isinstance(sc.path, GoalPath) else (
        sc.path.points[-1] if isinstance(sc.path, WaypointPath) else None)
    if goal is not None:
        tol = (sc.params.reference.goal_tolerance_m if isinstance(sc.path, WaypointPath)
               else sc.params.dwa.goal_tolerance_m)
        d = np.hypot(ref[:, 0] - goal[0], ref[:, 1] - goal[1])
        hit = np.flatnonzero(d <= tol + 1e-6)
        reached = float(grid[hit[0]]) if hit.size else None
    missing = sorted(set(np.unique(version)) - set(formations))
    if missing:
        raise ValueError(f"{path}: formation versions {missing} not in the log")
    wall_span = float(wall_s[running[-1]] - wall_s[running[0]])
    return RunRecord(sc, sc.seed, grid, hull, yaw, leader, target, ref, scale, version, formations, cmd, sat, act,
                     changes, length, "reached" if reached is not None else "moving", "", reached,
                     wall_span, [])


def metrics_from_tlog(path: str | Path, sc: Scenario) -> dict[str, Any]:
    """compute_metrics of the rebuilt record, plus where it came from."""
    return metrics_of_record(record_from_tlog(path, sc), sc, path)


def metrics_of_record(rec: RunRecord, sc: Scenario, path: str | Path) -> dict[str, Any]:
    """compute_metrics of a record rebuilt from the tlog at path, plus where it came from."""
    m = compute_metrics(rec)
    m["source"] = str(path)
    m["sample_rate_hz"] = sc.params.link.state_rate_hz
    if not math.isfinite(m.get("realtime_factor") or math.nan):
        m["realtime_factor"] = None
    return m
