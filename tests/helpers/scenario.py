"""Scenario files for tests: the shipped ones edited through their parsed YAML, and a minimal valid one.

``scenario_with`` replaces editing the YAML text with ``str.replace``, which silently ran the
unmodified file when the text it looked for had moved.  Every key it is told to change or remove
must be there, and every key it is told to add must not be, or it raises.
"""
from __future__ import annotations

import copy
import textwrap
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from usv_common.errors import UsvError

ROOT = Path(__file__).resolve().parents[2]
SC = ROOT / "config" / "scenarios"

# A minimal valid scenario text, for tests that break one thing in it.
GOOD = textwrap.dedent("""\
    duration_s: 10
    formation:
      shapes:
        triangle: [[5, 0], [0, 5], [0, -5]]
    vessels:
      start:
        random: {x_m: [-20, 20], y_m: [-25, 25], min_spacing_m: 3.0}
    path: {type: line}
    """)


class ScenarioEditError(UsvError, LookupError):
    """An edit names a key the scenario does not have (or, to add, one it already has)."""


def _parts(key: str) -> list[str]:
    parts = key.split(".")
    if not all(parts):
        raise ScenarioEditError(f"bad dotted key {key!r}")
    return parts


def _child(node: Any, part: str, where: str) -> Any:
    """node[part] for a mapping, node[int(part)] for a list; raises if absent."""
    if isinstance(node, Mapping):
        if part not in node:
            raise ScenarioEditError(f"{where}: no key {part!r} (has {sorted(map(str, node))})")
        return node[part]
    if isinstance(node, list):
        try:
            return node[int(part)]
        except (ValueError, IndexError):
            raise ScenarioEditError(f"{where}: no item {part!r} (a list of {len(node)})") from None
    raise ScenarioEditError(f"{where}: {part!r} asked of a {type(node).__name__}, not a mapping or list")


def _parent(doc: Any, key: str) -> tuple[Any, str]:
    """The container that holds the last part of a dotted key, and that part."""
    parts = _parts(key)
    node = doc
    for i, part in enumerate(parts[:-1]):
        node = _child(node, part, ".".join(parts[:i]) or "the scenario")
    return node, parts[-1]


def _set(node: Any, last: str, value: Any, where: str) -> None:
    old = _child(node, last, where)
    if isinstance(value, Mapping) and isinstance(old, Mapping):
        # a nested dict edits key by key, each of which must be there too
        for k, v in value.items():
            _set(old, str(k), v, f"{where}.{last}")
        return
    if isinstance(node, list):
        node[int(last)] = copy.deepcopy(value)
    else:
        node[last] = copy.deepcopy(value)


def edit_document(doc: Any, *, add: Mapping[str, Any] | None = None, remove: Iterable[str] = (),
                  overrides: Mapping[str, Any] | None = None) -> Any:
    """A copy of a parsed scenario with overrides, removals and additions applied (in that order)."""
    out = copy.deepcopy(doc)
    if not isinstance(out, Mapping):
        raise ScenarioEditError(f"a scenario is a mapping, got a {type(out).__name__}")
    for key, value in (overrides or {}).items():
        node, last = _parent(out, key)
        _set(node, last, value, key.rpartition(".")[0] or "the scenario")
    for key in remove:
        node, last = _parent(out, key)
        _child(node, last, key)
        del node[int(last) if isinstance(node, list) else last]
    for key, value in (add or {}).items():
        node, last = _parent(out, key)
        if not isinstance(node, dict):
            raise ScenarioEditError(f"{key}: can only add a key to a mapping, not a {type(node).__name__}")
        if last in node:
            raise ScenarioEditError(f"{key}: already there (to change it, pass it as an override)")
        node[last] = copy.deepcopy(value)
    return out


def scenario_with(source: Path | str, *, add: Mapping[str, Any] | None = None, remove: Iterable[str] = (),
                  **overrides: Any) -> str:
    """The YAML text of a scenario with some keys changed.

    source: a scenario file (a Path) or the YAML text itself (a str).
    overrides: key -> new value, a key being a top-level name (``duration_s=150``) or dotted
      (``**{"params.hull.position_noise_m": 0.1}``; list items by index, ``"obstacles.0.radius_m"``);
      a dict value edits the mapping there key by key.  Every key must already be in the scenario.
    remove: dotted keys to delete; each must be there.
    add: dotted key -> value for keys that must not be there yet (their parent must be); a wrong
      name is then refused by the scenario loader, which rejects unknown keys.
    Raises ScenarioEditError for a key that is absent (or, to add, present).
    """
    text = source.read_text() if isinstance(source, Path) else source
    doc = edit_document(yaml.safe_load(text), add=add, remove=remove, overrides=overrides)
    return yaml.safe_dump(doc, sort_keys=False)


def write_scenario(to: Path, source: Path | str, *, add: Mapping[str, Any] | None = None, remove: Iterable[str] = (),
                   **overrides: Any) -> Path:
    """``scenario_with`` written to the file ``to`` (its stem names the scenario); returns ``to``."""
    to.write_text(scenario_with(source, add=add, remove=remove, **overrides))
    return to
