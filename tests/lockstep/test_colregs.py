"""The metrics' encounters of a head-on mission run whole in the lockstep, with the rules and without."""
import pytest
import yaml

from analysis.metrics import compute_metrics
from groundstation.scenario import load_scenario
from planner.colregs import HEAD_ON
from simulation.lockstep import simulate
from tests.helpers.scenario import SC


@pytest.mark.parametrize("rules, compliant, side", [(True, True, "port"), (False, False, "starboard")])
def test_metrics_encounters_of_a_head_on(tmp_path, rules, compliant, side):
    doc = yaml.safe_load((SC / "colregs_head_on.yaml").read_text())
    doc["params"] = {"colregs": {"enabled": rules}}
    p = tmp_path / "h.yaml"
    p.write_text(yaml.safe_dump(doc))
    (e,) = compute_metrics(simulate(load_scenario(p)))["encounters"]
    assert set(e) == {"obstacle", "situation", "passed_side", "cpa_m", "compliant"}
    assert (e["obstacle"], e["situation"], e["passed_side"], e["compliant"]) == (0, HEAD_ON, side, compliant)
    assert e["cpa_m"] >= 1.0
