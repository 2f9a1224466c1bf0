"""The autopilot's parameters as a GCS sees them: ArduPilot names over usv-sim's declared fields.

Every parameter is declared once, with unit, range and default, as a field of
:class:`ServerParams` (the autopilot) or :class:`~sim_vehicle.hull.HullParams`
(the simulated hull, its rate loops and its water); :data:`TABLE` gives each a
MAVLink name (ArduPilot's where ArduPilot has one, ``SIM_*`` for the
simulator's own, as ArduPilot SITL) and a scale (MAVLink value = field x scale,
e.g. CRUISE_THROTTLE in percent over a throttle fraction).  Ranges are the
declared ones, scaled.

:class:`ParamTable` is pure (no sockets, no clock, no files): it answers a
value by name or index and applies a set, range-checked against the
declaration and the cross-field checks of its group, or refuses it with the
reason.  Parameters marked ``reboot`` (ArduPilot's @RebootRequired, e.g.
SYSID_THISMAV) are stored and reported at once but act at the next start.

The parameter file (:func:`read_param_file`, :func:`write_param_file`) is
ArduPilot's ``.parm`` text, ``NAME VALUE`` per line, which MAVProxy's ``param
load`` also reads; it holds the values set since the first start.

Departures from ArduPilot, on purpose: a set out of the declared range, of a
non-integer value to an integer parameter, or of NaN/inf is refused (ArduPilot
range-checks only in the GCS, and drops NaN silently); the refusal is answered
with the old value and a STATUSTEXT, as ArduPilot answers a read-only write.
"""
from __future__ import annotations

import dataclasses
import logging
import math
import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from collections.abc import Mapping

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sim_vehicle.errors import SimValueError
from sim_vehicle.hull import HullParams
from usv_common.params import check_declared, param

log = logging.getLogger(__name__)

PARAM_ID_LEN = 16                    # chars of PARAM_VALUE.param_id
SYSID_THISMAV = "SYSID_THISMAV"


@dataclass(frozen=True)
class ServerParams:
    """Autopilot parameters of the simulated vessel (ArduPilot names in the docs)."""

    guid_timeout_s: float = param(3.0, "s", 0.1, 60.0,
                                   "GUID_TIMEOUT: stop when speed/turn targets stop for this long")
    loit_radius_m: float = param(2.0, "m", 0.0, 100.0, "LOIT_RADIUS: loiter holds station within this")
    loiter_speed_gain_1_s: float = param(0.5, "1/s", 0.01, 10.0,
                                          "LOIT_SPEED_GAIN: loiter speed per metre outside the radius")
    wp_speed_m_s: float = param(2.0, "m/s", 0.1, 20.0, "WP_SPEED: cap on guided speed targets and waypoint speed")
    wp_radius_m: float = param(2.0, "m", 0.1, 100.0,
                                "WP_RADIUS: a position target is reached within this distance")
    rtl_speed_m_s: float = param(0.0, "m/s", 0.0, 20.0, "RTL_SPEED: speed home in RTL; 0 = WP_SPEED")
    mis_done_behave: int = param(0, "-", 0, 1, "MIS_DONE_BEHAVE: at the end of an AUTO mission 0 hold, 1 loiter")
    heading_gain_1_s: float = param(1.5, "1/s", 0.05, 20.0,
                                     "ATC_STR_ANG_P: turn rate per radian of heading error")
    fs_gcs_enable: int = param(0, "-", 0, 2, "FS_GCS_ENABLE: 0 off, 1 on, 2 on but AUTO continues")
    fs_gcs_timeout_s: float = param(5.0, "s", 2.0, 120.0,
                                     "FS_GCS_TIMEOUT: no heartbeat from SYSID_MYGCS for this long is a GCS loss")
    fs_timeout_s: float = param(1.5, "s", 1.0, 100.0,
                                 "FS_TIMEOUT: a failsafe condition must persist this long before FS_ACTION")
    fs_action: int = param(2, "-", 0, 6, "FS_ACTION: 0 none, 1 RTL, 2 HOLD, 3 SmartRTL or RTL, "
                                          "4 SmartRTL or HOLD, 5 disarm, 6 LOITER or HOLD")
    sysid_mygcs: int = param(255, "-", 1, 255, "SYSID_MYGCS: the GCS whose heartbeats keep the GCS failsafe off")
    batt_capacity_mah: int = param(10000, "mAh", 1, 1000000, "BATT_CAPACITY: battery capacity")
    battery_voltage_v: float = param(12.6, "V", 0.0, 60.0, "SIM_BATT_VOLTAGE: voltage of the full battery at rest")
    batt_max_current_a: float = param(20.0, "A", 0.0, 500.0,
                                       "SIM_BATT_MAX_A: motor current at full thrust (idle draw comes on top)")
    batt_resistance_ohm: float = param(0.05, "Ohm", 0.0, 1.0, "SIM_BATT_RES: internal resistance (voltage sag)")
    stream_rate_hz: float = param(1.0, "Hz", 0.05, 50.0,
                                   "default rate of each telemetry message (ArduPilot SRn_* groups)")
    sim_rate_hz: float = param(50.0, "Hz", 5.0, 1000.0, "physics and autopilot rate, in simulated time")

    def check(self) -> None:
        """Raise ValueError (ParamError) naming the field when a value does not fit its declaration."""
        check_declared(self)


@dataclass(frozen=True)
class ParamSpec:
    """One MAVLink parameter over one declared field: group "server", "hull" or "sysid"."""

    name: str
    group: str
    field: str = ""
    scale: float = 1.0            # MAVLink value = field value x scale
    reboot: bool = False          # stored and reported now, acts at the next start


def _s(name: str, fld: str, **kw: Any) -> ParamSpec:
    return ParamSpec(name, "server", fld, **kw)


def _h(name: str, fld: str, **kw: Any) -> ParamSpec:
    return ParamSpec(name, "hull", fld, **kw)


# In ArduPilot's spirit: vehicle ids, guided/loiter/waypoint navigation, failsafes, battery, then the
# rate loops (ATC_*, CRUISE_*) and the simulated hull and water (SIM_*).  The order is the index order.
TABLE: tuple[ParamSpec, ...] = (
    ParamSpec(SYSID_THISMAV, "sysid", reboot=True),
    _s("SYSID_MYGCS", "sysid_mygcs"),
    _s("GUID_TIMEOUT", "guid_timeout_s"),
    _s("LOIT_RADIUS", "loit_radius_m"),
    _s("LOIT_SPEED_GAIN", "loiter_speed_gain_1_s"),
    _s("WP_SPEED", "wp_speed_m_s"),
    _s("WP_RADIUS", "wp_radius_m"),
    _s("RTL_SPEED", "rtl_speed_m_s"),
    _s("MIS_DONE_BEHAVE", "mis_done_behave"),
    _s("ATC_STR_ANG_P", "heading_gain_1_s"),
    _s("FS_ACTION", "fs_action"),
    _s("FS_TIMEOUT", "fs_timeout_s"),
    _s("FS_GCS_ENABLE", "fs_gcs_enable"),
    _s("FS_GCS_TIMEOUT", "fs_gcs_timeout_s"),
    _s("BATT_CAPACITY", "batt_capacity_mah"),
    _s("SIM_BATT_VOLTAGE", "battery_voltage_v"),
    _s("SIM_BATT_MAX_A", "batt_max_current_a"),
    _s("SIM_BATT_RES", "batt_resistance_ohm"),
    _h("CRUISE_SPEED", "cruise_speed_m_s"),
    _h("CRUISE_THROTTLE", "cruise_throttle", scale=100.0),
    _h("ATC_SPEED_P", "atc_speed_p"),
    _h("ATC_SPEED_I", "atc_speed_i"),
    _h("ATC_SPEED_IMAX", "atc_speed_imax"),
    _h("ATC_STR_RAT_FF", "atc_str_rat_ff"),
    _h("ATC_STR_RAT_P", "atc_str_rat_p"),
    _h("ATC_STR_RAT_I", "atc_str_rat_i"),
    _h("ATC_STR_RAT_IMAX", "atc_str_rat_imax"),
    _h("SIM_SPEED_MAX", "max_speed_m_s"),
    _h("SIM_TURN_RATE", "max_yaw_rate_rad_s"),
    _h("SIM_ACCEL_MAX", "max_accel_m_s2"),
    _h("SIM_DECEL_MAX", "max_decel_m_s2"),
    _h("SIM_TURN_ACC_MAX", "max_yaw_accel_rad_s2"),
    _h("SIM_TAU_SPEED", "tau_speed_s"),
    _h("SIM_TAU_TURN", "tau_yaw_rate_s"),
    _h("SIM_CURR_N", "current_north_m_s"),
    _h("SIM_CURR_E", "current_east_m_s"),
    _h("SIM_CURR_VAR", "current_variation_m_s"),
    _h("SIM_CURR_TAU", "current_correlation_s"),
    _h("SIM_CURR_SEED", "current_seed", reboot=True),
    _h("SIM_WIND_DRIFT_N", "wind_drift_north_m_s"),
    _h("SIM_WIND_DRIFT_E", "wind_drift_east_m_s"),
    _h("SIM_POS_NOISE", "position_noise_m"),
    _h("SIM_HDG_NOISE", "heading_noise_rad"),
)
BY_NAME: dict[str, int] = {spec.name: i for i, spec in enumerate(TABLE)}
_GROUPS: dict[str, type] = {"server": ServerParams, "hull": HullParams}
_SYSID_RANGE = (1, 255)


@dataclass(frozen=True)
class ParamInfo:
    """What the protocol needs of one parameter: range (MAVLink units), integer or not, unit, meaning."""

    lo: float
    hi: float
    integer: bool
    unit: str
    doc: str

    @property
    def mav_type(self) -> int:
        """MAV_PARAM_TYPE as ArduPilot's AP_Int8/16/32 and AP_Float would report it."""
        if not self.integer:
            return int(mavlink2.MAV_PARAM_TYPE_REAL32)
        if -128 <= self.lo and self.hi <= 127:
            return int(mavlink2.MAV_PARAM_TYPE_INT8)
        if -32768 <= self.lo and self.hi <= 32767:
            return int(mavlink2.MAV_PARAM_TYPE_INT16)
        return int(mavlink2.MAV_PARAM_TYPE_INT32)


def info(spec: ParamSpec) -> ParamInfo:
    """The declared range, scaled to MAVLink units."""
    if spec.group == "sysid":
        return ParamInfo(*_SYSID_RANGE, True, "-", "SYSID_THISMAV: MAVLink system id (at the next start)")
    f = {f.name: f for f in dataclasses.fields(_GROUPS[spec.group])}[spec.field]
    meta = f.metadata
    return ParamInfo(meta["min"] * spec.scale, meta["max"] * spec.scale, f.type in ("int", int),
                     meta["unit"] if spec.scale == 1.0 else "%", meta["doc"])


def float32(value: float) -> float:
    """The value as PARAM_VALUE's float carries it."""
    return float(struct.unpack("<f", struct.pack("<f", value))[0])


class ParamRefused(SimValueError):
    """A set that is not applied; the message says why (for the STATUSTEXT)."""


def check_value(spec: ParamSpec, value: float) -> float:
    """The value to store, or ParamRefused with the allowed range (in MAVLink units).

    Not a second rule: the range is the declaration's (scaled), and :meth:`ParamTable.set` then holds the
    new group to usv_common.params' one rule (``check``).  What this adds is the link's part: PARAM_SET
    carries a float32, so a boundary value may arrive a hair outside and is taken as the boundary.
    """
    meta = info(spec)
    if not math.isfinite(value):
        raise ParamRefused(f"{value} is not a number")
    if meta.integer and value != round(value):
        raise ParamRefused(f"{value:g} is not an integer")
    # float32 rounding may put a boundary value a hair outside: allow that much.
    tol = 1e-6 * max(abs(meta.lo), abs(meta.hi), 1.0)
    if not meta.lo - tol <= value <= meta.hi + tol:
        raise ParamRefused(f"{value:g} outside [{meta.lo:g}, {meta.hi:g}]")
    return float(round(value)) if meta.integer else min(max(value, meta.lo), meta.hi)


class ParamTable:
    """The live parameters (ServerParams, HullParams, system id) behind the MAVLink names.

    ``stored`` holds every value set since the first start (what the parameter file keeps);
    a reboot parameter's stored value is reported but not applied until the next start.
    """

    def __init__(self, server: ServerParams, hull: HullParams, sysid: int,
                 stored: Mapping[str, float] | None = None) -> None:
        self.server = server
        self.hull = hull
        self.sysid = sysid
        self.stored: dict[str, float] = dict(stored or {})

    def __len__(self) -> int:
        return len(TABLE)

    def value(self, index: int) -> float:
        """MAVLink value of TABLE[index] (a reboot parameter: its stored value)."""
        spec = TABLE[index]
        if spec.reboot and spec.name in self.stored:
            return self.stored[spec.name]
        if spec.group == "sysid":
            return float(self.sysid)
        return float(getattr(self.server if spec.group == "server" else self.hull, spec.field)) * spec.scale

    def set(self, index: int, value: float) -> float:
        """Apply (or, for a reboot parameter, store) a value; the value now reported.

        Raises ParamRefused, leaving everything unchanged, when the value is out of its declared range
        or breaks its group's cross-field check (e.g. a current faster than the hull).
        """
        spec = TABLE[index]
        value = check_value(spec, value)
        if not spec.reboot:
            raw = value / spec.scale
            change: dict[str, Any] = {spec.field: int(raw) if info(spec).integer else raw}
            try:
                if spec.group == "server":
                    server = dataclasses.replace(self.server, **change)
                    server.check()
                    self.server = server
                else:
                    hull = dataclasses.replace(self.hull, **change)
                    hull.check()
                    self.hull = hull
            except ValueError as exc:
                raise ParamRefused(str(exc).split(": ", 1)[-1]) from None
        self.stored[spec.name] = value
        return self.value(index)


def apply_stored(server: ServerParams, hull: HullParams, sysid: int, stored: Mapping[str, float],
                 source: str) -> ParamTable:
    """A table booted from a parameter file's values: reboot parameters act now; ValueError names the bad line."""
    table = ParamTable(server, hull, sysid)
    for name, value in stored.items():
        index = BY_NAME.get(name)
        if index is None:
            raise SimValueError(f"{source}: {name}: unknown parameter")
        spec = TABLE[index]
        try:
            value = check_value(spec, value)
            if spec.group == "sysid":
                table.sysid = int(value)
            elif spec.reboot:
                seed: dict[str, Any] = {spec.field: int(value / spec.scale)}
                table.hull = dataclasses.replace(table.hull, **seed)
            else:
                table.set(index, value)
        except ParamRefused as exc:
            raise SimValueError(f"{source}: {name}: {exc}") from None
        table.stored[name] = value
    return table


def read_param_file(path: Path) -> dict[str, float]:
    """``NAME VALUE`` (or ``NAME,VALUE``) per line, ``#`` comments; {} when the file does not exist yet.

    Raises ValueError with the file and line for a line that is not a name and a number.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return {}
    out: dict[str, float] = {}
    for n, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.replace(",", " ").split()
        try:
            if len(parts) != 2 or len(parts[0]) > PARAM_ID_LEN:
                raise ValueError
            out[parts[0]] = float(parts[1])
        except ValueError:
            raise SimValueError(f"{path}:{n}: expected NAME VALUE, got {line!r}") from None
    return out


def write_param_file(path: Path, stored: Mapping[str, float]) -> None:
    """Replace the file atomically (write a sibling, then rename), so a crash never leaves half a file."""
    tmp = path.with_name(path.name + ".tmp")
    body = "".join(f"{name} {value:.9g}\n" for name, value in sorted(stored.items()))
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write("# usv-sim parameters set from a GCS (ArduPilot .parm format)\n" + body)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


# ------------------------------------------------------------------ protocol
def param_value(table: ParamTable, index: int) -> Any:
    """PARAM_VALUE of TABLE[index], with the count and index a GCS checks its list against."""
    spec = TABLE[index]
    return mavlink2.MAVLink_param_value_message(spec.name.encode("ascii"), float32(table.value(index)),
                                                info(spec).mav_type, len(TABLE), index)


def param_id(raw: Any) -> str:
    """PARAM_*.param_id as a name: NUL-padded up to 16 chars (pymavlink gives str or bytes)."""
    text = raw.decode("ascii", "replace") if isinstance(raw, (bytes, bytearray)) else str(raw)
    return text.split("\x00", 1)[0]
