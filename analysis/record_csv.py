"""A run's time series as one long-format CSV (``usv-gs simulate --record``), and back.

Columns ``t_s,kind,id,x_m,y_m,yaw_rad,speed_m_s``; fleet frame (x north,
y east, m), yaw clockwise from north in (-pi, pi], speeds over ground (m/s).
``kind`` is one of:

- ``hull``: vessel ``id``'s hull (its true pose, not the noisy measurement);
- ``leader``: vessel ``id``'s virtual leader (yaw and speed of its velocity);
- ``structure``: the structure point vessel ``id`` follows (yaw: the
  formation's heading; speed: the reference's; empty while inactive);
- ``reference``: the formation's reference point (``id`` 0);
- ``obstacle``: obstacle ``id`` (index in the scenario), at its constant velocity.

Rows come at the ground station's tick (every ``gs_every`` node ticks) or,
with a rate, at the node ticks nearest to multiples of 1/rate.  A value that
is not known (an inactive vessel's structure point) is an empty field.

Reading back (``read_record``) rebuilds a RunRecord for the plots and the
metrics, with the scenario for what the CSV does not carry: the design of
the formation is taken from the recorded structure points themselves (one
formation version per distinct body-frame layout), so shape changes and
scaling are plotted against what was broadcast.
"""
from __future__ import annotations

import csv
import math
from collections.abc import Iterable
from pathlib import Path
from typing import TextIO

import numpy as np

from simulation.lockstep import RunRecord
from groundstation.scenario import Scenario
from usv_common.errors import UsvError
from usv_common.geometry import wrap_pi
from usv_common.messages import ShapeAnnouncement
from usv_common.virtual_structure import Shape

COLUMNS = ("t_s", "kind", "id", "x_m", "y_m", "yaw_rad", "speed_m_s")
KINDS = ("hull", "leader", "structure", "reference", "obstacle")
_LAYOUT_ROUND_M = 0.01     # body-frame layouts equal to this are one formation version


class RecordError(UsvError, ValueError):
    """A CSV that is not a record of this scenario."""


def record_ticks(rec: RunRecord, rate_hz: float | None = None) -> np.ndarray:
    """Indices of the ticks written: every ground-station tick, or the ticks nearest to k / rate_hz."""
    t = rec.t_s
    if rate_hz is None:
        return np.arange(0, len(t), max(1, rec.gs_every))
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise RecordError(f"record rate must be a positive number of Hz, got {rate_hz!r}")
    if len(t) < 2:
        return np.arange(len(t))
    dt = float(t[1] - t[0])
    want = np.arange(0.0, float(t[-1]) + 1e-9, 1.0 / rate_hz)
    return np.unique(np.clip(np.round(want / dt).astype(int), 0, len(t) - 1))


def _fmt(v: float) -> str:
    return "" if not math.isfinite(v) else f"{v:.4f}"


def _rows(rec: RunRecord, ticks: np.ndarray) -> Iterable[tuple[str, ...]]:
    n = rec.hull_xy.shape[1]
    obs = rec.scenario.obstacles
    speed = rec.hull_speed if rec.hull_speed is not None else np.full(rec.hull_yaw.shape, math.nan)
    lvel = rec.leader_vel if rec.leader_vel is not None else np.full(rec.leader_xy.shape, math.nan)
    ryaw = rec.ref_yaw if rec.ref_yaw is not None else np.full(len(rec.t_s), math.nan)
    rspd = rec.ref_speed if rec.ref_speed is not None else np.full(len(rec.t_s), math.nan)
    o_yaw = [math.atan2(o[4], o[3]) if (o[3] or o[4]) else 0.0 for o in obs]
    o_spd = [math.hypot(o[3], o[4]) for o in obs]
    for k in ticks:
        t = float(rec.t_s[k])
        ts = f"{t:.3f}"
        yr = wrap_pi(float(ryaw[k])) if math.isfinite(ryaw[k]) else math.nan
        for i in range(n):
            x, y = rec.hull_xy[k, i]
            yield ts, "hull", str(i), _fmt(x), _fmt(y), _fmt(wrap_pi(float(rec.hull_yaw[k, i]))), _fmt(speed[k, i])
        for i in range(n):
            x, y = rec.leader_xy[k, i]
            vx, vy = lvel[k, i]
            sp = math.hypot(vx, vy)
            yaw = math.atan2(vy, vx) if sp > 1e-9 else math.nan
            yield ts, "leader", str(i), _fmt(x), _fmt(y), _fmt(yaw), _fmt(sp)
        for i in range(n):
            x, y = rec.slot_xy[k, i]
            known = math.isfinite(x) and math.isfinite(y)
            yield (ts, "structure", str(i), _fmt(x), _fmt(y), _fmt(yr if known else math.nan),
                   _fmt(float(rspd[k]) if known else math.nan))
        yield ts, "reference", "0", _fmt(rec.ref_xy[k, 0]), _fmt(rec.ref_xy[k, 1]), _fmt(yr), _fmt(float(rspd[k]))
        for j, o in enumerate(obs):
            yield ts, "obstacle", str(j), _fmt(o[0] + o[3] * t), _fmt(o[1] + o[4] * t), _fmt(o_yaw[j]), _fmt(o_spd[j])


def write_record(rec: RunRecord, out: str | Path | TextIO, rate_hz: float | None = None) -> int:
    """Write the run as long-format CSV to a path or an open text file; return the number of data rows."""
    ticks = record_ticks(rec, rate_hz)
    if isinstance(out, (str, Path)):
        with open(out, "w", encoding="utf-8", newline="") as fh:
            return write_record(rec, fh, rate_hz)
    w = csv.writer(out, lineterminator="\n")
    w.writerow(COLUMNS)
    count = 0
    for row in _rows(rec, ticks):
        w.writerow(row)
        count += 1
    return count


def _num(text: str) -> float:
    return float(text) if text != "" else math.nan


def read_rows(path: str | Path) -> dict[str, dict[int, np.ndarray]]:
    """kind -> id -> array (M, 5) of t_s, x_m, y_m, yaw_rad, speed_m_s, in file order."""
    out: dict[str, dict[int, list[tuple[float, ...]]]] = {k: {} for k in KINDS}
    with open(path, encoding="utf-8", newline="") as fh:
        r = csv.reader(fh)
        head = next(r, None)
        if head is None or tuple(head) != COLUMNS:
            raise RecordError(f"{path}: expected the header {','.join(COLUMNS)}, got {head!r}")
        for line_no, row in enumerate(r, start=2):
            if len(row) != len(COLUMNS) or row[1] not in KINDS:
                raise RecordError(f"{path}:{line_no}: expected 7 fields with kind in {', '.join(KINDS)}: {row!r}")
            try:
                vals = (float(row[0]), _num(row[3]), _num(row[4]), _num(row[5]), _num(row[6]))
                ident = int(row[2])
            except ValueError:
                raise RecordError(f"{path}:{line_no}: not a number in {row!r}") from None
            out[row[1]].setdefault(ident, []).append(vals)
    return {k: {i: np.array(v, dtype=float) for i, v in ids.items()} for k, ids in out.items()}


def read_record(path: str | Path, sc: Scenario) -> RunRecord:
    """A RunRecord rebuilt from a --record CSV of scenario sc (for usv-gs plot and the metrics)."""
    rows = read_rows(path)
    n = sc.vessels
    hulls = rows["hull"]
    if sorted(hulls) != list(range(n)):
        raise RecordError(f"{path}: expected hull rows for vessels 0-{n - 1} (scenario {sc.name}), got {sorted(hulls)}")
    ref = rows["reference"].get(0)
    if ref is None:
        raise RecordError(f"{path}: no reference rows")
    t = ref[:, 0]
    T = len(t)

    def series(kind: str, i: int) -> np.ndarray:
        a = rows[kind].get(i)
        if a is None or len(a) != T:
            raise RecordError(f"{path}: {kind} {i} has {0 if a is None else len(a)} rows, the reference {T}")
        return a

    hull = np.stack([series("hull", i) for i in range(n)], axis=1)            # (T, N, 5)
    leader = np.stack([series("leader", i) for i in range(n)], axis=1)
    struct = np.stack([series("structure", i) for i in range(n)], axis=1)
    # the design, from the broadcast structure: body-frame slots of each tick, one version per layout
    c, s = np.cos(ref[:, 3]), np.sin(ref[:, 3])
    dx = struct[:, :, 1] - ref[:, None, 1]
    dy = struct[:, :, 2] - ref[:, None, 2]
    bx = c[:, None] * dx + s[:, None] * dy                                      # ahead
    by = -s[:, None] * dx + c[:, None] * dy                                     # starboard
    version = np.full(T, -1, dtype=int)
    formations: dict[int, ShapeAnnouncement] = {}
    seen: dict[bytes, int] = {}
    identity = tuple(range(n))
    for k in range(T):
        if not (np.all(np.isfinite(bx[k])) and np.all(np.isfinite(by[k]))):
            continue
        key = np.round(np.column_stack([bx[k], by[k]]) / _LAYOUT_ROUND_M).astype(np.int64).tobytes()
        v = seen.get(key)
        if v is None:
            v = len(seen)
            seen[key] = v
            slots = tuple(zip(bx[k].tolist(), by[k].tolist(), strict=True))
            formations[v] = ShapeAnnouncement(v, Shape(f"recorded-{v}", slots), identity)
        version[k] = v
    active = np.all(np.isfinite(struct[:, :, 1:3]), axis=2)
    zeros = np.zeros((T, n, 2))
    length = float(np.nansum(np.hypot(np.diff(ref[:, 1]), np.diff(ref[:, 2])))) if T > 1 else 0.0
    return RunRecord(sc, sc.seed, t, hull[:, :, 1:3], hull[:, :, 3], leader[:, :, 1:3], struct[:, :, 1:3],
                     ref[:, 1:3], np.ones(T), version, formations, zeros, np.zeros((T, n), dtype=bool), active, [],
                     length, "recorded", "", None, 0.0, [], fix_xy=None, hull_speed=hull[:, :, 4], leader_vel=None,
                     ref_yaw=ref[:, 3], ref_speed=ref[:, 4], gs_every=1, decisions=[])
