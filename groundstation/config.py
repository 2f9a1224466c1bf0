"""The ground station's configuration: what is fixed about a mission (GsConfig) and its parameter groups.

Kept apart from the tick (station.py) and the goal guidance so those import it without a circle.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from collections.abc import Mapping

import numpy as np

from groundstation.reference import Path, ReferenceParams
from onboard.virtual_leader import LeaderParams
from planner.colregs import ColregsParams
from planner.dwa import DwaParams
from usv_common.params import param
from usv_common.vessel import VesselLimits
from usv_common.virtual_structure import Shape


@dataclass(frozen=True)
class AdaptSpec:
    """What a mission allows: the declared shapes and the smallest scale (None: no scaling)."""

    shapes: tuple[str, ...] = ()
    scale_min: float | None = None
    shape: str = ""          # the mission's declared shape and scale: what is restored ("" : as given)
    scale: float = 1.0



@dataclass(frozen=True)
class FormationParams:
    """How the ground station changes the formation."""

    rate_hz: float = param(10.0, "Hz", 1.0, 100.0, "ground-station tick and broadcast rate")
    scale_rate_1_s: float = param(0.02, "1/s", 0.001, 1.0, "largest rate of change of the scale l")
    scale_min: float = param(0.3, "-", 0.05, 1.0, "smallest scale an operator may ask for")
    scale_max: float = param(3.0, "-", 1.0, 20.0, "largest scale an operator may ask for")
    body_margin_m: float = param(0.5, "m", 0.0, 20.0,
                                 "added to farthest slot + hull radius for the DWA's one-vessel radius")
    rim_speed_fraction: float = param(0.9, "-", 0.1, 1.0,
                                      "outermost slot speed bound, as a fraction of a vessel's top speed")
    adapt_lookahead_m: float = param(45.0, "m", 1.0, 1000.0,
                                     "formation.adapt: the route this far ahead must fit the configuration in force")
    adapt_hold_s: float = param(10.0, "s", 0.0, 600.0, "formation.adapt: restore no sooner than this after a change")
    adapt_settle_s: float = param(15.0, "s", 0.0, 600.0,
                                  "formation.adapt: after a shape change the body is the larger of the two this long")
    adapt_penalty_m: float = param(20.0, "m", 0.0, 10000.0,
                                   "formation.adapt: a route needing another configuration must be this much shorter")
    adapt_period_s: float = param(1.0, "s", 0.1, 60.0, "formation.adapt: how often the configuration is decided")
    assignment: str = param("optimal", "-", None, None,
                            "vessel-to-slot assignment at start and shape change: optimal (least squared distance) "
                            "or fixed (vessel i to slot i, the paper)", choices=("optimal", "fixed"))


@dataclass(frozen=True)
class GsConfig:
    """Everything fixed about a mission, as the ground station needs it."""

    shapes: Mapping[str, Shape]
    path: Path
    reference: ReferenceParams = field(default_factory=ReferenceParams)
    formation: FormationParams = field(default_factory=FormationParams)
    leader: LeaderParams = field(default_factory=LeaderParams)
    limits: VesselLimits = field(default_factory=VesselLimits)
    obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))
    dwa: DwaParams = field(default_factory=DwaParams)  # the planner's parameters (used on a goal path)
    colregs: ColregsParams | None = None  # None: no rules of the road
    adapt: AdaptSpec | None = None        # None: the formation keeps its shape and scale
