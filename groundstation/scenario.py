"""Scenario and mission files: loading and validation before anything runs.

A scenario is a mission (formation, path, schedule, obstacles, parameters)
plus what a simulation needs (vessel start poses, hull physics, duration).
Every key is checked; a refusal names the file, the key and the allowed
values (ConfigError; the CLI exits 2).  The format is documented in
config/README.md.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from typing import Any
from collections.abc import Mapping

import numpy as np

from groundstation.config import AdaptSpec
from planner.colregs import ColregsParams
from planner.dwa import DwaParams
from groundstation.reference import CirclePath, GoalPath, LinePath, Path, ReferenceParams, WaypointPath
from groundstation.config import FormationParams, GsConfig
from onboard.config import MAX_VESSELS, ONBOARD_GROUPS, LinkParams
from onboard.config import PAPER_OVERRIDES as ONBOARD_PAPER_OVERRIDES
from onboard.drift import DriftParams
from onboard.fix_filter import FixFilterParams
from onboard.hull_safety import SafetyParams
from onboard.node import NodeConfig, NodeParams
from onboard.tracking import TrackingParams
from onboard.virtual_leader import LeaderParams
from sim_vehicle.hull import HullParams
from usv_common.errors import ConfigError, FormationError
from usv_common.geo import Origin
from usv_common.params import brief, build, judge, read_yaml
from usv_common.vessel import VesselLimits
from usv_common.virtual_structure import Shape, check_scale, check_shape

SETTINGS = ("default", "paper")
# ArduPilot SITL's default home (CMAC, Canberra): lat, lon (deg), alt (m AMSL)
DEFAULT_ORIGIN = (-35.363261, 149.165230, 584.0)
# The DWA scores every obstacle for every sampled command each tick: far more than any real chart needs.
MAX_OBSTACLES = 1000

# What the paper setting changes: the text read literally (no feedforward, no hull safety).
PAPER_OVERRIDES: Mapping[str, Mapping[str, Any]] = {
    **ONBOARD_PAPER_OVERRIDES,
    "formation": {"assignment": "fixed"},
    "colregs": {"enabled": False},
}

PARAM_GROUPS: Mapping[str, type] = {
    **ONBOARD_GROUPS,
    "reference": ReferenceParams,
    "formation": FormationParams,
    "dwa": DwaParams,
    "colregs": ColregsParams,
    "hull": HullParams,
}


@dataclass(frozen=True)
class RandomStart:
    """Uniform random start poses in a box with a minimum spacing."""

    x_range_m: tuple[float, float]
    y_range_m: tuple[float, float]
    min_spacing_m: float


@dataclass(frozen=True)
class ScheduleItem:
    """At t_s, switch to a shape, or ramp to a scale."""

    t_s: float
    shape: str | None = None
    scale: float | None = None


@dataclass(frozen=True)
class CompareSpec:
    """Experiment 4.5: compare the DWA's two evaluation functions on this scenario and random fields."""

    use_route: bool = False          # the paper's bare DWA (False) or the full navigator (True)
    field_count: int = 15            # obstacles per random field
    radius_min_m: float = 1.0
    radius_max_m: float = 3.0


@dataclass(frozen=True)
class Params:
    """Every parameter group, after the setting and the file's overrides."""

    vessel: VesselLimits = field(default_factory=VesselLimits)
    leader: LeaderParams = field(default_factory=LeaderParams)
    tracking: TrackingParams = field(default_factory=TrackingParams)
    node: NodeParams = field(default_factory=NodeParams)
    safety: SafetyParams = field(default_factory=SafetyParams)
    drift: DriftParams = field(default_factory=DriftParams)
    fix_filter: FixFilterParams = field(default_factory=FixFilterParams)
    link: LinkParams = field(default_factory=LinkParams)
    reference: ReferenceParams = field(default_factory=ReferenceParams)
    formation: FormationParams = field(default_factory=FormationParams)
    dwa: DwaParams = field(default_factory=DwaParams)
    colregs: ColregsParams = field(default_factory=ColregsParams)
    hull: HullParams = field(default_factory=HullParams)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario file."""

    source: str
    name: str
    description: str
    setting: str
    duration_s: float
    seed: int
    shapes: Mapping[str, Shape]
    shape: str
    scale: float
    vessels: int
    poses: tuple[tuple[float, float, float], ...] | None   # (x, y, yaw_rad) per vessel
    random_start: RandomStart | None
    path: Path
    schedule: tuple[ScheduleItem, ...]
    obstacles: np.ndarray                                   # (K, 5): x, y, radius, vx, vy
    params: Params
    raw_params: Mapping[str, Any]
    origin: Origin = Origin(*DEFAULT_ORIGIN)
    compare: CompareSpec | None = None
    geofence: tuple[tuple[float, float], ...] | None = None
    adapt: AdaptSpec | None = None

    def gs_config(self) -> GsConfig:
        p = self.params
        return GsConfig(self.shapes, self.path, p.reference, p.formation, p.leader, p.vessel,
                        self.obstacles, p.dwa, p.colregs, self.adapt)

    def node_config(self, slot: int) -> NodeConfig:
        p = self.params
        tracking = p.tracking
        if tracking.speed_reference == "auto":
            # the simulated Otter sits behind ArduPilot-like loops whose speed target is ground speed
            tracking = dataclasses.replace(tracking, speed_reference="ground" if p.hull.model == "otter" else "water")
        return NodeConfig(slot, p.vessel, p.leader, tracking, p.node, p.safety, p.drift, p.fix_filter, self.geofence)

    def onboard_document(self, vessel: int, vehicle: str, fleet: str, key_file: str | None = None) -> dict[str, Any]:
        """The onboard config file for one vessel of this scenario (the onboard groups of params)."""
        raw = {k: dict(v) for k, v in self.raw_params.items() if k in ONBOARD_GROUPS and v}
        if "tracking" in ONBOARD_GROUPS and self.node_config(0).tracking.speed_reference != "water":
            # the onboard process is told what its autopilot's speed target is (auto resolves here)
            raw.setdefault("tracking", {})["speed_reference"] = self.node_config(0).tracking.speed_reference
        doc: dict[str, Any] = {"vessel": vessel, "vehicle": vehicle, "fleet": fleet, "setting": self.setting,
                               "params": raw}
        if key_file:
            doc["key_file"] = key_file
        if self.geofence is not None:
            doc["geofence"] = [list(p) for p in self.geofence]
        return doc

    def with_setting(self, setting: str) -> Scenario:
        """The same scenario under another setting (the file's overrides still apply on top)."""
        if setting not in SETTINGS:
            raise ConfigError(self.source, "setting", f"expected one of {', '.join(SETTINGS)}, got {brief(setting)}")
        params = build_params(self.raw_params, setting, self.source)
        return dataclasses.replace(self, setting=setting, params=params)

    def start_poses(self, seed: int | None = None) -> tuple[tuple[float, float, float], ...]:
        """Start pose per vessel: explicit, or drawn from the random area with this seed."""
        if self.poses is not None:
            return self.poses
        assert self.random_start is not None
        return draw_poses(self.random_start, self.vessels, self.seed if seed is None else seed, self.source)


def draw_poses(rs: RandomStart, n: int, seed: int, source: str) -> tuple[tuple[float, float, float], ...]:
    """n poses uniform in the box, at least min_spacing apart, headings uniform (deterministic)."""
    rng = np.random.default_rng(seed)
    poses: list[tuple[float, float, float]] = []
    tries = 0
    while len(poses) < n:
        tries += 1
        if tries > 10000 * n:
            raise ConfigError(source, "vessels.start.random",
                              f"cannot place {n} vessels {rs.min_spacing_m} m apart in the area")
        x = float(rng.uniform(*rs.x_range_m))
        y = float(rng.uniform(*rs.y_range_m))
        if all(math.hypot(x - px, y - py) >= rs.min_spacing_m for px, py, _ in poses):
            poses.append((x, y, float(rng.uniform(-math.pi, math.pi))))
    return tuple(poses)


# ---------------------------------------------------------------- helpers
class _Reader:
    """Typed access to one mapping of a YAML file, naming the file and key on refusal."""

    def __init__(self, source: str, data: Any, key: str, allowed: tuple[str, ...]) -> None:
        self.source = source
        self.key = key
        if not isinstance(data, Mapping):
            raise ConfigError(source, key or "<top>", f"expected a mapping, got {type(data).__name__}")
        for k in data:
            if k not in allowed:
                raise ConfigError(source, self._k(str(k)), f"unknown key (allowed: {', '.join(allowed)})")
        self.data = data

    def _k(self, k: str) -> str:
        return f"{self.key}.{k}" if self.key else k

    def has(self, k: str) -> bool:
        return k in self.data

    def raw(self, k: str, default: Any = None) -> Any:
        return self.data.get(k, default)

    def num(self, k: str, default: float | None = None, lo: float | None = None, hi: float | None = None) -> float:
        if k not in self.data:
            if default is None:
                raise ConfigError(self.source, self._k(k), "missing required key")
            return default
        return float(self._judged(k, float, lo, hi))

    def integer(self, k: str, default: int | None = None, lo: int | None = None, hi: int | None = None) -> int:
        if k not in self.data:
            if default is None:
                raise ConfigError(self.source, self._k(k), "missing required key")
            return default
        return int(self._judged(k, int, lo, hi))

    def _judged(self, k: str, typ: type, lo: float | None, hi: float | None) -> Any:
        """The value of key k held to the one parameter rule (usv_common.params.judge), or ConfigError."""
        value, why = judge(typ, {"min": lo, "max": hi, "unit": ""}, self.data[k])
        if why is not None:
            raise ConfigError(self.source, self._k(k), why)
        return value

    def text(self, k: str, default: str | None = None, choices: tuple[str, ...] | None = None) -> str:
        if k not in self.data:
            if default is None:
                raise ConfigError(self.source, self._k(k), "missing required key")
            return default
        v = self.data[k]
        if not isinstance(v, str):
            raise ConfigError(self.source, self._k(k), f"expected a string, got {brief(v)}")
        if choices is not None and v not in choices:
            raise ConfigError(self.source, self._k(k), f"expected one of {', '.join(choices)}, got {brief(v)}")
        return v

    def point(self, k: str, default: tuple[float, float] | None = None) -> tuple[float, float]:
        if k not in self.data:
            if default is None:
                raise ConfigError(self.source, self._k(k), "missing required key")
            return default
        return _point(self.source, self._k(k), self.data[k])

    def child(self, k: str, allowed: tuple[str, ...]) -> _Reader:
        return _Reader(self.source, self.data.get(k, {}), self._k(k), allowed)


def _point(source: str, key: str, v: Any, n: int = 2) -> Any:
    if (not isinstance(v, (list, tuple)) or len(v) != n
            or any(isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(float(c)) for c in v)):
        raise ConfigError(source, key, f"expected a list of {n} finite numbers, got {brief(v)}")
    return tuple(float(c) for c in v)


def build_params(raw: Mapping[str, Any], setting: str, source: str) -> Params:
    """Defaults, then the setting's overrides, then the file's (validated)."""
    groups: dict[str, Any] = {}
    if not isinstance(raw, Mapping):
        raise ConfigError(source, "params", f"expected a mapping of parameter groups, got {type(raw).__name__}")
    for k in raw:
        if k not in PARAM_GROUPS:
            raise ConfigError(source, f"params.{k}", f"unknown parameter group (allowed: {', '.join(PARAM_GROUPS)})")
    for name, cls in PARAM_GROUPS.items():
        base = build(cls, PAPER_OVERRIDES.get(name, {}), "<paper setting>", name) if setting == "paper" else None
        groups[name] = build(cls, raw.get(name), source, f"params.{name}", base=base)
    return Params(**groups)


def _parse_path(r: _Reader) -> Path:
    kind = r.text("type", choices=("line", "circle", "waypoints", "goal"))
    if kind == "line":
        return LinePath(r.point("start", (0.0, 0.0)), math.radians(r.num("heading_deg", 0.0)))
    if kind == "circle":
        return CirclePath(r.point("centre", (0.0, 0.0)), r.num("radius_m", lo=1.0, hi=1e5),
                          r.text("direction", "clockwise", ("clockwise", "anticlockwise")) == "clockwise",
                          math.radians(r.num("start_bearing_deg", 180.0)))
    if kind == "waypoints":
        pts = r.raw("points")
        if not isinstance(pts, list) or not pts:
            raise ConfigError(r.source, r._k("points"), "expected a non-empty list of [x, y] points")
        return WaypointPath(r.point("start", (0.0, 0.0)),
                            tuple(_point(r.source, r._k(f"points[{i}]"), p) for i, p in enumerate(pts)))
    return GoalPath(r.point("start", (0.0, 0.0)), math.radians(r.num("heading_deg", 0.0)), r.point("goal"))


def parse_scenario(data: Any, source: str, setting: str | None = None) -> Scenario:
    """Validate a scenario mapping; raise ConfigError naming the key on any problem."""
    top = _Reader(source, data, "", ("name", "description", "setting", "duration_s", "seed", "formation",
                                     "vessels", "path", "schedule", "obstacles", "params", "origin",
                                     "compare", "geofence"))
    name = top.text("name", FsPath(source).stem)
    setting = setting or top.text("setting", "default", SETTINGS)
    if setting not in SETTINGS:
        raise ConfigError(source, "setting", f"expected one of {', '.join(SETTINGS)}, got {brief(setting)}")
    raw_params = top.raw("params", {}) or {}
    params = build_params(raw_params, setting, source)

    fr = top.child("formation", ("shapes", "shape", "scale", "adapt"))
    shapes_raw = fr.raw("shapes")
    if not isinstance(shapes_raw, Mapping) or not shapes_raw:
        raise ConfigError(source, "formation.shapes", "expected a mapping of shape name -> list of [x, y] slots")
    shapes: dict[str, Shape] = {}
    for sname, slots in shapes_raw.items():
        key = f"formation.shapes.{sname}"
        if not isinstance(slots, list) or not slots:
            raise ConfigError(source, key, "expected a non-empty list of [x, y] slots (m, x ahead, y starboard)")
        shape = Shape(str(sname), tuple(_point(source, f"{key}[{i}]", s) for i, s in enumerate(slots)))
        try:
            check_shape(shape, params.leader.r0_m)
        except FormationError as exc:
            raise ConfigError(source, key, str(exc)) from None
        shapes[str(sname)] = shape
    shape_name = fr.text("shape", next(iter(shapes)))
    if shape_name not in shapes:
        raise ConfigError(source, "formation.shape", f"unknown shape {brief(shape_name)} (known: {', '.join(shapes)})")
    n_slots = len(shapes[shape_name].slots)
    if n_slots > MAX_VESSELS:
        raise ConfigError(source, f"formation.shapes.{shape_name}",
                          f"has {n_slots} slots, at most {MAX_VESSELS} vessels fit the fleet's system ids")
    for sname, sh in shapes.items():
        if len(sh.slots) != n_slots:
            raise ConfigError(source, f"formation.shapes.{sname}",
                              f"has {len(sh.slots)} slots, shape {brief(shape_name)} has {n_slots}")

    def scale_ok(value: float, key: str) -> float:
        f = params.formation
        try:
            check_scale(value, params.leader.r0_m, params.leader.r0_min_m, f.scale_min, f.scale_max)
        except FormationError as exc:
            raise ConfigError(source, key, str(exc)) from None
        return value

    scale = scale_ok(fr.num("scale", 1.0), "formation.scale")
    adapt = None
    if fr.has("adapt"):
        ar = fr.child("adapt", ("shapes", "scale_min"))
        names = ar.raw("shapes", []) or []
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise ConfigError(source, "formation.adapt.shapes", f"expected a list of shape names, got {names!r}")
        for i, n in enumerate(names):
            if n not in shapes:
                raise ConfigError(source, f"formation.adapt.shapes[{i}]",
                                  f"unknown shape {n!r} (known: {', '.join(shapes)})")
        smin = scale_ok(ar.num("scale_min"), "formation.adapt.scale_min") if ar.has("scale_min") else None
        if smin is not None and smin > scale:
            raise ConfigError(source, "formation.adapt.scale_min", f"{smin} is above the formation's scale {scale}")
        adapt = AdaptSpec(tuple(names), smin, shape_name, scale)

    vr = top.child("vessels", ("count", "start"))
    count = vr.integer("count", n_slots, 1, MAX_VESSELS)   # system ids 1..MAX_VESSELS, below the GS's
    if count != n_slots:
        raise ConfigError(source, "vessels.count", f"{count} vessels but shape {brief(shape_name)} has {n_slots} slots")
    st = vr.child("start", ("poses", "random"))
    poses = None
    random_start = None
    if st.has("poses") == st.has("random"):
        raise ConfigError(source, "vessels.start", "give exactly one of 'poses' or 'random'")
    if st.has("poses"):
        pr = st.raw("poses")
        if not isinstance(pr, list) or len(pr) != count:
            raise ConfigError(source, "vessels.start.poses", f"expected {count} poses [x_m, y_m, yaw_deg]")
        pts = [_point(source, f"vessels.start.poses[{i}]", p, 3) for i, p in enumerate(pr)]
        poses = tuple((x, y, math.radians(yd)) for x, y, yd in pts)
    else:
        rr = st.child("random", ("x_m", "y_m", "min_spacing_m"))
        xr = rr.point("x_m")
        yr = rr.point("y_m")
        if xr[0] >= xr[1] or yr[0] >= yr[1]:
            raise ConfigError(source, "vessels.start.random", "each range must be [low, high] with low < high")
        random_start = RandomStart(xr, yr, rr.num("min_spacing_m", 3.0, 0.0, 1000.0))

    path = _parse_path(top.child("path", ("type", "start", "heading_deg", "centre", "radius_m", "direction",
                                          "start_bearing_deg", "points", "goal")))
    if isinstance(path, GoalPath) and len(shapes) == 0:  # pragma: no cover - shapes checked above
        raise ConfigError(source, "path", "a goal path needs a formation")

    sched_raw = top.raw("schedule", []) or []
    if not isinstance(sched_raw, list):
        raise ConfigError(source, "schedule", "expected a list of {t_s, shape} or {t_s, scale} items")
    schedule = []
    last_t = -math.inf
    for i, item in enumerate(sched_raw):
        key = f"schedule[{i}]"
        ir = _Reader(source, item, key, ("t_s", "shape", "scale"))
        t = ir.num("t_s", lo=0.0)
        if t < last_t:
            raise ConfigError(source, f"{key}.t_s", "schedule items must be in time order")
        last_t = t
        if ir.has("shape") == ir.has("scale"):
            raise ConfigError(source, key, "give exactly one of 'shape' or 'scale'")
        if ir.has("shape"):
            sname = ir.text("shape")
            if sname not in shapes:
                raise ConfigError(source, f"{key}.shape", f"unknown shape {brief(sname)} (known: {', '.join(shapes)})")
            schedule.append(ScheduleItem(t, shape=sname))
        else:
            schedule.append(ScheduleItem(t, scale=scale_ok(ir.num("scale"), f"{key}.scale")))

    obs_raw = top.raw("obstacles", []) or []
    if not isinstance(obs_raw, list):
        raise ConfigError(source, "obstacles", "expected a list of {x_m, y_m, radius_m[, vx_m_s, vy_m_s]}")
    if len(obs_raw) > MAX_OBSTACLES:
        raise ConfigError(source, "obstacles", f"{len(obs_raw)} obstacles, at most {MAX_OBSTACLES} allowed")
    obs = []
    for i, item in enumerate(obs_raw):
        orr = _Reader(source, item, f"obstacles[{i}]", ("x_m", "y_m", "radius_m", "vx_m_s", "vy_m_s"))
        obs.append((orr.num("x_m"), orr.num("y_m"), orr.num("radius_m", lo=0.01, hi=1e4),
                    orr.num("vx_m_s", 0.0, -20.0, 20.0), orr.num("vy_m_s", 0.0, -20.0, 20.0)))
    obstacles = np.array(obs, dtype=float).reshape(-1, 5)

    orr = top.child("origin", ("lat_deg", "lon_deg", "alt_m"))
    origin = Origin(orr.num("lat_deg", DEFAULT_ORIGIN[0], -89.0, 89.0),
                    orr.num("lon_deg", DEFAULT_ORIGIN[1], -180.0, 180.0),
                    orr.num("alt_m", DEFAULT_ORIGIN[2], -500.0, 9000.0))
    from onboard.config import parse_geofence
    geofence = parse_geofence(top.raw("geofence"), source)
    if geofence is not None:
        from usv_common.geometry import inside_polygon
        for i, (x, y, _) in enumerate(poses or ()):
            if not inside_polygon(x, y, geofence):
                raise ConfigError(source, f"vessels.start.poses[{i}]", "starts outside the geofence")
    compare = None
    if top.has("compare"):
        cr = top.child("compare", ("use_route", "field_count", "radius_min_m", "radius_max_m"))
        use_route = cr.raw("use_route", False)
        if not isinstance(use_route, bool):
            raise ConfigError(source, "compare.use_route", f"expected true or false, got {brief(use_route)}")
        lo = cr.num("radius_min_m", 1.0, 0.1, 50.0)
        compare = CompareSpec(use_route, cr.integer("field_count", 15, 0, 200), lo,
                              cr.num("radius_max_m", 3.0, lo, 50.0))
        if not isinstance(path, GoalPath):
            raise ConfigError(source, "compare", "a DWA comparison needs a goal path (path.type: goal)")
    return Scenario(source=source, name=name, description=top.text("description", ""), setting=setting,
                    duration_s=top.num("duration_s", lo=0.1, hi=1e6), seed=top.integer("seed", 0, 0, 2**32 - 1),
                    shapes=shapes, shape=shape_name, scale=scale, vessels=count, poses=poses,
                    random_start=random_start, path=path, schedule=tuple(schedule), obstacles=obstacles,
                    params=params, raw_params=raw_params, origin=origin, compare=compare, geofence=geofence,
                    adapt=adapt)


def load_scenario(path: str | FsPath, setting: str | None = None) -> Scenario:
    """Read and validate a scenario file."""
    return parse_scenario(read_yaml(path), str(path), setting)
