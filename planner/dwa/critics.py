"""The evaluation terms (eqs. 20-21), each a named critic as Nav2's DWB critics are, and their weighted sum.

A critic turns every sample's trajectory into a raw term (higher is better), has a weight (alpha, beta or
gamma) and a span floor for the normalisation sigma.  The goal critic is chosen by table from
params.evaluation: goal distance (eq. 21, "improved") or heading (eq. 20, "original"); clearance and
velocity score in both.  Decisions the paper leaves open:

- sigma: min-max normalisation of each term over the admissible samples, its span floored at a physical
  scale (goal_span_floor_m, heading_span_floor_rad, clearance_span_floor_m; the velocity term's floor is
  the window's nominal speed width).  Not "each term divided by its sum": that makes a term's weight
  depend on its offset (a goal distance of 70 m varying by 1 m would weigh ~1/70 of the velocity term).
  The floor: pure min-max blows a 5 mm clearance difference, when an obstacle just enters range, up to
  full weight, and the reference stopped in open water.  A term flat over the window (all clearances
  saturated, one speed) adds 0.
- the clearance term is c - inflation_m (times margin_gain below 0), so a grazing path scores worse than
  one that keeps the margin.
- goal distance (eq. 21) = distance from the trajectory's end point to the goal (the closest point along
  it is flat once heading away and cannot steer back), or its closest approach when that is within the
  goal tolerance (it arrives; else the end point makes it slow down to end on the goal).  Heading
  (eq. 20) = pi - |bearing to the goal from the end point - end yaw|, or pi when the trajectory arrives.
- turn side (the oscillation guard): a sample turning against prefer_turn_sign, beyond the dead band,
  loses reversal_penalty after normalisation.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from planner.dwa.params import DwaParams
from planner.dwa.rollout import Trajectories

# A term whose spread over the window is below this is flat: it contributes 0.
_FLAT_EPS = 1e-9


@dataclass(frozen=True)
class Samples:
    """What the critics see: each sample's command (S,) (m/s, rad/s cw +) and its rolled-out trajectory."""

    speed_m_s: np.ndarray
    yaw_rate_rad_s: np.ndarray
    trajectories: Trajectories


@dataclass(frozen=True)
class Critic:
    """One evaluation term: its raw value per sample (S,), higher is better; its weight; its sigma floor."""

    name: str
    term: Callable[[Samples, DwaParams], np.ndarray]
    weight: Callable[[DwaParams], float]
    span_floor: Callable[[DwaParams], float]


def _wrap_pi(a: np.ndarray) -> np.ndarray:
    """Wrap to (-pi, pi], the same operations as usv_common.geometry.wrap_pi."""
    r = np.fmod(a + math.pi, 2.0 * math.pi)
    r = np.where(r <= 0.0, r + 2.0 * math.pi, r)
    return r - math.pi


def _arrivals(traj: Trajectories, p: DwaParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(end-point distance to the goal, closest approach, arrives) per sample (S,)."""
    d_end = np.sqrt(traj.end_x_m * traj.end_x_m + traj.end_y_m * traj.end_y_m)
    if traj.goal_min_m is None:
        return d_end, d_end, np.zeros(len(d_end), dtype=bool)
    return d_end, traj.goal_min_m, traj.goal_min_m <= p.goal_tolerance_m


def goal_distance_term(s: Samples, p: DwaParams) -> np.ndarray:
    """Eq. (21): minus the distance to the goal (m), the closest approach if it arrives, else the end point."""
    d_end, d_min, arrives = _arrivals(s.trajectories, p)
    return -np.where(arrives, d_min, d_end)


def heading_term(s: Samples, p: DwaParams) -> np.ndarray:
    """Eq. (20): pi - |bearing to the goal from the end point - end yaw| (rad), pi if it arrives."""
    traj = s.trajectories
    _, _, arrives = _arrivals(traj, p)
    bearing = np.arctan2(-traj.end_y_m, -traj.end_x_m)
    return np.where(arrives, math.pi, math.pi - np.abs(_wrap_pi(bearing - traj.yaw_end_rad)))


def clearance_term(s: Samples, p: DwaParams) -> np.ndarray:
    """dist() of eqs. 20-21 (m): clearance beyond the inflation margin, margin_gain times steeper inside it."""
    excess = s.trajectories.clearance_m - p.inflation_m
    dist: np.ndarray = np.where(excess < 0.0, p.margin_gain * excess, excess)
    return dist


def velocity_term(s: Samples, p: DwaParams) -> np.ndarray:
    """vel() of eqs. 20-21 (m/s): the sample's speed."""
    return np.array(s.speed_m_s, copy=True)


GOAL_DISTANCE = Critic("goal_distance", goal_distance_term, lambda p: p.alpha, lambda p: p.goal_span_floor_m)
HEADING = Critic("heading", heading_term, lambda p: p.alpha, lambda p: p.heading_span_floor_rad)
CLEARANCE = Critic("clearance", clearance_term, lambda p: p.beta, lambda p: p.clearance_span_floor_m)
VELOCITY = Critic("velocity", velocity_term, lambda p: p.gamma, lambda p: p.velocity_span_floor_m_s())

# params.evaluation -> the goal critic (every name of EVALUATIONS has one)
GOAL_CRITICS: dict[str, Critic] = {"improved": GOAL_DISTANCE, "original": HEADING}


def critics_for(p: DwaParams) -> tuple[Critic, Critic, Critic]:
    """The critics of eq. (21) or (20): (goal, clearance, velocity)."""
    return GOAL_CRITICS[p.evaluation], CLEARANCE, VELOCITY


def against_turn_side(s: Samples, prefer_turn_sign: int, p: DwaParams) -> np.ndarray:
    """The oscillation guard: True (S,) where a sample turns against prefer_turn_sign beyond the dead band."""
    w = s.yaw_rate_rad_s
    if prefer_turn_sign == 0:
        return np.zeros(len(w), dtype=bool)
    return w * prefer_turn_sign < -p.turn_deadband_rad_s


def normalise(term: np.ndarray, mask: np.ndarray, floor: float) -> np.ndarray:
    """Min-max over the admissible samples (mask), the span floored at floor; 0 where flat or not admissible.

    Shape (S,).
    """
    vals = term[mask]
    lo = float(vals.min())
    hi = float(vals.max())
    span = hi - lo
    if span <= _FLAT_EPS:
        return np.zeros_like(term)
    return np.where(mask, (term - lo) / max(span, floor), 0.0)


def weighted_sum(critics: Sequence[Critic], terms: Sequence[np.ndarray], admissible: np.ndarray,
                 against: np.ndarray, p: DwaParams) -> np.ndarray:
    """Sum over the critics of weight * sigma(term), in the critics' order, less the turn-side penalty. (S,).

    admissible must hold at least one sample (the span of each term is taken over them).
    """
    parts = [c.weight(p) * normalise(t, admissible, c.span_floor(p)) for c, t in zip(critics, terms, strict=True)]
    total = parts[0]
    for part in parts[1:]:
        total = total + part
    return total - p.reversal_penalty * against
