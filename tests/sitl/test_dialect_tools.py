"""Issue 11 item 6: the fleet dialect as pymavlink's own tools take it."""
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_dialect_xml_goes_through_stock_mavgen(tmp_path):
    out = subprocess.run([sys.executable, "-m", "usv_cli.main", "dialect", "xml", str(tmp_path / "xml")],
                         capture_output=True, text=True, timeout=60, cwd=REPO, check=False)
    assert out.returncode == 0, out.stderr
    assert sorted(p.name for p in (tmp_path / "xml").iterdir()) == ["common.xml", "minimal.xml", "standard.xml",
                                                                     "usvfleet.xml"]
    gen = subprocess.run([sys.executable, str(Path(sys.executable).parent / "mavgen.py"), "--lang", "Python3",
                          "--wire-protocol", "2.0", "-o", str(tmp_path / "usvfleet"),
                          str(tmp_path / "xml" / "usvfleet.xml")],
                         capture_output=True, text=True, timeout=120, check=False)
    assert gen.returncode == 0, gen.stderr[-2000:]
    text = (tmp_path / "usvfleet.py").read_text()
    assert "MAVLINK_MSG_ID_USV_STATE = 40103" in text and "MAVLINK_MSG_ID_HEARTBEAT = 0" in text


def test_the_repository_keeps_no_copy_of_mavlinks_xml():
    files = subprocess.run(["git", "ls-files"], capture_output=True, text=True, cwd=REPO, check=True).stdout.split()
    assert not [f for f in files if Path(f).name in ("common.xml", "standard.xml", "minimal.xml")]
