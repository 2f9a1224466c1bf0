"""Bad configuration is refused before anything runs, naming file, key and allowed range."""
from pathlib import Path

import pytest

from usv_cli.main import main
from groundstation.scenario import load_scenario
from usv_common.errors import ConfigError
from tests.helpers.scenario import GOOD, scenario_with

SCENARIOS = sorted((Path(__file__).resolve().parents[2] / "config" / "scenarios").glob("*.yaml"))


def write(tmp_path, text):
    p = tmp_path / "s.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_every_shipped_scenario_loads(path):
    load_scenario(path)


def test_minimal_scenario_loads_with_defaults(tmp_path):
    sc = load_scenario(write(tmp_path, GOOD))
    assert sc.vessels == 3 and sc.setting == "default" and sc.params.leader.r0_m == 5.0


@pytest.mark.parametrize("extra, key, words", [
    ("params: {leader: {c3: 1}}", "params.leader.c3", "unknown key"),
    ("params: {leader: {c1: -1}}", "params.leader.c1", "out of range"),
    ("params: {leader: {c1: fast}}", "params.leader.c1", "expected a number"),
    ("params: {leader: {eta: .nan}}", "params.leader.eta", "finite"),
    ("params: {tracking: {velocity_feedforward: 1}}", "params.tracking.velocity_feedforward", "true or false"),
    ("params: {vessle: {}}", "params.vessle", "unknown parameter group"),
    ("params: {dwa: {evaluation: best}}", "params.dwa.evaluation", "one of"),
    ("params: {hull: {max_speed_m_s: 100}}", "params.hull.max_speed_m_s", "out of range"),
    ("colour: red", "colour", "unknown key"),
    ("setting: literal", "setting", "expected one of"),
    ("params: {leader: {r0_m: 8.0}}", "formation.shapes.triangle", "eq. 11"),
    ("schedule: [{t_s: 10, scale: 0.5}]", "schedule[0].scale", "hull-safety floor"),
    ("schedule: [{t_s: 10, shape: circle}]", "schedule[0].shape", "unknown shape"),
    ("schedule: [{t_s: 10}]", "schedule[0]", "exactly one"),
    ("obstacles: [{x_m: 1, y_m: 2}]", "obstacles[0].radius_m", "missing"),
])
def test_refusals_name_the_key(tmp_path, extra, key, words):
    with pytest.raises(ConfigError) as err:
        load_scenario(write(tmp_path, GOOD + extra + "\n"))
    assert err.value.key == key
    assert words in str(err.value)
    assert str(tmp_path / "s.yaml") in str(err.value)


def test_wrong_vessel_count_refused(tmp_path):
    text = scenario_with(GOOD, add={"vessels.count": 4})
    with pytest.raises(ConfigError, match="vessels.count"):
        load_scenario(write(tmp_path, text))


def test_yaml_syntax_error_names_the_line(tmp_path):
    with pytest.raises(ConfigError, match="YAML syntax error at line 3"):
        load_scenario(write(tmp_path, "duration_s: 10\nformation: [unclosed\n"))


def test_missing_file_refused(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_scenario(tmp_path / "nope.yaml")


def test_cli_exits_2_with_the_reason(tmp_path, capsys):
    p = write(tmp_path, GOOD + "params: {leader: {c1: 99}}\n")
    assert main(["simulate", str(p)]) == 2
    err = capsys.readouterr().err
    assert "params.leader.c1" in err and "[0.0, 10.0]" in err


def test_cli_bad_usage_exits_2(capsys):
    assert main(["simulate"]) == 2
    assert main(["simulate", "x.yaml", "--seeds", "9-3"]) == 2


def test_paper_setting_turns_the_additions_off(tmp_path):
    sc = load_scenario(write(tmp_path, GOOD), setting="paper")
    assert not sc.params.leader.hull_repulsion and sc.params.leader.leash_m == 0.0
    assert not sc.params.tracking.velocity_feedforward and not sc.params.safety.enabled
    # the file's own overrides still apply on top of the setting
    sc2 = load_scenario(write(tmp_path, GOOD + "setting: paper\nparams: {leader: {leash_m: 2.0}}\n"))
    assert sc2.params.leader.leash_m == 2.0


def test_config_readme_lists_every_parameter_as_the_code_declares_it():
    from usv_cli.main import params_markdown
    readme = (Path(__file__).resolve().parents[2] / "config" / "README.md").read_text()
    assert params_markdown().strip() in readme, "config/README.md is stale: regenerate with `usv-gs params`"


def test_compare_needs_a_goal_path(tmp_path):
    with pytest.raises(ConfigError, match="goal path"):
        load_scenario(write(tmp_path, GOOD + "compare: {use_route: false}\n"))


