"""The operator's usv-gs subcommands to a running ground station over its signed control link: status,
shape, scale, goto, hold, resume, abort and release, with what they print.

(Not named operator.py: that would shadow the standard library's operator module when a file of this
folder is run as a script.)
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from usv_cli.common import EXIT_FAIL, EXIT_NO_GS, EXIT_OK, EXIT_USAGE, _number


def _scale_range() -> tuple[float, float]:
    """The widest scale any mission can allow: the declared bounds of formation.scale_min and scale_max."""
    import dataclasses

    from groundstation.config import FormationParams
    meta = {f.name: f.metadata for f in dataclasses.fields(FormationParams)}
    return float(meta["scale_min"]["min"]), float(meta["scale_max"]["max"])


def check_goto(x: float, y: float, latlon: bool) -> str | None:
    """Why a goto's numbers cannot be a goal (before anything is sent), or None."""
    from groundstation.control import GOAL_MAX_M
    if latlon:
        if not (-90.0 <= x <= 90.0 and -180.0 <= y <= 180.0):
            return f"latitude {x:g} must be in [-90, 90] and longitude {y:g} in [-180, 180] degrees"
    elif max(abs(x), abs(y)) > GOAL_MAX_M:
        return f"goal ({x:g}, {y:g}) m is farther than {GOAL_MAX_M:g} m from the formation origin"
    return None


def _gs_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--gs", default=None, metavar="NAME", help="which running ground station (needed when several run)")
    p.add_argument("--timeout", type=_number(0.0, 600.0, "--timeout", lo_open=True), default=3.0,
                   help="seconds to wait for the answer, (0, 600]")


def _release_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("sysid", type=int, choices=range(1, 250), metavar="SYSID",
                   help="the vessel's system id, as usv-gs status shows it (1-249)")
    _gs_arg(p)


def _shape_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", help="a shape of the mission file")
    _gs_arg(p)


def _scale_args(p: argparse.ArgumentParser) -> None:
    lo, hi = _scale_range()
    p.add_argument("l", type=_number(lo, hi, "scale"),
                   help=f"the new scale l of eq. 6, in [{lo:g}, {hi:g}] "
                        "(refused outside what eq. 11 and the mission allow)")
    _gs_arg(p)


def _goto_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("x", type=_number(-math.inf, math.inf, "X"),
                   help="goal north of the formation origin (m), or latitude with --latlon (deg)")
    p.add_argument("y", type=_number(-math.inf, math.inf, "Y"),
                   help="goal east of the formation origin (m), or longitude with --latlon (deg)")
    p.add_argument("--latlon", action="store_true", help="X Y are latitude and longitude in degrees")
    _gs_arg(p)


def _status_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print JSON instead of the table")
    p.add_argument("--watch", type=_number(0.1, 3600.0, "--watch"), default=None, metavar="S",
                   help="refresh every S seconds until Ctrl-C, [0.1, 3600]")
    _gs_arg(p)


def _command_of(args: argparse.Namespace) -> tuple[int, dict[str, Any]]:
    from groundstation import control as c
    name = args.command
    if name == "shape":
        return c.CMD_SHAPE, {"text": args.name}
    if name == "scale":
        return c.CMD_SCALE, {"param1": args.l}
    if name == "goto":
        if args.latlon:
            return c.CMD_GOTO_LATLON, {"lat": args.x, "lon": args.y}
        return c.CMD_GOTO, {"param1": args.x, "param2": args.y}
    if name == "release":
        return c.CMD_RELEASE, {"param1": float(args.sysid)}
    return {"hold": c.CMD_HOLD, "resume": c.CMD_RESUME, "abort": c.CMD_ABORT}[name], {}


def _ask(args: argparse.Namespace, cmd: int, **kw: Any) -> Any:
    """(ground station, reply) for one command, or the exit code of why there is none."""
    from groundstation import control as c
    try:
        gs = c.find(args.gs)
        return gs, c.send_command(int(gs["port"]), cmd, timeout_s=args.timeout, key=bytes.fromhex(gs["key"]), **kw)
    except c.RegistryRefused as exc:
        print(f"usv-gs {args.command}: refused: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except c.Ambiguous as exc:
        print(f"usv-gs {args.command}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except c.NoGroundStation as exc:
        print(f"usv-gs {args.command}: {exc}", file=sys.stderr)
        return EXIT_NO_GS


def cmd_operator(args: argparse.Namespace) -> int:
    if args.command == "goto":
        why = check_goto(args.x, args.y, args.latlon)
        if why is not None:
            print(f"usv-gs goto: {why}", file=sys.stderr)
            return EXIT_USAGE
    cmd, kw = _command_of(args)
    got = _ask(args, cmd, **kw)
    if isinstance(got, int):
        return got
    gs, reply = got
    print(f"{gs['name']}: {'accepted' if reply.ok else 'refused'}: {reply.text}")
    return EXIT_OK if reply.ok else EXIT_FAIL


def status_rows(status: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per vessel from a status answer."""
    import dataclasses
    from usv_common.mavlink.codec import ShapeAssembler
    asm = ShapeAssembler()
    ann = None
    for m in status.get("shape_chunks", []):
        ann = asm.add(m) or ann
    links = status["links"]
    # bring every vessel's last state to the same instant (states arrive at their own times)
    vessels = {}
    for v, s in status["vessels"].items():
        age = links.get(v, {}).get("state_age_s", 0.0)
        if s is not None and math.isfinite(age) and 0.0 < age < 5.0 and math.isfinite(s.yaw_rad):
            if math.isfinite(s.hull_vx_m_s) and math.isfinite(s.hull_vy_m_s):
                dx, dy = s.hull_vx_m_s * age, s.hull_vy_m_s * age
            else:
                dx, dy = s.speed_m_s * math.cos(s.yaw_rad) * age, s.speed_m_s * math.sin(s.yaw_rad) * age
            s = dataclasses.replace(s, hull_x_m=s.hull_x_m + dx, hull_y_m=s.hull_y_m + dy,
                                    target_x_m=s.target_x_m + dx, target_y_m=s.target_y_m + dy)
        vessels[v] = s
    scale = status.get("mission", {}).get("scale", 1.0)
    rows = []
    for v in sorted(set(vessels) | set(links)):
        s, ln = vessels.get(v), links.get(v, {})
        row: dict[str, Any] = {"vessel": v, "sysid": v + 1, "slot": s.slot if s else None,
                               "mode": ln.get("mode"), "armed": ln.get("armed"), "link_age_s": ln.get("age_s"),
                               "lost": ln.get("lost"), "x_m": s.hull_x_m if s else None,
                               "y_m": s.hull_y_m if s else None, "speed_m_s": s.speed_m_s if s else None,
                               "tracking_error_m": None, "neighbour_error_m": None,
                               "drift_x_m_s": s.drift_x_m_s if s else None,
                               "drift_y_m_s": s.drift_y_m_s if s else None,
                               "override": bool(s.health & 64) if s else False,
                               "health": s.health if s else None}
        if s is not None and math.isfinite(s.target_x_m):
            row["tracking_error_m"] = math.hypot(s.hull_x_m - s.target_x_m, s.hull_y_m - s.target_y_m)
        if s is not None and ann is not None and 0 <= s.slot < len(ann.shape.slots):
            worst = 0.0
            for u, o in vessels.items():
                if u == v or not (0 <= o.slot < len(ann.shape.slots)):
                    continue
                a, b = ann.shape.slots[s.slot], ann.shape.slots[o.slot]
                design = scale * math.hypot(a[0] - b[0], a[1] - b[1])
                worst = max(worst, abs(math.hypot(s.hull_x_m - o.hull_x_m, s.hull_y_m - o.hull_y_m) - design))
            row["neighbour_error_m"] = worst
        rows.append(row)
    return rows


def _drift_text(r: dict[str, Any]) -> str:
    """The drift estimate as speed and the direction it sets toward (degrees from north)."""
    x, y = r.get("drift_x_m_s"), r.get("drift_y_m_s")
    if x is None or y is None:
        return f"{'-':>9} {'-':>4}"
    return f"{math.hypot(x, y):>9.2f} {math.degrees(math.atan2(y, x)) % 360.0:>4.0f}"


def airtime_lines(doc: dict[str, Any] | None) -> list[str]:
    """The status table's airtime lines from the ground station's airtime document."""
    if not doc:
        return []
    def pct(x: Any) -> str:
        return f"{100 * x:.0f} %" if isinstance(x, (int, float)) else "-"
    cap = doc.get("capacity")
    out = [f"airtime: sent {doc.get('sent_b_s') or 0:.0f} B/s, heard {doc.get('heard_b_s') or 0:.0f} B/s"
           + (f", measured {pct(doc.get('measured'))} of {cap} (planned {pct(doc.get('planned'))}, target "
              f"{pct(doc.get('target'))}, {doc.get('verdict')})" if cap else " (no link capacity declared)")]
    cut = doc.get("cut") or {}
    if cut:
        out.append(("airtime OVERLOAD, at the floors: " if doc.get("verdict") == "overload" else "airtime cut: ")
                   + ", ".join(f"{k} {v[0]:g} -> {v[1]:g} Hz" for k, v in cut.items()))
    if doc.get("over_plan"):
        out.append("airtime ABOVE PLAN: does every vessel declare the same params.link.capacity?")
    return out


def cmd_status(args: argparse.Namespace) -> int:
    import time as _time

    from groundstation import control as c
    from usv_common.mavlink.ids import MODE_NAMES
    while True:
        got = _ask(args, c.CMD_STATUS)
        if isinstance(got, int):
            return got
        gs, reply = got
        st = reply.status or {}
        rows = status_rows(st)
        mission = st.get("mission", {})
        if args.json:
            print(json.dumps({"ground_station": gs["name"], "answer": reply.text, "mission": mission, "vessels": rows,
                              "airtime": st.get("airtime")}, default=str))
        else:
            gd = mission.get("goal_distance_m")
            print(f"{gs['name']}: {reply.text}; t = {mission.get('time_s', 0.0):.1f} s; shape "
                  f"{mission.get('shape')} (v{mission.get('shape_version')}) scale {mission.get('scale', 1.0):.2f}"
                  + (f"; {gd:.1f} m to the goal" if gd is not None else ""))
            print(f"{'slot':>4} {'sysid':>5} {'mode':>8} {'armed':>5} {'link s':>6} {'north m':>8} {'east m':>8} "
                  f"{'speed':>6} {'track m':>7} {'nbr err m':>9} {'drift m/s':>9} {'from':>4}")
            for r in rows:
                def f(key: str, fmt: str, r: dict[str, Any] = r) -> str:
                    v = r[key]
                    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)
                mode = MODE_NAMES.get(r["mode"], str(r["mode"])) if r["mode"] is not None else "-"
                print(f"{f('slot', 'd'):>4} {r['sysid']:>5} {mode:>8} {('yes' if r['armed'] else 'no'):>5} "
                      f"{f('link_age_s', '.1f'):>6} {f('x_m', '.1f'):>8} {f('y_m', '.1f'):>8} "
                      f"{f('speed_m_s', '.2f'):>6} "
                      f"{f('tracking_error_m', '.2f'):>7} {f('neighbour_error_m', '.2f'):>9} {_drift_text(r)}"
                      + ("  LOST" if r["lost"] else "") + ("  OUTSIDE FENCE" if (r["health"] or 0) & 32 else "")
                      + ("  OPERATOR OVERRIDE" if r["override"] else ""))
            for line in airtime_lines(st.get("airtime")):
                print(line)
        if args.watch is None:
            return EXIT_OK
        sys.stdout.flush()
        _time.sleep(args.watch)
