"""Issue 15, item 6: a running ground station's control link answers only commands signed with the run's key."""
import json
import os
import socket
import stat
import subprocess
import sys
import time
from pathlib import Path

from groundstation import control as ctl
from usv_common.mavlink import dialect

ROOT = Path(__file__).resolve().parents[2]


def _raw_command(port: int, command: int, key: bytes | None = None) -> bool:
    """Send one USV_COMMAND (signed with key, or unsigned) to a control port; True if any ack came back."""
    mod = dialect.load()
    mav = mod.MAVLink(None, srcSystem=255, srcComponent=190)
    if key is not None:
        from usv_common.mavlink.signing import enable_signing
        enable_signing(mav, key, 0)
    msg = mod.MAVLink_usv_command_message(7, command, 0.0, 0.0, 0, 0, b"")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        s.settimeout(0.1)
        s.sendto(bytes(msg.pack(mav)), ("127.0.0.1", port))
        deadline = time.monotonic() + 1.5
        while time.monotonic() < deadline:
            try:
                s.recvfrom(65535)
            except TimeoutError:
                continue
            return True
    return False


def test_control_commands_must_be_signed_with_the_runs_key(tmp_path):
    xdg = tmp_path / "xdg"
    xdg.mkdir(mode=0o700)
    env = dict(os.environ, XDG_RUNTIME_DIR=str(xdg), PYTHONPATH=str(ROOT))
    gs = subprocess.Popen([sys.executable, "-m", "usv_cli.main", "run",
                           str(ROOT / "config/scenarios/three_line.yaml"), "--gcs", "none", "--wait-timeout", "60",
                           "--fleet", "udpin:127.0.0.1:0", "--run-dir", str(tmp_path / "run"), "--name", "sec"],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    try:
        port = None
        deadline = time.monotonic() + 20
        while port is None and time.monotonic() < deadline:
            line = gs.stdout.readline()
            if line.startswith("usv-gs control sec "):
                port = int(line.rsplit(":", 1)[1])
        assert port is not None, "the ground station did not start"
        # another local user, without the key: no answer, nothing done
        assert not _raw_command(port, ctl.CMD_ABORT), "an unsigned abort was answered"
        entry = xdg / "usv-gs" / "sec.json"
        assert stat.S_IMODE(entry.stat().st_mode) == 0o600
        key = bytes.fromhex(json.loads(entry.read_text())["key"])
        assert not _raw_command(port, ctl.CMD_ABORT, key=bytes(range(1, 33))), "a wrongly signed abort was answered"
        # the operator's CLI, with the key from the registry
        p = subprocess.run([sys.executable, "-m", "usv_cli.main", "status", "--gs", "sec"], capture_output=True,
                           check=False, text=True, timeout=20, env=env)
        assert p.returncode == 0 and "sec: waiting, mission idle" in p.stdout, p.stdout + p.stderr   # not aborted
        assert _raw_command(port, ctl.CMD_STATUS, key=key)
    finally:
        gs.terminate()
        out, _ = gs.communicate(timeout=20)
    log = (tmp_path / "run" / "groundstation.log").read_text()
    assert "control link: 2 operator commands refused (unsigned 1, bad signature 1" in log + out, log[-2000:]
