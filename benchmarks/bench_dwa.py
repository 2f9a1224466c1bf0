"""DWA speed and the 4.5 comparison. Prints; not a test. Run: python benchmarks/bench_dwa.py

1. dwa_speedup_vs_loop: on the 4.6 state mid-course (where the formation
   passes the obstacle), the same params and sample grid, the vectorised
   planner against the per-sample loop reference, both timed in this run.
2. dwa_plan_time: >= 2,000 samples, 3 s horizon at 0.1 s, 50 obstacles spread
   over 100 m x 100 m, states drawn across the field: median and p95.
3. dwa_compare: the original (eq. 20) against the improved (eq. 21)
   evaluation, bare DWA (the paper's 4.5) and through the navigator.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.dwa import DwaParams, DwaState, dwa_plan  # noqa: E402
from simulation.dwa_compare import compare_evaluations, format_comparison, paper_like_scenario  # noqa: E402
from simulation.dwa_reference import dwa_plan_loop  # noqa: E402
from planner.navigator import nav_init, nav_step  # noqa: E402

BODY_M = 5.0 + 0.5 + 0.5      # 4.6: slots 5 m out, hull 0.5 m, margin 0.5 m
RIM_M = 5.0
RIM_SPEED_M_S = 2.0
OBSTACLE_4_6 = np.array([[20.0, 20.0, 4.0, 0.0, 0.0]])
GOAL_4_6 = (50.0, 50.0)


def _timed_ms(fn, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1e3)
    return out


def mid_course_state(params: DwaParams) -> tuple[DwaState, tuple[float, float]]:
    """The 4.6 run's state (and subgoal) where its clearance to the obstacle is smallest."""
    st = DwaState(0.0, 0.0, math.pi / 4, 0.0, 0.0)
    nav = nav_init(st, GOAL_4_6, OBSTACLE_4_6, BODY_M, params)
    best = (math.inf, st, GOAL_4_6)
    dt = params.plan_period_s
    for k in range(1500):
        nav, out = nav_step(nav, st, GOAL_4_6, OBSTACLE_4_6, BODY_M, RIM_M, RIM_SPEED_M_S, params, k * dt)
        if out.status != "moving":
            break
        if out.dwa.min_clearance_m < best[0]:
            best = (out.dwa.min_clearance_m, st, out.subgoal_xy)
        v, w = out.speed_m_s, out.yaw_rate_rad_s
        st = DwaState(st.x_m + v * dt * math.cos(st.yaw_rad), st.y_m + v * dt * math.sin(st.yaw_rad),
                      st.yaw_rad + w * dt, v, w)
    return best[1], best[2]


def bench_speedup(params: DwaParams) -> None:
    state, subgoal = mid_course_state(params)
    args = (state, subgoal, OBSTACLE_4_6, BODY_M, RIM_M, RIM_SPEED_M_S, params)
    a, b = dwa_plan(*args), dwa_plan_loop(*args)
    same = (a.speed_m_s, a.yaw_rate_rad_s) == (b.speed_m_s, b.yaw_rate_rad_s)
    # Interleaved, so both see the same load on a shared machine.
    vec: list[float] = []
    loop: list[float] = []
    for _ in range(20):
        vec += _timed_ms(lambda: dwa_plan(*args), 20)
        loop += _timed_ms(lambda: dwa_plan_loop(*args), 1)
    mv, ml = statistics.median(vec), statistics.median(loop)
    print(f"dwa_speedup_vs_loop: {ml / mv:.1f}x (vectorised median {mv:.2f} ms, loop median {ml:.1f} ms, "
          f"{a.samples} samples x {params.n_steps()} steps, 1 obstacle, same command: {same})")
    print(f"  state: x={state.x_m:.2f} y={state.y_m:.2f} yaw={state.yaw_rad:.3f} v={state.speed_m_s:.2f} "
          f"clearance={a.min_clearance_m:.2f} m, admissible {a.admissible}/{a.samples}")


def _field(rng: np.random.Generator, count: int, half_m: float) -> np.ndarray:
    return np.column_stack([rng.uniform(-half_m, half_m, count), rng.uniform(-half_m, half_m, count),
                            rng.uniform(0.5, 3.0, count), np.zeros(count), np.zeros(count)])


def bench_plan_time(seed: int = 1) -> None:
    p = DwaParams(v_samples=41, omega_samples=51, horizon_s=3.0, step_s=0.1)
    rng = np.random.default_rng(seed)
    obs = _field(rng, 50, 50.0)
    states = [DwaState(float(rng.uniform(-40, 40)), float(rng.uniform(-40, 40)), float(rng.uniform(-3, 3)),
                       float(rng.uniform(0.3, 1.5)), float(rng.uniform(-0.2, 0.2))) for _ in range(300)]
    times = []
    near = []
    for st in states:
        goal = (float(rng.uniform(-50, 50)), float(rng.uniform(-50, 50)))
        t0 = time.perf_counter()
        dwa_plan(st, goal, obs, BODY_M, RIM_M, RIM_SPEED_M_S, p)
        times.append((time.perf_counter() - t0) * 1e3)
        d = np.hypot(obs[:, 0] - st.x_m, obs[:, 1] - st.y_m) - obs[:, 2]
        near.append(int(np.sum(d <= 1.5 * p.horizon_s + BODY_M + p.saturation_m())))
    q = np.percentile(times, [50, 95])
    print(f"dwa_plan_time: median {q[0]:.2f} ms, p95 {q[1]:.2f} ms ({p.v_samples * p.omega_samples} samples, "
          f"{p.n_steps()} steps, 50 obstacles over 100 m x 100 m, {len(states)} states; "
          f"obstacles within reach per plan: median {int(np.median(near))}, max {max(near)})")
    # Worst case: all 50 within reach (a dense cluster around the reference).
    dense = _field(rng, 50, 12.0)
    dense[np.hypot(dense[:, 0], dense[:, 1]) < dense[:, 2] + BODY_M + 0.5, :2] += 25.0
    st = DwaState(0.0, 0.0, 0.0, 1.0, 0.0)
    t = _timed_ms(lambda: dwa_plan(st, (40.0, 0.0), dense, 2.0, RIM_M, RIM_SPEED_M_S, p), 50)
    print(f"  dense worst case (all 50 within reach): median {statistics.median(t):.2f} ms")


def bench_compare(params: DwaParams, seeds: int) -> None:
    for use_route in (False, True):
        t0 = time.perf_counter()
        rep = compare_evaluations(paper_like_scenario(), params, seeds=seeds, use_route=use_route)
        label = "navigator (route + DWA)" if use_route else "bare DWA (paper 4.5)"
        print(f"dwa_compare mode: {label} ({time.perf_counter() - t0:.0f} s)")
        for line in format_comparison(rep):
            print("  " + line)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="random obstacle fields for the comparison")
    ap.add_argument("--skip-compare", action="store_true", help="only the timing figures")
    args = ap.parse_args(argv)
    p = DwaParams()
    bench_speedup(p)
    bench_plan_time()
    if not args.skip_compare:
        bench_compare(p, args.seeds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
