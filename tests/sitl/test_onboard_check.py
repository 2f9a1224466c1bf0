"""usv-onboard --check against usv-sim, and against nothing."""
import re
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]


def config(tmp_path: Path, vehicle: str) -> Path:
    doc = yaml.safe_load((ROOT / "config/deploy/onboard.example.yaml").read_text())
    doc.update(vehicle=vehicle, fleet="udpout:127.0.0.1:9", key_file=None)
    del doc["key_file"]
    p = tmp_path / "onboard.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def test_check_reports_the_vehicle(tmp_path):
    sim = subprocess.Popen([sys.executable, "-m", "sim_vehicle.cli", "--link", "udpin:127.0.0.1:0", "--speedup", "1",
                            "--duration", "30", "-q"], stdout=subprocess.PIPE, text=True)
    try:
        line = sim.stdout.readline()
        port = re.search(r"udpin:127\.0\.0\.1:(\d+)", line).group(1)
        out = subprocess.run([sys.executable, "-m", "onboard.cli", str(config(tmp_path, f"udpout:127.0.0.1:{port}")),
                              "--check", "--check-timeout", "4"], capture_output=True, text=True, timeout=30)
    finally:
        sim.terminate()
        sim.wait(timeout=10)
        sim.stdout.close()
    assert out.returncode == 0, out.stdout + out.stderr
    assert "system 1" in out.stdout and "mode" in out.stdout and "GLOBAL_POSITION_INT" in out.stdout
    assert re.search(r"GLOBAL_POSITION_INT\s+\d+\.\d Hz", out.stdout)


def test_check_against_nothing_fails_clearly(tmp_path):
    out = subprocess.run([sys.executable, "-m", "onboard.cli", str(config(tmp_path, "udpout:127.0.0.1:9")),
                          "--check", "--check-timeout", "2"], capture_output=True, text=True, timeout=30)
    assert out.returncode == 1
    assert "no vehicle heartbeat" in out.stderr


