"""usv-gs simulate and plot on whole missions: the DWA comparison over seeds, the figures of a run."""
import pytest

from tests.helpers.scenario import SC
from usv_cli.main import main


def test_simulate_dwa_compare_reports_both_evaluations(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert main(["simulate", str(SC / "dwa_compare.yaml"),
                 "--seeds", "0-1", "--json", str(out)]) == 0
    import json
    doc = json.loads(out.read_text())
    assert set(doc["single"]) == {"original", "improved"} and doc["seeds"] == [0, 1]
    assert set(doc["fleet"]) == {"original", "improved"}
    text = capsys.readouterr().out
    assert "original" in text and "improved" in text


def test_plot_command_writes_figures(tmp_path):
    pytest.importorskip("matplotlib")
    assert main(["plot", str(SC / "line_tracking.yaml"),
                 "--out", str(tmp_path)]) == 0
    assert (tmp_path / "line_tracking_trajectories.png").stat().st_size > 10_000
