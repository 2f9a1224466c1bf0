"""The CLIs and the interpreter as separate processes: what only a fresh process can show.

A memory limit on the loader (a billion laughs must fail fast, not swap), the tlogdump entry
point, and that importing the plots does not import matplotlib.
"""
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.helpers.scenario import GOOD
from usv_common.mavlink.tlog import TlogWriter, read_tlog
from usv_common.messages import MissionState, StructureBroadcast, VesselState
from usv_common.virtual_structure import StructureFrame

ROOT = Path(__file__).resolve().parents[2]
FRAME = StructureFrame(10.0, -3.0, 1.0, 0.5, 0.01, 0.0, 0.3, 0.02, 0.0, 0.7, 0.02)
# 9 levels of 9 aliases: under 1 KB, 9**9 = 387 M strings once expanded
LAUGHS = "name: [" + ", ".join(
    ["&a [" + ", ".join(['"lol"'] * 9) + "]"]
    + [f"&{chr(98 + i)} [" + ", ".join([f"*{chr(97 + i)}"] * 9) + "]" for i in range(8)]) + "]\n" + GOOD


def write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _limit_memory() -> None:   # the unfixed loader grew to gigabytes; fail, do not swap
    resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))


def test_billion_laughs_is_refused_at_once(tmp_path):
    path = write(tmp_path, LAUGHS)
    assert len(LAUGHS) < 1200
    t0 = time.monotonic()
    try:
        p = subprocess.run([sys.executable, "-m", "usv_cli.main", "simulate", str(path)], capture_output=True,
                           check=False, text=True, timeout=20, preexec_fn=_limit_memory, env=dict(os.environ))
    except subprocess.TimeoutExpired:
        pytest.fail("the loader still runs after 20 s")
    took = time.monotonic() - t0
    assert p.returncode == 2, p.stderr[-500:]
    assert "anchors" in p.stderr and "line 1" in p.stderr and len(p.stderr) < 400
    assert took < 10


def test_tlog_reads_back_and_mavlogdump_decodes_it(tmp_path, codecs):
    gs, v = codecs
    path = tmp_path / "x.tlog"
    w = TlogWriter(path)
    w.write(gs.pack(gs.structure(StructureBroadcast(1.0, MissionState.RUNNING, 0, FRAME))), 1.7e9)
    w.write(v.pack(v.state(VesselState(1.0, 0, 0, 1, 2, 0, 0, 1, 2, 0, 0, 0, 0))), 1.7e9 + 0.1)
    w.close()
    kinds = [m.get_type() for _, m in read_tlog(path)]
    assert kinds == ["USV_STRUCTURE", "USV_STATE"]
    out = subprocess.run([sys.executable, "-m", "usv_cli.main", "tlogdump", str(path)], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "USV_STRUCTURE" in out.stdout and "USV_STATE" in out.stdout and "UNKNOWN" not in out.stdout


def test_importing_plots_does_not_import_matplotlib():
    code = "import sys, analysis.plots; sys.exit('matplotlib' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], cwd=ROOT, timeout=60).returncode == 0


@pytest.mark.parametrize("fleet, code, says", [
    ("serial:/dev/ttyUSB0", 2, "expected serial:DEVICE:BAUD"),
    ("serial:/dev/usv-no-such-radio:57600", 1, "cannot open the fleet link serial:/dev/usv-no-such-radio:57600"),
])
def test_usv_onboard_refuses_a_bad_radio_link_clearly(tmp_path: Path, fleet: str, code: int, says: str) -> None:
    import yaml

    from groundstation.scenario import load_scenario

    root = str(Path(__file__).resolve().parents[2])
    sc = load_scenario(os.path.join(root, "config", "scenarios", "three_line.yaml"))
    path = tmp_path / "onboard.yaml"
    path.write_text(yaml.safe_dump(sc.onboard_document(0, "udpout:127.0.0.1:9", "udpout:127.0.0.1:9")))
    out = subprocess.run([sys.executable, "-m", "onboard.cli", str(path), "--fleet", fleet, "--duration", "1"],
                         capture_output=True, text=True, timeout=60, env=dict(os.environ, PYTHONPATH=root))
    assert out.returncode == code and says in out.stderr, out.stderr
    assert "Traceback" not in out.stderr
