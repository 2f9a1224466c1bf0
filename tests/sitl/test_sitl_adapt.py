"""Issue 14: the real ground station reshapes for a passage, and usv-gs status shows it."""
import json

from tests.helpers.scenario import SC
from tests.helpers.sitl import assert_no_orphans, gs_cli, moving, start_tapped, wait_until


def status(name: str) -> dict:
    code, out, _ = gs_cli("status", "--gs", name, "--json")
    assert code == 0, out
    return json.loads(out)


def test_status_shows_the_column_in_the_passage_then_the_restored_pentagon(tmp_path):
    run, taps = start_tapped(tmp_path, SC / "passage_column.yaml")
    name = run.gs_name
    try:
        wait_until(lambda: all(moving(t) for t in taps), "the fleet to move", clock=taps[0], sim_s=90)
        st = status(name)
        assert st["mission"]["shape"] == "column" and "adapted: column at scale 1" in st["answer"], st["answer"]
        # restored once the column's tail is clear of the wall (about 45 s into the mission)
        wait_until(lambda: status(name)["mission"]["shape"] == "pentagon", "the pentagon restored", clock=taps[0],
                   sim_s=90)
        assert "adapted" not in status(name)["answer"]
        log = (tmp_path / "run" / "groundstation.log").read_text()
        assert "formation reshaped to column" in log and "formation restored to pentagon" in log
    finally:
        for t in taps:
            t.close()
        run.fleet.stop_all()
    assert_no_orphans(run.fleet.pids())
