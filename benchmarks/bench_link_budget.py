"""Link budget of the fleet on one 57,600 baud telemetry radio, at the default rates.

Run: .venv/bin/python benchmarks/bench_link_budget.py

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
The ground station sends no HEARTBEAT today; one at 1 Hz (MAVLink's GCS
convention) is counted anyway and flagged.  Each vessel's onboard also relays
its autopilot for a ground control station: the autopilot's HEARTBEAT (1 Hz)
always, GLOBAL_POSITION_INT and ATTITUDE at LinkParams.gcs_rate_hz, SYS_STATUS,
VFR_HUD, GPS_RAW_INT and BATTERY_STATUS at LinkParams.gcs_status_rate_hz
(answers, such as COMMAND_ACK and PARAM_VALUE, only when asked: not counted);
shown apart ("gcs") and without it.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _fleet  # noqa: E402

import groundstation.process as gsp  # noqa: E402
import onboard.process as obp  # noqa: E402
from groundstation.config import FormationParams  # noqa: E402
from onboard.config import LinkParams  # noqa: E402
from onboard.inbox import GS_SYSID  # noqa: E402
from usv_common.geo import Origin  # noqa: E402
from usv_common.mavlink.codec import CHUNK, FleetCodec  # noqa: E402
from usv_common.messages import MissionState, ShapeAnnouncement, StructureBroadcast, VesselState  # noqa: E402
from usv_common.virtual_structure import Shape, StructureFrame  # noqa: E402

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


def sizes(n: int, signed: bool) -> dict[str, float]:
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
    return {"structure": structure, "origin": origin, "shape_total": sum(shape_packets),
            "shape_packets": len(shape_packets), "gs_heartbeat": gs_hb, "state": sum(states) / n,
            "heartbeat": sum(hbs) / n, "ack": sum(acks) / n, "relay_heartbeat": sum(relay_hb) / n,
            "relay_telemetry": sum(relay_tm) / n, "relay_status": sum(relay_st) / n}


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


def main() -> int:
    _fleet.print_header()
    fp, lp = FormationParams(), LinkParams()
    bc_hz, st_hz, hb_hz = fp.rate_hz, lp.state_rate_hz, 1.0 / obp.HEARTBEAT_PERIOD_S
    print(f"capacity_B_s: {CAPACITY_B_S:.0f} (57600 baud, 8N1, both directions shared)")
    print(f"rates_Hz: structure {bc_hz:g}, state {st_hz:g} per vessel, vessel heartbeat {hb_hz:g}, "
          f"gs heartbeat 1 (counted; groundstation.process sends none today), "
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
          "per_vessel = USV_STATE + HEARTBEAT; gcs = the onboard's relay of its autopilot; no_gcs = the same without it)")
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
            print(f"option_24_signed_{'relay' if relay else 'direct'}_structure_{bc:g}Hz_state_{st:g}Hz_gcs_off: "
                  f"{b['total']:.0f} B/s = {100 * b['total'] / CAPACITY_B_S:.0f} % "
                  f"{'fits with 20 % headroom' if b['total'] <= 0.8 * CAPACITY_B_S else ('fits' if b['total'] <= CAPACITY_B_S else 'does not fit')}")
    s = sizes(24, True)
    print(f"scaling_rule: state_rate_Hz <= (u * {CAPACITY_B_S:.0f} - structure_Hz * {s['structure']} - {s['gs_heartbeat']} "
          f"- N * ({s['heartbeat']:.0f} + gcs_relay)) / (N * {s['state']:.0f} * (2 if relay else 1))   "
          f"(signed sizes, u = utilisation, gcs_relay = {s['relay_heartbeat']:.0f} + gcs_rate_hz * "
          f"{s['relay_telemetry']:.0f} + gcs_status_rate_hz * {s['relay_status']:.0f} B/s, 0 when off)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
