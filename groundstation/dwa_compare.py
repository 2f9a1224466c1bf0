"""Experiment 4.5: the original (eq. 20) against the improved (eq. 21) evaluation.

One vessel (or the formation as one vessel) driven as a unicycle by the DWA
commands, eq. (15) at the planning period: the command is applied exactly,
it already respects the dynamic window.  Either the bare DWA toward the goal
(the paper's comparison, ``use_route=False``) or the full navigator.

``compare_evaluations`` runs both evaluations on one scenario and on seeded
random obstacle fields and returns the figures; ``format_comparison`` turns
them into the fixed text the benchmark and the CLI print.
"""
from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field

import numpy as np

from planner.dwa import DwaParams, DwaState, dwa_plan
from planner.navigator import nav_init, nav_step

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class CompareScenario:
    """Start, goal and static obstacles (K, 5) for one vessel of body_radius_m (fleet frame, m)."""

    name: str
    start: DwaState
    goal_xy: tuple[float, float]
    obstacles: np.ndarray
    body_radius_m: float = 1.0
    rim_radius_m: float = 0.0
    rim_speed_limit_m_s: float = 2.0
    time_limit_s: float = 200.0


@dataclass(frozen=True)
class FieldSpec:
    """Random obstacle fields between start (0, 0) and goal (goal_m, goal_m)."""

    count: int = 15
    goal_m: float = 50.0
    radius_min_m: float = 1.0
    radius_max_m: float = 3.0
    keep_out_m: float = 4.0   # free water around start and goal beyond body and obstacle radius


@dataclass(frozen=True)
class RunMetrics:
    """One rollout. time_to_goal_s is nan when not reached; failure is '' on success.

    path_xy: (M, 2) positions (x north, y east, m) from the start, one per planning period.
    """

    reached: bool
    time_to_goal_s: float
    path_length_m: float
    min_clearance_m: float
    reversals: int
    failure: str
    path_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), compare=False, repr=False)


@dataclass(frozen=True)
class EvaluationSummary:
    """One evaluation over the random fields; means over the seeds both evaluations reached."""

    evaluation: str
    runs: int
    failures: int
    mean_path_length_m: float
    mean_time_to_goal_s: float
    min_clearance_m: float
    mean_reversals: float


@dataclass(frozen=True)
class CompareReport:
    scenario: str
    single: dict[str, RunMetrics]
    fields: dict[str, EvaluationSummary]
    seeds: int
    both_reached: int


def paper_like_scenario() -> CompareScenario:
    """A 4.5-like field: one vessel from (0, 0) heading north-east to (50, 50) through six circles."""
    obstacles = np.array([
        [12.0, 10.0, 2.0, 0.0, 0.0],
        [20.0, 22.0, 3.0, 0.0, 0.0],
        [30.0, 26.0, 2.0, 0.0, 0.0],
        [26.0, 38.0, 2.5, 0.0, 0.0],
        [38.0, 40.0, 2.0, 0.0, 0.0],
        [42.0, 30.0, 1.5, 0.0, 0.0],
    ])
    return CompareScenario("paper_like", DwaState(0.0, 0.0, math.pi / 4.0, 0.0, 0.0), (50.0, 50.0), obstacles)


def random_field(seed: int, spec: FieldSpec, body_radius_m: float = 1.0) -> CompareScenario:
    """Seeded obstacle field in the square between start and goal, none near either."""
    rng = np.random.default_rng(seed)
    start = np.array([0.0, 0.0])
    goal = np.array([spec.goal_m, spec.goal_m])
    rows: list[list[float]] = []
    tries = 0
    while len(rows) < spec.count and tries < 100 * spec.count:
        tries += 1
        c = rng.uniform(0.0, spec.goal_m, 2)
        r = float(rng.uniform(spec.radius_min_m, spec.radius_max_m))
        free = r + body_radius_m + spec.keep_out_m
        if np.hypot(*(c - start)) < free or np.hypot(*(c - goal)) < free:
            continue
        rows.append([float(c[0]), float(c[1]), r, 0.0, 0.0])
    yaw = math.atan2(goal[1] - start[1], goal[0] - start[0])
    return CompareScenario(f"field_{seed}", DwaState(0.0, 0.0, yaw, 0.0, 0.0),
                           (float(goal[0]), float(goal[1])), np.array(rows).reshape(-1, 5), body_radius_m)


def simulate(scenario: CompareScenario, params: DwaParams, use_route: bool = False) -> RunMetrics:
    """Unicycle rollout of the DWA (or navigator) commands until the goal, a collision or the time limit."""
    sc = scenario
    p = params
    dt = p.plan_period_s
    st = sc.start
    obs = sc.obstacles
    nav = nav_init(st, sc.goal_xy, obs, sc.body_radius_m, p) if use_route else None
    steps = int(math.ceil(sc.time_limit_s / dt))
    length = 0.0
    min_c = math.inf
    last_sign = 0
    reversals = 0
    path = [(st.x_m, st.y_m)]

    def done(reached: bool, t_s: float, failure: str) -> RunMetrics:
        return RunMetrics(reached, t_s, length, min_c, reversals, failure, np.array(path))

    for k in range(steps):
        t = k * dt
        if math.hypot(sc.goal_xy[0] - st.x_m, sc.goal_xy[1] - st.y_m) <= p.goal_tolerance_m:
            return done(True, t, "")
        if nav is not None:
            nav, out = nav_step(nav, st, sc.goal_xy, obs, sc.body_radius_m, sc.rim_radius_m,
                                sc.rim_speed_limit_m_s, p, t)
            if out.status == "unreachable":
                return done(False, math.nan, "unreachable: " + out.reason)
            v, w = out.speed_m_s, out.yaw_rate_rad_s
        else:
            res = dwa_plan(st, sc.goal_xy, obs, sc.body_radius_m, sc.rim_radius_m, sc.rim_speed_limit_m_s, p)
            v, w = res.speed_m_s, res.yaw_rate_rad_s
        sign = 1 if w > p.turn_deadband_rad_s else -1 if w < -p.turn_deadband_rad_s else 0
        if sign != 0:
            reversals += 1 if last_sign not in (0, sign) else 0
            last_sign = sign
        x = st.x_m + v * dt * math.cos(st.yaw_rad)
        y = st.y_m + v * dt * math.sin(st.yaw_rad)
        length += v * dt
        st = DwaState(x, y, st.yaw_rad + w * dt, v, w)
        path.append((x, y))
        if len(obs):
            ox = obs[:, 0] + obs[:, 3] * (t + dt)
            oy = obs[:, 1] + obs[:, 4] * (t + dt)
            c = float((np.hypot(ox - x, oy - y) - obs[:, 2] - sc.body_radius_m).min())
            min_c = min(min_c, c)
            if c < 0.0:
                return done(False, math.nan, f"collision at t={t + dt:.1f} s")
    return done(False, math.nan, f"not at the goal after {sc.time_limit_s:.0f} s")


def compare_evaluations(scenario: CompareScenario, params: DwaParams, seeds: int = 20,
                        field: FieldSpec = FieldSpec(), use_route: bool = False,
                        first_seed: int = 0) -> CompareReport:
    """Both evaluations on ``scenario`` and on ``seeds`` random fields (seeds first_seed...)."""
    evals = ("original", "improved")
    variants = {e: dataclasses.replace(params, evaluation=e) for e in evals}
    single = {e: simulate(scenario, variants[e], use_route) for e in evals}
    runs: dict[str, list[RunMetrics]] = {e: [] for e in evals}
    for s in range(first_seed, first_seed + seeds):
        sc = random_field(s, field, scenario.body_radius_m)
        for e in evals:
            runs[e].append(simulate(sc, variants[e], use_route))
    both = [i for i in range(seeds) if all(runs[e][i].reached for e in evals)]
    summaries = {}
    for e in evals:
        rs = runs[e]
        summaries[e] = EvaluationSummary(
            e, seeds, sum(1 for r in rs if not r.reached),
            float(np.mean([rs[i].path_length_m for i in both])) if both else math.nan,
            float(np.mean([rs[i].time_to_goal_s for i in both])) if both else math.nan,
            float(min((r.min_clearance_m for r in rs), default=math.nan)),
            float(np.mean([r.reversals for r in rs])) if rs else math.nan)
    return CompareReport(scenario.name, single, summaries, seeds, len(both))


def format_comparison(report: CompareReport) -> list[str]:
    """Fixed-format lines of a CompareReport."""
    lines = [f"dwa_compare scenario={report.scenario}"]
    for e, r in report.single.items():
        lines.append(f"  {e:9s} reached={r.reached} time_to_goal_s={r.time_to_goal_s:.1f} "
                     f"path_length_m={r.path_length_m:.1f} min_clearance_m={r.min_clearance_m:.2f} "
                     f"turn_reversals={r.reversals}" + (f" failure={r.failure!r}" if r.failure else ""))
    lines.append(f"dwa_compare random_fields seeds={report.seeds} (means over the {report.both_reached} "
                 f"both reached)")
    for e, s in report.fields.items():
        lines.append(f"  {e:9s} failures={s.failures}/{s.runs} mean_path_length_m={s.mean_path_length_m:.1f} "
                     f"mean_time_to_goal_s={s.mean_time_to_goal_s:.1f} min_clearance_m={s.min_clearance_m:.2f} "
                     f"mean_turn_reversals={s.mean_reversals:.1f}")
    return lines
