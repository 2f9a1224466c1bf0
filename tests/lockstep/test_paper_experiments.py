"""The paper's section 4 experiments in the lockstep simulator: the issue's acceptance bars."""

import numpy as np
import pytest

from simulation.lockstep import simulate
from analysis.metrics import compute_metrics
from groundstation.scenario import load_scenario
from tests.helpers.scenario import SC, write_scenario


def metrics(name, setting=None, seed=None):
    return compute_metrics(simulate(load_scenario(SC / f"{name}.yaml", setting), seed))


def test_three_line_forms_the_arrowhead():
    m = metrics("three_line")
    assert m["time_to_form_s"] is not None and m["time_to_form_s"] <= 100.0
    assert m["formation_error_m"]["max"] <= 0.1
    np.testing.assert_allclose(sorted(m["final_distances_m"].values()), [7.0711, 7.0711, 10.0], atol=0.1)


def test_three_curve_default_keeps_the_shape_on_the_curve():
    m = metrics("three_curve")
    assert m["formation_error_m"]["max"] <= 0.2


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_four_square_every_hull_5m_from_the_reference(seed):
    m = metrics("four_square", seed=seed)
    assert m["reference_distance_error_m"] is not None and m["reference_distance_error_m"] <= 0.1


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_six_triangle_distances_to_the_reference(seed):
    m = metrics("six_triangle", seed=seed)
    assert m["reference_distance_error_m"] is not None and m["reference_distance_error_m"] <= 0.15


@pytest.mark.parametrize("name", ["shape_change", "scaling"])
def test_changes_settle_within_60s_and_hulls_keep_apart(name):
    m = metrics(name)
    assert len(m["settle_times_s"]) == 2
    assert all(s is not None and s <= 60.0 for s in m["settle_times_s"]), m["settle_times_s"]
    assert m["min_separation_m"] >= 2.0
    assert not m["schedule_refusals"]


def test_scaling_reaches_07_design_distances():
    sc = load_scenario(SC / "scaling.yaml")
    rec = simulate(sc)
    k = np.searchsorted(rec.t_s, 260.0)          # after the shrink has settled, before growing back
    h = rec.hull_xy[k]
    d = sorted(np.hypot(*(h[i] - h[j])) for i, j in ((0, 1), (0, 2), (1, 2)))
    np.testing.assert_allclose(d, [0.7 * np.sqrt(50), 0.7 * np.sqrt(50), 7.0], atol=0.1)


@pytest.mark.parametrize("name, bar", [("line_tracking", 0.1), ("circle_tracking", 0.3)])
def test_single_vessel_tracking(name, bar):
    m = metrics(name)
    assert m["tracking_error_m"]["rms"] is not None and m["tracking_error_m"]["rms"] <= bar


def test_hull_safety_over_100_random_starts():
    from analysis.sweep import Job, run_jobs
    for m in run_jobs([Job(str(SC / "three_line.yaml"), seed) for seed in range(100)]):
        seed = m["seed"]
        assert m["min_separation_m"] >= 2.5, f"seed {seed}: {m['min_separation_m']:.2f} m"
        assert m["time_to_form_s"] is not None and m["time_to_form_s"] <= 100.0, f"seed {seed}"
        assert m["formation_error_m"]["max"] <= 0.1, f"seed {seed}"


def test_paper_setting_trails_its_leader_by_u_over_k_rho():
    # note 2: v = K_rho rho leaves a trail of U / K_rho = 1 / 0.8 m on a line
    m = metrics("line_tracking", setting="paper")
    assert abs(m["tracking_error_m"]["rms"] - 1.25) < 0.05


def test_same_seed_same_run_and_different_seed_differs():
    sc = load_scenario(SC / "three_line.yaml")
    a, b, c = simulate(sc, 5), simulate(sc, 5), simulate(sc, 6)
    assert np.array_equal(a.hull_xy, b.hull_xy) and np.array_equal(a.cmd, b.cmd)
    assert not np.array_equal(a.hull_xy, c.hull_xy)


def test_noise_is_deterministic_with_the_seed(tmp_path):
    p = write_scenario(tmp_path / "noisy.yaml", SC / "three_line.yaml", duration_s=20,
                       add={"params.hull": {"position_noise_m": 0.1}})
    sc = load_scenario(p)
    assert np.array_equal(simulate(sc, 1).hull_xy, simulate(sc, 1).hull_xy)


def test_geofence_holds_the_vessels_that_leave_it(tmp_path):
    p = write_scenario(tmp_path / "fenced.yaml", SC / "three_line.yaml", duration_s=120,
                       add={"geofence": [[-60, -60], [-60, 60], [60, 60], [60, -60]]})
    rec = simulate(load_scenario(p))
    # every vessel crosses x = 60 m at some point and is then held: it stops within its braking distance
    assert np.nanmax(rec.hull_xy[:, :, 0]) < 60.0 + 4.0
    assert np.all(rec.cmd[-1, :, 0] == 0.0)
