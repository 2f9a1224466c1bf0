"""Parameters declared once, with unit, range, default and meaning.

A parameter group is a frozen dataclass whose fields carry metadata
``{"unit", "min", "max", "doc"}`` (and optionally ``"choices"``), in the spirit
of PX4's ``module.yaml``.  :func:`param` builds such a field.  The loader
:func:`build` takes a YAML mapping, refuses unknown keys, wrong types and
out-of-range values with the file, the key and the allowed range, and
returns the frozen group.

:func:`judge` is the one rule (type, finiteness, range, choices) behind the
YAML loader, :func:`check_declared` (a group built in code, e.g.
``HullParams.check``) and sim_vehicle's loader: every group of every role is
held to it, so a value means the same and is refused with the same words
wherever it comes from.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import reprlib
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from usv_common.errors import ConfigError, UsvError

T = TypeVar("T")


class ParamError(UsvError, ValueError):
    """A parameter group built in code holds a value its declaration does not allow."""


def param(
    default: Any,
    unit: str,
    lo: float | None,
    hi: float | None,
    doc: str,
    choices: tuple[str, ...] | None = None,
) -> Any:
    """Declare one parameter: default, unit, inclusive range [lo, hi], meaning."""
    meta: dict[str, Any] = {"unit": unit, "min": lo, "max": hi, "doc": doc}
    if choices is not None:
        meta["choices"] = choices
    return dataclasses.field(default=default, metadata=meta)


@functools.cache
def _field_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _range_text(meta: Mapping[str, Any]) -> str:
    if "choices" in meta:
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    lo, hi = meta.get("min"), meta.get("max")
    unit = meta.get("unit", "")
    unit_txt = f" {unit}" if unit and unit != "-" else ""
    if lo is not None and hi is not None:
        return f"[{lo}, {hi}]{unit_txt}"
    if lo is not None:
        return f">= {lo}{unit_txt}"
    if hi is not None:
        return f"<= {hi}{unit_txt}"
    return "any value"


def judge(typ: Any, meta: Mapping[str, Any], value: Any) -> tuple[Any, str | None]:
    """The one rule of a declared parameter: (value coerced, None) when it fits, else (value, why not).

    ``typ`` is the field's type (bool, int, float or str), ``meta`` its :func:`param` metadata.  A refusal
    quotes the value as given (``99``, not the coerced ``99.0``).
    """
    given = value
    rng = _range_text(meta)
    within = f" in {rng}" if rng != "any value" else ""
    if typ is bool:
        if not isinstance(value, bool):
            return value, f"expected true or false, got {brief(value)}"
        return value, None
    if typ is int:
        if isinstance(value, bool) or not isinstance(value, int):
            return value, f"expected an integer{within}, got {brief(value)}"
    elif typ is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return value, f"expected a number{within}, got {brief(value)}"
        value = float(value)
        if not math.isfinite(value):
            return value, f"expected a finite number{within}, got {brief(value)}"
    elif typ is str:
        if not isinstance(value, str):
            return value, f"expected a string{f' ({rng})' if within else ''}, got {brief(value)}"
        choices = meta.get("choices")
        if choices is not None and value not in choices:
            return value, f"expected {rng}, got {brief(value)}"
        return value, None
    else:  # pragma: no cover - declarations are ours
        raise TypeError(f"unsupported parameter type {typ!r}")
    lo, hi = meta.get("min"), meta.get("max")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        return value, f"{brief(given)} is out of range, allowed {rng}"
    return value, None


def check_value(cls: type, name: str, value: Any, source: str, key: str) -> Any:
    """Check one value against the declaration of ``cls.name``; return it coerced (ConfigError if refused)."""
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    value, why = judge(_field_types(cls)[name], f.metadata, value)
    if why is not None:
        raise ConfigError(source, key, why)
    return value


def check_declared(obj: Any) -> None:
    """Hold a group built in code to the rules of one loaded from YAML: every field against its declaration.

    Raises ParamError naming ``Class.field``, the value and the allowed range.
    """
    cls: type = type(obj)
    types = _field_types(cls)
    for f in dataclasses.fields(obj):
        _, why = judge(types[f.name], f.metadata, getattr(obj, f.name))
        if why is not None:
            raise ParamError(f"{cls.__name__}.{f.name}: {why}")


def build(cls: type[T], mapping: Mapping[str, Any] | None, source: str = "<defaults>",
          section: str = "", base: T | None = None) -> T:
    """Return ``cls`` with the defaults (or ``base``) overridden by ``mapping``.

    Raises ConfigError naming ``source`` and ``section.key`` for an unknown key,
    a wrong type or a value outside the declared range.
    """
    mapping = {} if mapping is None else mapping
    prefix = f"{section}." if section else ""
    if not isinstance(mapping, Mapping):
        raise ConfigError(source, section, f"expected a mapping of parameters, got {type(mapping).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    values: dict[str, Any] = {}
    for key, value in mapping.items():
        if key not in names:
            allowed = ", ".join(sorted(names))
            raise ConfigError(source, f"{prefix}{key}", f"unknown key (allowed: {allowed})")
        values[key] = check_value(cls, key, value, source, f"{prefix}{key}")
    obj = dataclasses.replace(base, **values) if base is not None else cls(**values)  # type: ignore[type-var]
    check = getattr(obj, "check", None)
    if callable(check):
        try:
            check()
        except ValueError as exc:
            raise ConfigError(source, section, str(exc)) from None
    return obj


# A config file is a page of text, not a data set: 1 MiB holds thousands of obstacles.
MAX_YAML_BYTES = 1 << 20
# Deeper than any config's nesting; stops a "[[[[..." file before Python's recursion limit.
MAX_YAML_DEPTH = 64
_BRIEF = reprlib.Repr()
_BRIEF.maxlevel, _BRIEF.maxlist, _BRIEF.maxtuple, _BRIEF.maxdict = 3, 6, 6, 6
_BRIEF.maxstring, _BRIEF.maxother, _BRIEF.maxlong = 60, 60, 40
BRIEF_MAX_CHARS = 120


def brief(value: Any) -> str:
    """A repr for messages, bounded in length and in the work it takes (never walks a whole value)."""
    text = _BRIEF.repr(value)
    return text if len(text) <= BRIEF_MAX_CHARS else text[:BRIEF_MAX_CHARS - 3] + "..."


class _Refused(UsvError):
    """Raised inside the YAML loader; read_yaml turns it into a ConfigError with the line."""

    def __init__(self, reason: str, mark: Any) -> None:
        super().__init__(reason)
        self.reason = reason
        self.mark = mark


def _strict_loader() -> type:
    import yaml

    class StrictLoader(yaml.SafeLoader):
        """SafeLoader without aliases (billion laughs), without anchors, without duplicate keys."""

        _depth = 0

        def compose_node(self, parent: Any, index: Any) -> Any:
            ev = self.peek_event()  # type: ignore[no-untyped-call]  # untyped in types-PyYAML
            if isinstance(ev, yaml.AliasEvent):
                raise _Refused(f"YAML aliases (*{brief(ev.anchor)[1:-1]}) are not allowed in config files",
                               ev.start_mark)
            if getattr(ev, "anchor", None) is not None:
                raise _Refused(f"YAML anchors (&{brief(ev.anchor)[1:-1]}) are not allowed in config files",
                               ev.start_mark)
            self._depth += 1
            try:
                if self._depth > MAX_YAML_DEPTH:
                    raise _Refused(f"nested deeper than {MAX_YAML_DEPTH} levels", ev.start_mark)
                return super().compose_node(parent, index)
            finally:
                self._depth -= 1

        def construct_mapping(self, node: Any, deep: bool = False) -> Any:
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:      # an unhashable key: SafeLoader refuses it below
                    continue
                if first is not None:
                    raise _Refused(f"duplicate key {brief(key)} (first at line {first + 1})", key_node.start_mark)
                seen[key] = key_node.start_mark.line
            return super().construct_mapping(node, deep)

    return StrictLoader


def read_yaml(path: Any) -> Any:
    """The data of a YAML config file; ConfigError naming the file (and line) if refused.

    Refused: unreadable, larger than MAX_YAML_BYTES, not UTF-8, malformed,
    aliases or anchors (a kilobyte of aliases can expand to gigabytes),
    duplicate keys (YAML would keep the last one silently), nesting deeper
    than MAX_YAML_DEPTH.
    """
    import yaml

    source = str(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_YAML_BYTES + 1)
    except OSError as exc:
        raise ConfigError(source, "", f"cannot read the file: {exc.strerror}") from None
    if len(raw) > MAX_YAML_BYTES:
        raise ConfigError(source, "", f"file is larger than {MAX_YAML_BYTES} bytes (1 MiB), the limit of a config file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise ConfigError(source, "", f"not UTF-8 text: byte 0x{raw[exc.start]:02x} at line {line}") from None
    try:
        return yaml.load(text, Loader=_strict_loader())  # a SafeLoader subclass
    except _Refused as exc:
        where = f" at line {exc.mark.line + 1}, column {exc.mark.column + 1}" if exc.mark is not None else ""
        raise ConfigError(source, "", f"{exc.reason}{where}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ConfigError(source, "", f"YAML syntax error{where}: {getattr(exc, 'problem', exc)}") from None


def describe(cls: type) -> list[tuple[str, str, str, str, str]]:
    """Rows (name, unit, range, default, meaning) for documentation and --help."""
    rows = []
    types = _field_types(cls)
    for f in dataclasses.fields(cls):
        meta = f.metadata
        rng = "true or false" if types[f.name] is bool else _range_text(meta)
        rows.append((f.name, str(meta.get("unit", "")), rng, repr(f.default), str(meta.get("doc", ""))))
    return rows
