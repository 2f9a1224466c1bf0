"""Link budget of the fleet: the airtime allocation per radio preset, then the 57,600 baud analysis.

Run: .venv/bin/python benchmarks/bench_link_budget.py [--json FILE] [--vessels 12,24,30]

First table (the airtime allocation, usv_common.airtime): per radio preset
(sik57, sik250, mesh) and fleet size (12, 24, 30 signed vessels), the rates
every process computes for that capacity (fleet_allocation: nominal full-frame
sizes, the shared topology: each packet once on the air, vessels hear each
other, nothing forwarded), and the air utilisation those rates give by the
emulator's accounting (usv_common.radio_model.predict_utilisation) on flows
built from the real encoded sizes measured below.  "running" is the steady
mission (structure, heartbeats, states, GCS relay); "announcing" adds the
origin + shape repeats and their acks (only until every vessel acknowledges).
--json FILE writes these rows, for a comparison with the emulator's radio.json.

Second part, unchanged: the bytes-per-second analysis at the default rates.

Sizes are real encoded sizes: every message is packed with
usv_common.mavlink.codec.FleetCodec (MAVLink 2, trailing-zero truncation
included) with realistic field values, once unsigned and once signed by
pymavlink (secret key set, sign_outgoing on: + 13 bytes).  Rates are the
code's defaults: FormationParams.rate_hz (USV_STRUCTURE), LinkParams.
state_rate_hz (USV_STATE per vessel), onboard.process.HEARTBEAT_PERIOD_S (the
onboard's HEARTBEAT on the fleet link), groundstation.process.
ANNOUNCE_PERIOD_S (origin + shape repeats until acknowledged).

Each packet is counted once on the air (one broadcast radio channel, both
directions sharing 57,600 baud = 5,760 B/s with 8N1 framing).  Two topologies:
- relay: the ground station re-sends each vessel's state once (what
  groundstation.process does; needed when vessels cannot hear each other);
- direct: vessels hear each other's states; nothing is forwarded (MAVLink
  routing does not send a packet back out on the link it came in on).
The ground station's own HEARTBEAT (1 Hz, MAVLink's GCS convention) is
counted.  Each vessel's onboard also relays
its autopilot for a ground control station: the autopilot's HEARTBEAT (1 Hz)
always, GLOBAL_POSITION_INT and ATTITUDE at LinkParams.gcs_rate_hz, SYS_STATUS,
VFR_HUD, GPS_RAW_INT and BATTERY_STATUS at LinkParams.gcs_status_rate_hz
(answers, such as COMMAND_ACK and PARAM_VALUE, only when asked: not counted);
shown apart ("gcs") and without it.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _fleet  # noqa: E402

import groundstation.process as gsp  # noqa: E402
import onboard.process as obp  # noqa: E402
from groundstation.config import FormationParams  # noqa: E402
from onboard.config import LinkParams  # noqa: E402
from usv_common.mavlink.ids import GS_SYSID  # noqa: E402
from usv_common.geo import Origin  # noqa: E402
from usv_common.mavlink.codec import CHUNK, FleetCodec  # noqa: E402
from usv_common.messages import MissionState, ShapeAnnouncement, StructureBroadcast, VesselState  # noqa: E402
from usv_common.virtual_structure import Shape, StructureFrame  # noqa: E402
from usv_common.airtime import PacketSizes, fleet_streams  # noqa: E402
from usv_common.mavlink.budget import AirtimeSettings, default_rates, fleet_allocation  # noqa: E402
from usv_common.airtime import preset_capacity  # noqa: E402

PRESET_NAMES = ("sik57", "sik250", "mesh")
PRESET_SIZES = (12, 24, 30)


def radio_model() -> tuple[Any, str]:
    """usv_common.radio_model: the emulator's own air-time accounting."""
    from usv_common import radio_model as rm
    return rm, "usv_common.radio_model"


CAPACITY_B_S = 57600 / 10.0      # 8N1: 10 bits per byte on the serial side
SIZES = (3, 12, 24)
SIGNING_EXTRA_B = 13


def codec(sysid: int, comp: int, signed: bool) -> FleetCodec:
    c = FleetCodec(sysid, comp)
    if signed:
        c.mav.signing.secret_key = bytes(range(32))
        c.mav.signing.link_id = 1
        c.mav.signing.timestamp = 1
        c.mav.signing.sign_outgoing = True
    return c


def sizes(n: int, signed: bool) -> dict[str, Any]:
    """Mean encoded bytes per packet of each kind, for a fleet of n."""
    gs = codec(GS_SYSID, gsp.GS_COMPONENT, signed)
    slots = _fleet.grid_slots(n)
    frame = StructureFrame(123.456, -78.9, 0.71, 0.69, 0.01, -0.02, 0.785, 0.012, -0.001, 1.0, 0.0, 0.0)
    structure = len(gs.pack(gs.structure(StructureBroadcast(321.5, MissionState.RUNNING, 3, frame))))
    o = Origin(-35.363261, 149.165230, 584.0)
    origin = len(gs.pack(gs.origin(o.lat_deg, o.lon_deg, o.alt_m)))
    ann = ShapeAnnouncement(3, Shape("grid", tuple(slots)), tuple(range(n)))
    shape_packets = [len(gs.pack(m)) for m in gs.shape(ann)]
    gs_hb = len(gs.pack(gs.mod.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)))
    states, hbs, acks, relay_hb, relay_tm, relay_st = [], [], [], [], [], []
    each_tm: list[list[int]] = [[], []]
    each_st: list[list[int]] = [[], [], [], []]
    for i in range(n):
        v = codec(i + 1, 191, signed)
        x, y = 123.4 + slots[i][0], -78.9 + slots[i][1]
        vs = VesselState(321.45, i, i, x + 0.03, y - 0.02, 0.71, 0.69, x, y, 0.79, 0.99, 0, 3, x + 0.01, y, 1.0, 0.01)
        states.append(len(v.pack(v.state(vs))))
        hbs.append(len(v.pack(v.mod.MAVLink_heartbeat_message(11, 8, 0, 15, 4, 3))))
        acks.append(len(v.pack(v.shape_ack(3, i))))
        # the autopilot's own messages the onboard relays for a GCS (re-packed under the autopilot's ids)
        a = codec(i + 1, 1, signed)
        m = a.mod
        lat, lon = o.to_global(x, y)
        relay_hb.append(len(a.pack(m.MAVLink_heartbeat_message(11, 3, 129, 15, 4, 3))))
        relay_tm.append(len(a.pack(m.MAVLink_global_position_int_message(
            123456, int(lat * 1e7), int(lon * 1e7), 584000, 120, 71, 69, -1, 4500))))
        relay_tm.append(len(a.pack(m.MAVLink_attitude_message(123456, 0.01, -0.02, 0.79, 0.001, 0.002, 0.01))))
        relay_st.append(len(a.pack(m.MAVLink_sys_status_message(
            0x3FFFFF, 0x3FFFFF, 0x3FFFFF, 250, 12600, 1530, 87, 0, 0, 0, 0, 0, 0))))
        relay_st.append(len(a.pack(m.MAVLink_vfr_hud_message(0.99, 1.02, 45, 40, 0.0, 0.0))))
        relay_st.append(len(a.pack(m.MAVLink_gps_raw_int_message(
            123456789, 3, int(lat * 1e7), int(lon * 1e7), 584000, 80, 120, 99, 4500, 12))))
        relay_st.append(len(a.pack(m.MAVLink_battery_status_message(
            0, 1, 1, 2500, [12600] + [65535] * 9, 1530, 1200, 45000, 87))))
        for k in range(2):
            each_tm[k].append(relay_tm[-2 + k])
        for k in range(4):
            each_st[k].append(relay_st[-4 + k])
    return {"structure": structure, "origin": origin, "shape_total": sum(shape_packets),
            "shape_packets": len(shape_packets), "gs_heartbeat": gs_hb, "state": sum(states) / n,
            "heartbeat": sum(hbs) / n, "ack": sum(acks) / n, "relay_heartbeat": sum(relay_hb) / n,
            "relay_telemetry": sum(relay_tm) / n, "relay_status": sum(relay_st) / n,
            "relay_telemetry_each": tuple(sum(x) / n for x in each_tm),
            "relay_status_each": tuple(sum(x) / n for x in each_st)}


def real_packet_sizes(n: int, signed: bool) -> PacketSizes:
    """The measured (encoded) sizes as the allocation's PacketSizes (means over the fleet, rounded)."""
    s = sizes(n, signed)
    return PacketSizes(structure=round(s["structure"]), heartbeat=round(s["heartbeat"]), state=round(s["state"]),
                       origin=round(s["origin"]), shape=round(s["shape_total"] / s["shape_packets"]),
                       shape_chunks=int(s["shape_packets"]), shape_ack=round(s["ack"]),
                       gcs_heartbeat=round(s["relay_heartbeat"]),
                       gcs_fast=tuple(round(x) for x in s["relay_telemetry_each"]),
                       gcs_status=tuple(round(x) for x in s["relay_status_each"]))


def preset_rows(signed: bool = True, fleet_sizes: tuple[int, ...] = PRESET_SIZES) -> list[dict[str, Any]]:
    """One row per preset and fleet size: the allocation's verdict and rates, and the predicted utilisation."""
    rm, _ = radio_model()
    link = LinkParams()
    rows = []
    for name in PRESET_NAMES:
        if name not in rm.PRESETS:
            continue
        settings = AirtimeSettings(preset_capacity(rm, name), default_rates(link), link.airtime_target)
        for n in fleet_sizes:
            a = fleet_allocation(settings, n, signed, shared=True)
            streams = fleet_streams(real_packet_sizes(n, signed), n, settings.rates, state_copies=0)
            preset = rm.PRESETS[name]

            def predict(skip: tuple[str, ...], streams: Any = streams, a: Any = a, preset: Any = preset) -> float:
                flows = [rm.Flow(f.sender, f.size_b, f.rate_hz) for st in streams if st.name not in skip
                         for f in st.flows(a.rates_hz[st.name])]
                return float(rm.predict_utilisation(preset, flows))

            rows.append({"preset": name, "vessels": n, "signed": signed, "verdict": a.verdict, "fits": a.fits,
                         "target": a.target, "rates_hz": dict(a.rates_hz),
                         "cut": {c.name: [c.default_hz, c.used_hz] for c in a.cuts},
                         "planned_utilisation": a.utilisation, "default_utilisation": a.utilisation_default,
                         "predicted_utilisation_running": predict(("announce",)),
                         "predicted_utilisation_announcing": predict(())})
    return rows


def print_preset_table(rows: list[dict[str, Any]], source: str) -> None:
    print(f"radio_model: {source}")
    print("airtime table (signed; shared medium, each packet once; rates = usv_common.airtime allocation at "
          "params.link defaults; util = predicted air utilisation 0-1 from real encoded sizes; planned = the "
          "allocation's own figure from full-frame sizes)")
    print(f"  {'preset':>7} {'N':>3} {'fits':>8} {'structure':>9} {'state':>6} {'gcs_hb':>6} {'gcs_fast':>8} "
          f"{'gcs_status':>10} "
          f"{'announce':>8} {'util_running':>12} {'util_announcing':>15} {'planned':>7} {'at_defaults':>11}")
    for r in rows:
        h = r["rates_hz"]
        print(f"  {r['preset']:>7} {r['vessels']:>3} {r['verdict']:>8} {h['structure']:>9g} {h['state']:>6.3g} "
              f"{h['gcs_heartbeat']:>6.3g} "
              f"{h['gcs_fast']:>8.3g} {h['gcs_status']:>10.3g} {h['announce']:>8.3g} "
              f"{r['predicted_utilisation_running']:>12.3f} {r['predicted_utilisation_announcing']:>15.3f} "
              f"{r['planned_utilisation']:>7.3f} {r['default_utilisation']:>11.3f}")


GCS_HZ = float(getattr(LinkParams(), "gcs_rate_hz", 0.0))   # onboard relay of position and attitude for a GCS
GCS_STATUS_HZ = float(getattr(LinkParams(), "gcs_status_rate_hz", 0.0))   # and of its status messages
AUTOPILOT_HB_HZ = 1.0                                           # ArduPilot's heartbeat, relayed always


def budget(n: int, signed: bool, relay: bool, bc_hz: float, state_hz: float, gcs_hz: float = GCS_HZ,
           hb_hz: float = 1.0 / obp.HEARTBEAT_PERIOD_S, gs_hb_hz: float = 1.0) -> dict[str, float]:
    s = sizes(n, signed)
    down = bc_hz * s["structure"] + gs_hb_hz * s["gs_heartbeat"] + (n * state_hz * s["state"] if relay else 0.0)
    per_vessel = state_hz * s["state"] + hb_hz * s["heartbeat"]
    gcs = (AUTOPILOT_HB_HZ * s["relay_heartbeat"] + gcs_hz * s["relay_telemetry"]
           + (GCS_STATUS_HZ if gcs_hz == GCS_HZ else min(GCS_STATUS_HZ, gcs_hz)) * s["relay_status"]) \
        if gcs_hz > 0 else 0.0
    up = n * (per_vessel + gcs)
    return {"down": down, "per_vessel": per_vessel, "gcs_relay": gcs, "up": up, "total": down + up, **s}


def max_state_hz(n: int, signed: bool, relay: bool, bc_hz: float, utilisation: float,
                 gcs_hz: float = GCS_HZ) -> float:
    """Largest USV_STATE rate that keeps the channel under utilisation x capacity (0 if none)."""
    b0 = budget(n, signed, relay, bc_hz, 0.0, gcs_hz)
    per_hz = (budget(n, signed, relay, bc_hz, 1.0, gcs_hz)["total"] - b0["total"])
    return max(0.0, (utilisation * CAPACITY_B_S - b0["total"]) / per_hz)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", metavar="FILE", default=None, help="write the airtime table's rows as JSON to FILE")
    ap.add_argument("--vessels", default=",".join(str(n) for n in PRESET_SIZES), metavar="N,N,...",
                    help="fleet sizes of the airtime table (default %(default)s)")
    args = ap.parse_args(argv)
    try:
        fleet_sizes = tuple(int(x) for x in args.vessels.split(","))
    except ValueError:
        ap.error(f"--vessels: expected fleet sizes like 12,24,30, got {args.vessels!r}")
    if any(not 1 <= n <= 248 for n in fleet_sizes):
        ap.error(f"--vessels: each fleet size must be in [1, 248], got {args.vessels!r}")
    _fleet.print_header()
    _, source = radio_model()
    rows = preset_rows(True, fleet_sizes)
    print_preset_table(rows, source)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"radio_model": source, "rows": rows}, fh, indent=2)
            fh.write("\n")
    print("bytes-per-second analysis at 57,600 baud (8N1, no radio framing), the default rates:")
    fp, lp = FormationParams(), LinkParams()
    bc_hz, st_hz, hb_hz = fp.rate_hz, lp.state_rate_hz, 1.0 / obp.HEARTBEAT_PERIOD_S
    print(f"capacity_B_s: {CAPACITY_B_S:.0f} (57600 baud, 8N1, both directions shared)")
    print(f"rates_Hz: structure {bc_hz:g}, state {st_hz:g} per vessel, vessel heartbeat {hb_hz:g}, "
          f"gs heartbeat 1, "
          f"announce repeat {1.0 / gsp.ANNOUNCE_PERIOD_S:g} until acked, onboard GCS relay "
          f"(LinkParams.gcs_rate_hz) {GCS_HZ:g}: autopilot HEARTBEAT {AUTOPILOT_HB_HZ:g} + "
          f"GLOBAL_POSITION_INT, ATTITUDE at {GCS_HZ:g} each, SYS_STATUS, VFR_HUD, GPS_RAW_INT, BATTERY_STATUS "
          f"at {GCS_STATUS_HZ:g} each (LinkParams.gcs_status_rate_hz)")
    for signed in (False, True):
        s = sizes(12, signed)
        print(f"packet_B_{'signed' if signed else 'unsigned'}: USV_STRUCTURE {s['structure']}, "
              f"USV_STATE {s['state']:.1f} (mean), HEARTBEAT {s['heartbeat']:.0f}, GPS_GLOBAL_ORIGIN {s['origin']}, "
              f"USV_SHAPE_ACK {s['ack']:.0f}, USV_SHAPE x{s['shape_packets']} for 12 slots {s['shape_total']}, "
              f"GCS relay per vessel {s['relay_heartbeat']:.0f} + {s['relay_telemetry']:.0f} per position round "
              f"+ {s['relay_status']:.0f} per status round")
    print("table (B/s; down = ground station to vessels, up = vessels to ground station; relay: states re-sent once; "
          "per_vessel = USV_STATE + HEARTBEAT; gcs = the onboard's relay of its autopilot; "
          "no_gcs = the same without it)")
    print(f"  {'N':>3} {'signing':>8} {'topology':>8} {'down':>7} {'per_vessel':>10} {'gcs':>5} {'up':>7} "
          f"{'total':>7} {'util_pct':>8} {'fits':>5} {'no_gcs_total':>12} {'no_gcs_fits':>11}")
    fits: dict[tuple[int, bool, bool], bool] = {}
    fits_no_gcs: dict[tuple[int, bool, bool], bool] = {}
    for n in SIZES:
        for signed in (False, True):
            for relay in (True, False):
                b = budget(n, signed, relay, bc_hz, st_hz)
                b0 = budget(n, signed, relay, bc_hz, st_hz, 0.0)
                ok = b["total"] <= CAPACITY_B_S
                fits[(n, signed, relay)] = ok
                fits_no_gcs[(n, signed, relay)] = b0["total"] <= CAPACITY_B_S
                print(f"  {n:>3} {'on' if signed else 'off':>8} {'relay' if relay else 'direct':>8} {b['down']:>7.0f} "
                      f"{b['per_vessel']:>10.0f} {b['gcs_relay']:>5.0f} {b['up']:>7.0f} {b['total']:>7.0f} "
                      f"{100 * b['total'] / CAPACITY_B_S:>8.1f} {'yes' if ok else 'NO':>5} {b0['total']:>12.0f} "
                      f"{'yes' if fits_no_gcs[(n, signed, relay)] else 'NO':>11}")
    for n in SIZES:
        s = sizes(n, True)
        burst = (s["origin"] + s["shape_total"]) / gsp.ANNOUNCE_PERIOD_S
        acks = n * s["shape_packets"] * s["ack"] / gsp.ANNOUNCE_PERIOD_S
        print(f"announce_burst_signed_vessels_{n}_B_s: down {burst:.0f} + acks up {acks:.0f} "
              f"(origin + {math.ceil(n / CHUNK)} USV_SHAPE every {gsp.ANNOUNCE_PERIOD_S:g} s until all ack; "
              f"one ack per chunk per vessel)")
    for topo, relay in (("relay", True), ("direct", False)):
        print(f"fit_12_vessels_signed_{topo}: {'yes' if fits[(12, True, relay)] else 'NO'} at the default rates"
              f" ({'yes' if fits_no_gcs[(12, True, relay)] else 'NO'} without the GCS relay)")
    for signed in (False, True):
        for relay in (True, False):
            for g in (GCS_HZ, 1.0, 0.5, 0.0):
                n_fit = max((n for n in range(1, 64) if budget(n, signed, relay, bc_hz, st_hz, g)["total"]
                             <= CAPACITY_B_S), default=0)
                print(f"max_vessels_{'signed' if signed else 'unsigned'}_{'relay' if relay else 'direct'}_gcs_{g:g}Hz: "
                      f"{n_fit} at the default structure and state rates")
    for n in (12, 24):
        for relay in (True, False):
            for bc in (bc_hz, 5.0):
                for g in (GCS_HZ, 0.0) if GCS_HZ > 0 else (0.0,):
                    top = max_state_hz(n, True, relay, bc, 1.0, g)
                    safe = max_state_hz(n, True, relay, bc, 0.8, g)
                    print(f"max_state_rate_Hz_vessels_{n}_signed_{'relay' if relay else 'direct'}_structure_{bc:g}Hz"
                          f"_gcs_{g:g}Hz: {top:.2f} at 100 % of the channel, {safe:.2f} at 80 %")
    # concrete sets for 24 vessels, signed, GCS relay off (it alone is ~200 B/s a vessel), 20 % headroom wanted
    for relay in (True, False):
        for bc, st in ((5.0, 1.0), (5.0, 2.0), (4.0, 1.0), (2.0, 1.0)):
            b = budget(24, True, relay, bc, st, 0.0)
            verdict = ("fits with 20 % headroom" if b["total"] <= 0.8 * CAPACITY_B_S
                       else "fits" if b["total"] <= CAPACITY_B_S else "does not fit")
            print(f"option_24_signed_{'relay' if relay else 'direct'}_structure_{bc:g}Hz_state_{st:g}Hz_gcs_off: "
                  f"{b['total']:.0f} B/s = {100 * b['total'] / CAPACITY_B_S:.0f} % "
                  f"{verdict}")
    s = sizes(24, True)
    print(f"scaling_rule: state_rate_Hz <= (u * {CAPACITY_B_S:.0f} - structure_Hz * {s['structure']} "
          f"- {s['gs_heartbeat']} "
          f"- N * ({s['heartbeat']:.0f} + gcs_relay)) / (N * {s['state']:.0f} * (2 if relay else 1))   "
          f"(signed sizes, u = utilisation, gcs_relay = {s['relay_heartbeat']:.0f} + gcs_rate_hz * "
          f"{s['relay_telemetry']:.0f} + gcs_status_rate_hz * {s['relay_status']:.0f} B/s, 0 when off)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
