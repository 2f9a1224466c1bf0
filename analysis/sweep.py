"""Seed sweeps of the lockstep simulator on several processes.

Each job is (scenario file, setting, parameter overrides, seed); a worker
loads the file itself, runs the lockstep and returns the metrics, so only
small dicts cross process boundaries.  Results come back in job order, and
every metric but the wall-time ones is the same as a serial run's (the
lockstep is deterministic per seed).  ``jobs=1`` runs in this process.

Overrides are ``{group: {key: value}}`` applied over the file's parameters
and validated like the file's own (unknown key or out of range: ConfigError).
"""
from __future__ import annotations

import multiprocessing
import os
from dataclasses import dataclass, field, replace
from typing import Any
from collections.abc import Callable, Iterator, Mapping

from usv_common.errors import ConfigError


@dataclass(frozen=True)
class Job:
    """One lockstep run."""

    scenario: str
    seed: int
    setting: str | None = None
    overrides: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    tag: Any = None      # the caller's label, returned with the metrics


def apply_overrides(sc: Any, overrides: Mapping[str, Mapping[str, Any]]) -> Any:
    """The scenario with parameter groups overridden (validated as a file's would be)."""
    from groundstation.scenario import PARAM_GROUPS
    from usv_common.params import build

    if not overrides:
        return sc
    params = sc.params
    for group, values in overrides.items():
        if group not in PARAM_GROUPS:
            raise ConfigError("<overrides>", f"params.{group}",
                              f"unknown parameter group (allowed: {', '.join(PARAM_GROUPS)})")
        params = replace(params, **{group: build(PARAM_GROUPS[group], values, "<overrides>", f"params.{group}",
                                                base=getattr(params, group))})
    return replace(sc, params=params)


def run_job(job: Job) -> dict[str, Any]:
    """Run one job; the metrics, with the job's tag added."""
    from simulation.lockstep import simulate
    from analysis.metrics import compute_metrics
    from groundstation.scenario import load_scenario

    sc = apply_overrides(load_scenario(job.scenario, job.setting), job.overrides)
    rec = simulate(sc, job.seed)
    m = compute_metrics(rec)
    m["tag"] = job.tag
    return m


def default_jobs() -> int:
    """Every core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def run_jobs(jobs: list[Job], workers: int | None = None,
             progress: Callable[[int, int, dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Run every job on `workers` processes (default: every core); metrics in job order."""
    n = default_jobs() if workers is None else workers
    if n < 1:
        raise ValueError(f"workers must be >= 1, got {n}")
    results: list[dict[str, Any]] = []

    def collect(it: Iterator[dict[str, Any]]) -> None:
        for k, m in enumerate(it):
            results.append(m)
            if progress is not None:
                progress(k + 1, len(jobs), m)

    if n == 1 or len(jobs) <= 1:
        collect(run_job(j) for j in jobs)
        return results
    # fork where there is one: workers start at once and share the imported modules
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    with multiprocessing.get_context(method).Pool(min(n, len(jobs))) as pool:
        collect(pool.imap(run_job, jobs))
    return results
