"""Issue 15, items 7 and 11: hostile config files and connection strings are refused, quickly, in a line."""
from pathlib import Path

import pytest
import yaml

from usv_cli.main import main as gs_main
from groundstation.scenario import MAX_OBSTACLES, load_scenario
from onboard.cli import main as onboard_main
from onboard.config import MAX_VESSEL_INDEX, MAX_VESSELS, load_onboard
from onboard.inbox import GS_SYSID
from usv_common.connection import check_connection
from usv_common.errors import ConfigError
from usv_common.params import MAX_YAML_BYTES, brief, read_yaml
from tests.helpers.scenario import GOOD, scenario_with

ROOT = Path(__file__).resolve().parents[2]


def write(tmp_path: Path, text: str | bytes, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
    return p


def onboard_doc(**over: object) -> dict:
    doc = yaml.safe_load((ROOT / "config/deploy/onboard.example.yaml").read_text())
    doc.update(key_file=None, **over)
    return doc


# -------------------------------------------- item 7 (the billion laughs: tests/sitl/test_cli_processes.py)
@pytest.mark.parametrize("text, words", [
    ("x: &a 1\ny: *a\n", "anchors"),
    ("x: *a\n", "aliases"),
    ("base: &b {k: 1}\nother: {<<: *b}\n", "anchors"),
])
def test_anchors_and_aliases_are_refused(tmp_path, text, words):
    with pytest.raises(ConfigError, match=words):
        read_yaml(write(tmp_path, text))


def test_file_larger_than_the_cap_is_refused_unread(tmp_path):
    path = write(tmp_path, "# " + "x" * MAX_YAML_BYTES + "\n" + GOOD)
    with pytest.raises(ConfigError, match="larger than 1048576 bytes"):
        load_scenario(path)
    load_scenario(write(tmp_path, GOOD + "# " + "x" * (MAX_YAML_BYTES - len(GOOD) - 10) + "\n", "ok.yaml"))


def test_refusal_messages_quote_a_bounded_part_of_the_value(tmp_path):
    big = "name: [" + ", ".join(str(i) for i in range(100_000)) + "]\n" + GOOD
    with pytest.raises(ConfigError) as e:
        load_scenario(write(tmp_path, big))
    assert "expected a string" in str(e.value) and len(str(e.value)) < 300
    assert len(brief("y" * 10_000)) <= 120 and len(brief([[list(range(1000))] * 1000] * 1000)) <= 120


def test_nesting_deeper_than_the_cap_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="nested deeper"):
        read_yaml(write(tmp_path, "[" * 50_000))


# ---------------------------------------------------------------- item 11
def line_shape(n: int, spacing_m: float = 12.0) -> str:
    slots = ", ".join(f"[0, {spacing_m * (i - (n - 1) / 2):g}]" for i in range(n))
    return scenario_with(GOOD, remove=["formation.shapes.triangle"],
                         add={"formation.shapes.line": yaml.safe_load(f"[{slots}]")})


def test_fleet_size_is_capped_below_the_ground_stations_system_id(tmp_path):
    assert MAX_VESSELS == GS_SYSID - 1 and MAX_VESSEL_INDEX + 1 < GS_SYSID
    with pytest.raises(ConfigError, match=f"at most {MAX_VESSELS}"):
        load_scenario(write(tmp_path, line_shape(MAX_VESSELS + 1)))
    with pytest.raises(ConfigError, match="out of range"):
        load_scenario(write(tmp_path, scenario_with(line_shape(3), add={"vessels.count": 256})))
    assert load_scenario(write(tmp_path, line_shape(MAX_VESSELS))).vessels == MAX_VESSELS


@pytest.mark.parametrize("vessel, ok", [(0, True), (MAX_VESSEL_INDEX, True), (GS_SYSID - 1, False),
                                        (253, False), (-1, False)])
def test_onboard_vessel_may_not_take_the_ground_stations_system_id(tmp_path, vessel, ok):
    path = write(tmp_path, yaml.safe_dump(onboard_doc(vessel=vessel)))
    if ok:
        assert load_onboard(path).vessel == vessel
    else:
        with pytest.raises(ConfigError, match="vessel: expected an integer"):
            load_onboard(path)


def test_duplicate_keys_are_refused_with_the_key_and_lines(tmp_path):
    with pytest.raises(ConfigError, match=r"duplicate key 'duration_s' \(first at line 1\) at line 9"):
        load_scenario(write(tmp_path, GOOD + "duration_s: 5\n"))
    with pytest.raises(ConfigError, match="duplicate key 'x_m'"):
        read_yaml(write(tmp_path, "obstacles:\n  - {x_m: 1, y_m: 2, x_m: 3}\n"))


def test_non_utf8_file_is_refused_naming_the_file(tmp_path):
    path = write(tmp_path, GOOD.encode() + b"description: caf\xe9\n")
    with pytest.raises(ConfigError, match=r"s\.yaml: not UTF-8 text: byte 0xe9 at line 9"):
        load_scenario(path)
    assert gs_main(["simulate", str(path)]) == 2


def test_obstacle_count_is_capped(tmp_path):
    obs = "obstacles:\n" + "".join(f"  - {{x_m: {i}, y_m: 50, radius_m: 1}}\n" for i in range(MAX_OBSTACLES + 1))
    with pytest.raises(ConfigError, match=f"at most {MAX_OBSTACLES}"):
        load_scenario(write(tmp_path, GOOD + obs))


@pytest.mark.parametrize("text", ["udpout:999.1.1.1:1", "udpout:1.2.3:14600", "udpout:10.0.0.1:0",
                                  "udpout:10.0.0.1:65536", "udpout:10.0.0.1:-1", "udpout::14600",
                                  "udpout:bad_host!:14600", "udpout:-a.b:1", "tcp:10.0.0.1:14600",
                                  "udpout:10.0.0.1", "10.0.0.1:14600", "/dev/ttyS0,921600", ""])
def test_bad_fleet_connections_are_refused(tmp_path, text):
    path = write(tmp_path, yaml.safe_dump(onboard_doc(fleet=text)))
    with pytest.raises(ConfigError, match="fleet: "):
        load_onboard(path)


@pytest.mark.parametrize("text", ["udpout:192.168.50.1:14600", "udpin:0.0.0.0:14600", "udpout:gs.local:14600",
                                  "udpout:localhost:1"])
def test_good_fleet_connections_are_accepted(tmp_path, text):
    assert load_onboard(write(tmp_path, yaml.safe_dump(onboard_doc(fleet=text)))).fleet == text


@pytest.mark.parametrize("text, ok", [("/dev/serial0,921600", True), ("/dev/ttyACM0", True),
                                      ("tcp:127.0.0.1:5760", True), ("udpin:0.0.0.0:14550", True),
                                      ("udpout:300.0.0.1:14550", False), ("/dev/ttyS0,abc", False),
                                      ("/dev/ttyS0,0", False), ("nonsense", False)])
def test_vehicle_connections(tmp_path, text, ok):
    path = write(tmp_path, yaml.safe_dump(onboard_doc(vehicle=text)))
    if ok:
        assert load_onboard(path).vehicle == text
    else:
        with pytest.raises(ConfigError, match="vehicle: "):
            load_onboard(path)


def test_onboard_exits_2_for_a_bad_fleet_in_the_file_or_on_the_command_line(tmp_path, capsys):
    path = write(tmp_path, yaml.safe_dump(onboard_doc(fleet="udpout:999.1.1.1:1")))
    assert onboard_main([str(path), "--duration", "0.1"]) == 2
    assert "999.1.1.1" in capsys.readouterr().err
    good = write(tmp_path, yaml.safe_dump(onboard_doc()), "good.yaml")
    assert onboard_main([str(good), "--fleet", "udpout:999.1.1.1:1", "--duration", "0.1"]) == 2
    assert "999.1.1.1" in capsys.readouterr().err


@pytest.mark.parametrize("control", ["udpin:0.0.0.0:0", "udpin:192.168.1.5:0", "udpout:127.0.0.1:9",
                                     "udpin:127.0.0.1:70000"])
def test_control_link_must_listen_on_loopback(tmp_path, monkeypatch, capsys, control):
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    rc = gs_main(["run", str(write(tmp_path, GOOD)), "--control", control, "--gcs", "none", "--wait-timeout", "0.5",
                  "--run-dir", str(tmp_path / "run")])
    assert rc == 2
    assert "--control" in capsys.readouterr().err


def test_one_validator_for_both_sides():
    # the same function refuses for the ground station's options and the onboard file
    with pytest.raises(ConfigError, match="--fleet: port 0 out of range"):
        check_connection("udpout:127.0.0.1:0", "--fleet", "", allow_port_0=True)
    assert check_connection("udpin:127.0.0.1:0", "--control", "", ("udpin",), allow_port_0=True,
                            loopback_only=True).loopback
