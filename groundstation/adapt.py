"""The formation reshapes to pass narrow water (paper 4.4 used by the planner), as pure functions.

A mission may declare ``formation.adapt: {shapes: [column], scale_min: 0.6}``:
the configurations the ground station may use besides the original (shape,
scale): the original scaled down to scale_min (at least the eq. 11 floor),
and each declared shape at the original scale and at scale_min.

Each configuration is one body for the route and the DWA (fleet frame, m):

- the original shape at any scale: the disk of its farthest slot (as
  groundstation/goal_guidance.body_radius_m);
- a declared shape: its half-width (farthest slot to either side), for it is
  used to pass a passage end on.  Its length is not modelled: the route
  through a passage should run straight, as a column's ends swing out in
  turns (the rim constraint keeps its turns slow).

Each decision (pure, table-tested): look at the route ahead of the
reference for formation.adapt_lookahead_m (L).  When the body in force does
not keep the DWA's inflation from every static obstacle along it, shrink at
once to the first configuration of the preference order (the original, then
smaller bodies) that fits 2 L (so one change does for the passage), else
the first that fits L, else the smallest.  When it fits, grow (restore) to
the first larger configuration that fits 2 L, and here with room for the
old configuration's whole extent (its farthest slot: a column's tail), no
sooner than adapt_hold_s after the last change.  While a shape change settles
(adapt_settle_s), the body is the larger of the two shapes'.
"""
from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from groundstation.config import AdaptSpec, GsConfig
from planner.route import segments_clear
from usv_common.errors import FormationError
from usv_common.virtual_structure import Shape, check_scale, check_shape



@dataclass(frozen=True)
class Configuration:
    """One allowed configuration: shape, scale and its body radius (m) for the route and the DWA."""

    shape: str
    scale: float
    body_m: float
    label: str
    disk_m: float = math.nan     # its farthest slot + hull + margin, end on or not (m)


@dataclass(frozen=True)
class AdaptState:
    """The configuration in force, the previous one and when it changed (s)."""

    active: Configuration
    previous: Configuration
    changed_t_s: float


def body_of(cfg: GsConfig, shape: Shape, scale: float, end_on: bool) -> float:
    """Body radius (m): the farthest slot, or (end_on) the farthest to either side; plus hull and margin."""
    if end_on:
        extent = max(abs(y) for _, y in shape.slots) * scale
    else:
        extent = shape.max_radius_m() * scale
    return extent + cfg.limits.hull_radius_m + cfg.formation.body_margin_m


def configurations(cfg: GsConfig, spec: AdaptSpec | None, shape: str, scale: float) -> tuple[Configuration, ...]:
    """The allowed configurations, in preference order: the original first, then by body, largest first.

    The original is the mission's declared (spec.shape, spec.scale) when set, else (shape, scale).
    """
    if spec is not None and spec.shape:
        shape, scale = spec.shape, spec.scale
    disk = body_of(cfg, cfg.shapes[shape], scale, False)
    orig = Configuration(shape, scale, disk, f"{shape} at scale {scale:g}", disk)
    if spec is None:
        return (orig,)
    scales = [scale]
    if spec.scale_min is not None and spec.scale_min < scale:
        scales.append(spec.scale_min)
    out = []
    for name, end_on in [(shape, False)] + [(s, True) for s in spec.shapes if s != shape]:
        for sc in scales:
            try:
                check_shape(cfg.shapes[name], cfg.leader.r0_m)
                f = cfg.formation
                check_scale(sc, cfg.leader.r0_m, cfg.leader.r0_min_m, f.scale_min, f.scale_max)
            except FormationError:
                continue
            out.append(Configuration(name, sc, body_of(cfg, cfg.shapes[name], sc, end_on), f"{name} at scale {sc:g}",
                                     body_of(cfg, cfg.shapes[name], sc, False)))
    rest = sorted((c for c in out if c != orig), key=lambda c: -c.body_m)
    return (orig, *rest)


def adapt_init(configs: Sequence[Configuration], t_s: float = 0.0, shape: str | None = None,
               scale: float | None = None) -> AdaptState:
    """In force: the configuration of (shape, scale) when one matches (a resumed mission), else the original."""
    active = next((c for c in configs if c.shape == shape and abs(c.scale - (scale or 0.0)) < 1e-9), configs[0])
    return AdaptState(active, active, t_s - 1e9)


def _ahead(xy: tuple[float, float], waypoints: Sequence[tuple[float, float]],
           length_m: float) -> list[tuple[float, float]]:
    """The route from xy along the waypoints, cut at length_m: a polyline starting at xy."""
    pts = [xy]
    left = length_m
    for q in waypoints:
        p = pts[-1]
        d = math.hypot(q[0] - p[0], q[1] - p[1])
        if d >= left:
            if d > 0.0:
                f = left / d
                pts.append((p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])))
            break
        pts.append((float(q[0]), float(q[1])))
        left -= d
    return pts


def fits(body_m: float, polyline: Sequence[tuple[float, float]], static: np.ndarray, inflation_m: float) -> bool:
    """Whether a body of radius body_m keeps inflation_m from every static obstacle (K, >=3) along the polyline."""
    if len(static) == 0:
        return True
    centres = static[:, :2]
    radii = static[:, 2] + body_m + inflation_m
    here = np.hypot(centres[:, 0] - polyline[0][0], centres[:, 1] - polyline[0][1])
    if np.any(here < radii):
        return False
    for p, q in itertools.pairwise(polyline):
        if not segments_clear(np.asarray(p, dtype=float), np.asarray([q], dtype=float), centres, radii)[0]:
            return False
    return True


def adapt_decide(st: AdaptState, configs: Sequence[Configuration], xy: tuple[float, float],
                 waypoints: Sequence[tuple[float, float]], static: np.ndarray, inflation_m: float,
                 lookahead_m: float, hold_s: float, t_s: float) -> tuple[AdaptState, str]:
    """The configuration for the route ahead; returns the state and the decision (text, "" when unchanged)."""
    ahead = _ahead(xy, waypoints, lookahead_m)
    far = _ahead(xy, waypoints, 2.0 * lookahead_m)
    if fits(st.active.body_m, ahead, static, inflation_m):
        # growing: the larger configuration must fit twice the look-ahead (hysteresis), after the hold
        if t_s - st.changed_t_s < hold_s:
            return st, ""
        # and here, with room for the old shape's whole extent too (a column's tail may still be in the passage)
        here = [xy]
        want = next((c for c in configs if c.body_m > st.active.body_m and fits(c.body_m, far, static, inflation_m)
                     and fits(max(c.body_m, st.active.disk_m), here, static, inflation_m)), None)
        if want is None or configs.index(want) > configs.index(st.active) and st.active in configs:
            return st, ""
    else:
        # shrinking, at once: to what fits twice the look-ahead, so one change does for the passage
        want = next((c for c in configs if fits(c.body_m, far, static, inflation_m)), None)
        if want is None:
            want = next((c for c in configs if fits(c.body_m, ahead, static, inflation_m)), None)
        if want is None:
            want = min(configs, key=lambda c: c.body_m)
    if want == st.active:
        return st, ""
    growing = want.body_m > st.active.body_m
    why = (f"t={t_s:.1f} s: formation {'restored to' if want == configs[0] else 'reshaped to'} {want.label} "
           f"(body {want.body_m:.1f} m): "
           f"{'the water ahead is open' if growing else 'the passage ahead is narrower than '}"
           + ("" if growing else f"{st.active.label} (body {st.active.body_m:.1f} m)"))
    return AdaptState(want, st.active, t_s), why


def note(st: AdaptState | None, configs: Sequence[Configuration]) -> str:
    """One short line for the operator's status: the configuration in force when it is not the original."""
    if st is None or not configs or st.active == configs[0]:
        return ""
    return f"adapted: {st.active.label} since t={st.changed_t_s:.0f} s"


def dwa_body_m(st: AdaptState, body_now_m: float, settle_s: float, t_s: float) -> float:
    """The DWA's body while a change settles: the larger of the old and the new (m)."""
    if t_s - st.changed_t_s < settle_s and st.previous.shape != st.active.shape:
        return max(body_now_m, st.previous.body_m)
    return body_now_m
