"""Issue 15, items 5, 6 and 10: the registry, the control link and the operator CLI against other local users."""
import json
import os
import socket
import stat
import threading
import time
from pathlib import Path

import pytest

from groundstation import control as ctl
from usv_cli.main import main as gs_main
from usv_common.mavlink import dialect

ROOT = Path(__file__).resolve().parents[2]
OTHER_UID = 54321


class FakeGroundStation:
    """A UDP port that answers every USV_COMMAND with 'accepted', as a hijacker's would; records what it got."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.got: list[bytes] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        mod = dialect.load()
        mav = mod.MAVLink(None, srcSystem=250, srcComponent=190)
        rx = mod.MAVLink(None)
        rx.robust_parsing = True
        deadline = time.monotonic() + 30.0
        while not self._stop.is_set() and time.monotonic() < deadline:
            try:
                data, addr = self.sock.recvfrom(65535)
            except TimeoutError:
                continue
            self.got.append(data)
            for m in rx.parse_buffer(data) or []:
                if m.get_type() == "USV_COMMAND":
                    self.sock.sendto(bytes(mod.MAVLink_usv_command_ack_message(m.seq, 0, b"aborted").pack(mav)), addr)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()


@pytest.fixture
def fake_gs():
    g = FakeGroundStation()
    yield g
    g.close()


def write_entry(d: Path, port: int, mode: int = 0o600, uid: int | None = None) -> Path:
    p = d / "x.json"
    p.write_text(json.dumps({"name": "x", "pid": os.getpid(), "port": port, "run_dir": "/tmp", "key": "ab" * 32}))
    os.chmod(p, mode)
    if uid is not None:
        os.chown(p, uid, -1)
    return p


# ---------------------------------------------------------------- item 5
@pytest.fixture
def tmp_registry(tmp_path, monkeypatch):
    """The registry in the system-temp form (/tmp/usv-gs-UID), under tmp_path."""
    monkeypatch.delenv("XDG_RUNTIME_DIR", raising=False)
    monkeypatch.setattr(ctl.tempfile, "gettempdir", lambda: str(tmp_path))
    return tmp_path / f"usv-gs-{os.getuid()}"


needs_root = pytest.mark.skipif(os.getuid() != 0, reason="making a folder another user owns needs root")


@needs_root
def test_abort_refuses_a_registry_folder_made_by_another_user(tmp_registry, fake_gs, capsys):
    tmp_registry.mkdir(mode=0o700)
    write_entry(tmp_registry, fake_gs.port)
    os.chown(tmp_registry, OTHER_UID, -1)
    assert gs_main(["abort", "--timeout", "1"]) == 1
    err = capsys.readouterr()
    assert "accepted" not in err.out and f"belongs to uid {OTHER_UID}" in err.err
    assert fake_gs.got == []


def test_abort_refuses_a_registry_folder_open_to_others(tmp_registry, fake_gs, capsys):
    tmp_registry.mkdir()
    os.chmod(tmp_registry, 0o777)
    write_entry(tmp_registry, fake_gs.port)
    assert gs_main(["abort", "--timeout", "1"]) == 1
    err = capsys.readouterr()
    assert "accepted" not in err.out and "mode 0777" in err.err
    assert fake_gs.got == []


@pytest.mark.parametrize("mode, uid", [(0o644, None), (0o666, None),
                                       pytest.param(0o600, OTHER_UID, marks=needs_root)])
def test_registry_entries_not_ours_alone_are_skipped(tmp_registry, fake_gs, mode, uid):
    tmp_registry.mkdir(mode=0o700)
    write_entry(tmp_registry, fake_gs.port, mode, uid)
    with pytest.raises(ctl.NoGroundStation, match="1 registry entry skipped as not ours alone"):
        ctl.find(None)
    assert fake_gs.got == []


def test_registry_is_made_0700_with_entries_0600(tmp_registry):
    old = os.umask(0)     # even with a permissive umask
    try:
        entry = ctl.register("a/../b", 1234, Path("/tmp"), ctl.new_control_key())
    finally:
        os.umask(old)
    assert entry.parent == tmp_registry and entry.name == "a_.._b.json"
    assert stat.S_IMODE(os.stat(tmp_registry).st_mode) == 0o700
    assert stat.S_IMODE(os.stat(entry).st_mode) == 0o600
    assert [g["port"] for g in ctl.running()] == [1234]


@needs_root
def test_run_refuses_to_register_in_another_users_folder(tmp_registry, tmp_path, capsys):
    tmp_registry.mkdir(mode=0o700)
    os.chown(tmp_registry, OTHER_UID, -1)
    rc = gs_main(["run", str(ROOT / "config/scenarios/three_line.yaml"), "--gcs", "none", "--wait-timeout", "0.5",
                  "--run-dir", str(tmp_path / "run")])
    assert rc == 1 and "belongs to uid" in capsys.readouterr().err


# ---------------------------------------------------------------- item 6


# ---------------------------------------------------------------- item 10
HOSTILE = ["1e308", "-1e308", "1e39", "nan", "-nan", "inf", "-inf", "1e10", "-1e10", "0x10", ""]


def _cases() -> list[list[str]]:
    out = []
    for v in HOSTILE:
        # "--" and "=": argparse would take "-1e308" for an option and refuse it before our check
        out += [["goto", "--", v, "0"], ["goto", "--", "0", v], ["goto", "--latlon", "--", v, "0"],
                ["goto", "--latlon", "--", "0", v], ["scale", "--", v], ["hold", f"--timeout={v}"],
                ["status", f"--watch={v}"]]
    out += [["goto", "--latlon", "91", "0"], ["goto", "--latlon", "0", "-181"], ["goto", "100001", "0"],
            ["scale", "0"], ["scale", "-1"], ["scale", "21"], ["abort", "--timeout", "0"],
            ["resume", "--timeout=-1"], ["status", "--watch", "0"], ["shape", "line", "--timeout", "1e9"]]
    return out


@pytest.fixture
def registry_with_fake_gs(tmp_path, monkeypatch, fake_gs):
    xdg = tmp_path / "xdg"
    (xdg / "usv-gs").mkdir(parents=True, mode=0o700)
    os.chmod(xdg / "usv-gs", 0o700)
    write_entry(xdg / "usv-gs", fake_gs.port)
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(xdg))
    return fake_gs


@pytest.mark.parametrize("argv", _cases(), ids=" ".join)
def test_hostile_numbers_are_refused_before_anything_is_sent(registry_with_fake_gs, capsys, argv):
    rc = gs_main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.strip() and "Traceback" not in err
    assert registry_with_fake_gs.got == [], "sent to the ground station"


@pytest.mark.parametrize("argv", [["goto", "10", "-20"], ["goto", "--latlon", "-35.36", "149.16"],
                                  ["scale", "1.5"], ["hold", "--timeout", "1"]], ids=" ".join)
def test_sane_numbers_are_sent(registry_with_fake_gs, capsys, argv):
    assert gs_main(argv) == 0
    assert "accepted" in capsys.readouterr().out and len(registry_with_fake_gs.got) == 1
