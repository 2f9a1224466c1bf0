"""Exception hierarchy shared by every role of the fleet.

Each error subclasses the built-in it refines, so callers may catch either.
"""
from __future__ import annotations


class UsvError(Exception):
    """Base class of every error raised deliberately by this project."""


class ConfigError(UsvError, ValueError):
    """A configuration file or value is refused.

    Carries the file, the dotted key and the reason, so the CLI can print one
    line an operator can act on and exit with code 2.
    """

    def __init__(self, source: str, key: str, reason: str) -> None:
        self.source = source
        self.key = key
        self.reason = reason
        where = f"{source}: {key}" if key else source
        super().__init__(f"{where}: {reason}")


class FormationError(UsvError, ValueError):
    """A formation shape or scale that the rules (eq. 11) do not allow."""
