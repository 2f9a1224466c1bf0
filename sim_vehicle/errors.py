"""usv-sim's errors: each subclasses the project's UsvError and the built-in it refines, so a caller may catch
either (``except ValueError`` keeps working)."""
from __future__ import annotations

from usv_common.errors import UsvError


class SimVehicleError(UsvError):
    """Base class of errors raised deliberately by usv-sim."""


class SimValueError(SimVehicleError, ValueError):
    """A value usv-sim cannot run with (a time step, a rate, a system id, a parameter file's line)."""
