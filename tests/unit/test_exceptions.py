"""Every exception class the project defines subclasses usv_common.errors.UsvError (issue 13), so a caller can
catch the project's own refusals apart from a bug.  Each module is imported and the classes it defines are read."""
from __future__ import annotations

import importlib
import inspect
import pkgutil
from pathlib import Path

import pytest

from usv_common.errors import UsvError

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("usv_common", "onboard", "planner", "groundstation", "usv_cli", "simulation", "analysis", "sitl",
            "sim_vehicle")

# modules whose errors are being moved under UsvError by their owners (strict: remove the mark once fixed)
PENDING: dict[str, str] = {}


def module_names() -> list[str]:
    names: list[str] = []
    for pkg in PACKAGES:
        names.append(pkg)
        for info in pkgutil.walk_packages([str(ROOT / pkg)], prefix=f"{pkg}."):
            names.append(info.name)
    return sorted(names)


def own_exceptions(module_name: str) -> list[type[BaseException]]:
    mod = importlib.import_module(module_name)
    return [c for _, c in inspect.getmembers(mod, inspect.isclass)
            if issubclass(c, BaseException) and c.__module__ == module_name]


def test_the_walk_sees_nested_modules_and_only_classes_defined_there() -> None:
    # else the case below would pass on nothing
    names = module_names()
    assert {"usv_common.errors", "usv_common.mavlink.codec", "groundstation.control"} <= set(names)
    assert [c.__name__ for c in own_exceptions("usv_common.mavlink.codec")] == ["UnpackableField"]
    assert {c.__name__ for c in own_exceptions("usv_common.errors")} == {"UsvError", "ConfigError", "FormationError"}
    assert own_exceptions("groundstation.scenario") == []     # imports ConfigError, defines none


@pytest.mark.parametrize("module_name", [
    pytest.param(m, marks=pytest.mark.xfail(strict=True, reason=PENDING[m])) if m in PENDING else m
    for m in module_names()])
def test_every_project_exception_subclasses_usv_error(module_name: str) -> None:
    outside = [c.__qualname__ for c in own_exceptions(module_name) if not issubclass(c, UsvError)]
    assert outside == [], f"{module_name}: {', '.join(outside)} should subclass usv_common.errors.UsvError"
