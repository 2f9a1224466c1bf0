"""The fleet's MAVLink dialect, generated from usvfleet.xml on first use.

The module is generated with pymavlink's mavgen into a cache folder of this
project (``$USV_MAVLINK_DIR``, else ``~/.cache/usv-formation/mavlink``),
keyed by a hash of the XML and pymavlink's version, never into
site-packages, and loaded by path: no pymavlink module globals are touched.

For pymavlink's own tools (mavlogdump.py, mavgraph.py), and only when asked
(``usv-gs dialect install``), :func:`install` copies the generated module and
its XML into the installed pymavlink's ``dialects/v20``, where
``--dialect usvfleet`` looks.  :func:`write_xml` writes the XML with the
installed pymavlink's common.xml, standard.xml and minimal.xml beside it, so
mavgen can run on it as shipped (the project keeps no copy of MAVLink's XML).
"""
from __future__ import annotations

import contextlib
import hashlib
import io
import importlib.util
import os
import shutil
import tempfile
import threading
from functools import lru_cache
from pathlib import Path
from types import ModuleType

import pymavlink
from pymavlink.generator import mavgen

XML = Path(__file__).with_name("usvfleet.xml")
NAME = "usvfleet"
INCLUDES = ("common.xml", "standard.xml", "minimal.xml")   # what usvfleet.xml includes, directly or not
_lock = threading.Lock()


def pymavlink_v20_dir() -> Path:
    """The installed pymavlink's MAVLink 2 dialect folder (where mavutil.set_dialect imports from)."""
    return Path(pymavlink.__file__).parent / "dialects" / "v20"


def _put(data: bytes, target: Path) -> bool:
    """Write data to target atomically unless it already holds exactly that; True if written."""
    if target.is_file() and not target.is_symlink() and target.read_bytes() == data:
        return False
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, target)
    return True


def write_xml(folder: Path) -> list[Path]:
    """usvfleet.xml and the installed pymavlink's XML it includes, into folder (made if needed)."""
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for src in [XML] + [pymavlink_v20_dir() / inc for inc in INCLUDES]:
        if src.exists():
            _put(src.read_bytes(), folder / src.name)
            out.append(folder / src.name)
    return out


def install(target: Path | None = None) -> tuple[Path, bool]:
    """The generated module (and its XML) into pymavlink's dialects/v20 (or target); (module path, written).

    Idempotent: a module already there with the same bytes is left alone.
    """
    folder = target if target is not None else pymavlink_v20_dir()
    module = folder / f"{NAME}.py"
    written = _put(generated_path().read_bytes(), module)
    _put(XML.read_bytes(), folder / XML.name)
    if written:
        _compile(module)
    return module, written


def cache_dir() -> Path:
    """Where generated dialects live."""
    env = os.environ.get("USV_MAVLINK_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "usv-formation" / "mavlink"


def _key() -> str:
    h = hashlib.sha256(XML.read_bytes())
    h.update(getattr(pymavlink, "__version__", "unknown").encode())
    for inc in ("common.xml", "standard.xml", "minimal.xml"):
        p = Path(pymavlink.__file__).parent / "dialects" / "v20" / inc
        if p.exists():
            h.update(p.read_bytes())
    return h.hexdigest()[:16]


def generated_path() -> Path:
    """Path of the generated module (generating it if needed)."""
    target = cache_dir() / _key() / f"{NAME}.py"
    if target.exists():
        import importlib.util as iu
        if not os.path.exists(iu.cache_from_source(str(target))):
            _compile(target)
        return target
    with _lock:
        if target.exists():
            return target
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
            src = Path(pymavlink.__file__).parent / "dialects" / "v20"
            for inc in ("common.xml", "standard.xml", "minimal.xml"):
                if (src / inc).exists():
                    shutil.copy(src / inc, Path(tmp) / inc)
            xml = Path(tmp) / XML.name
            shutil.copy(XML, xml)
            out = Path(tmp) / NAME
            opts = mavgen.Opts(str(out), wire_protocol="2.0", language="Python3", validate=False)
            chatter = io.StringIO()
            with contextlib.redirect_stdout(chatter):  # mavgen narrates on stdout
                ok = mavgen.mavgen(opts, [str(xml)])
            if not ok:
                raise RuntimeError(f"mavgen failed on {XML}:\n{chatter.getvalue()}")
            produced = out.with_suffix(".py")
            os.replace(produced, target)   # atomic: concurrent processes see all or nothing
        _compile(target)
    return target


def _compile(target: Path) -> None:
    """Byte-compile the generated module beside it, so each process does not compile 1.8 MB again
    (even where PYTHONDONTWRITEBYTECODE is set): about 50 MB less memory and 0.3 s less per start."""
    import importlib.util as iu
    import py_compile
    try:
        py_compile.compile(str(target), cfile=iu.cache_from_source(str(target)), doraise=True)
    except (OSError, py_compile.PyCompileError):
        pass   # a read-only cache still works, only slower


@lru_cache(maxsize=1)
def load() -> ModuleType:
    """The generated dialect module (MAVLink class, message classes, enums)."""
    path = generated_path()
    spec = importlib.util.spec_from_file_location(f"usv_common.mavlink._{NAME}", path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load the generated dialect {path}")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def register_with_pymavlink() -> str:
    """Make the generated module importable as pymavlink.dialects.v20.usvfleet, in this process only.

    For pymavlink's own tools (mavlogdump.py --dialect usvfleet); nothing is written
    into site-packages.  Returns the dialect name.
    """
    import sys

    import pymavlink.dialects.v20 as v20

    mod = load()
    sys.modules[f"pymavlink.dialects.v20.{NAME}"] = mod
    setattr(v20, NAME, mod)
    return NAME
