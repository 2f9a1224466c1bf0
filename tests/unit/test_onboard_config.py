"""The example onboard configuration shipped for a real vessel loads."""
from pathlib import Path

from onboard.config import load_onboard

ROOT = Path(__file__).resolve().parents[2]


def test_example_config_is_valid():
    cfg = load_onboard(ROOT / "config/deploy/onboard.example.yaml")
    assert cfg.vessel == 0 and cfg.vehicle.startswith("/dev/serial0")
