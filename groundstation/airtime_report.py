"""The ground station's airtime: its share of the allocation, its measured use, and what it tells the operator.

The allocation (usv_common.airtime) is computed here from the scenario's
params.link (or --link-capacity), for the mission's fleet size, exactly as each
vessel computes it from its own config.  The ground station's own cut-able
stream is the announcement repeat; the structure broadcast and its heartbeat
are kept.  It measures what it sends and hears on the fleet link (the link's
running totals) against the capacity, reports both in `usv-gs status` (a JSON
document in STATUSTEXT chunks, MAVLink's long-text convention, after the
status reply) and the live status line, and when rates were cut it says so
once: a log warning, and a STATUSTEXT to the GCS when a GCS is connected.
"""
from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass, field
from typing import Any

from usv_common.airtime import (Allocation, AirtimeMeter, FlowControl, flow_control_step, report_txbuf_pct,
                                slowed_rate_hz)
from usv_common.mavlink.budget import AirtimeSettings, fleet_allocation, settings_of

log = logging.getLogger(__name__)

MAV_SEVERITY_WARNING = 4
STATUSTEXT_CHARS = 50          # STATUSTEXT.text
MAX_CHUNKS = 40                # bounds the status document (it is a few hundred bytes)
OVER_PLAN_FACTOR = 1.25        # measured use this much above the plan (and the target) ...
OVER_PLAN_WINDOWS = 3          # ... for this many windows in a row: someone does not follow the allocation


def airtime_text_id(seq: int) -> int:
    """STATUSTEXT.id of the airtime document answering command seq (0 would mean "a single chunk")."""
    return (seq & 0xFFFF) or 0xFFFF


def _num(x: float) -> float | None:
    return round(x, 4) if math.isfinite(x) else None


@dataclass
class AirtimeReport:
    """The ground station's airtime state (settings None: no capacity declared, today's rates)."""

    settings: AirtimeSettings | None
    allocation: Allocation | None
    meter: AirtimeMeter
    flow: FlowControl = field(default_factory=FlowControl)
    told_gcs: bool = False
    _radio_report: object | None = None
    _next_broadcast_s: float = -math.inf
    over_plan_windows: int = 0
    warned_over_plan: bool = False

    @classmethod
    def of(cls, sc: Any, fleet: Any, vessels: int, link_capacity: str | None = None) -> AirtimeReport:
        """From the scenario (its params.link) and the fleet link; ConfigError for a bad capacity."""
        link = sc.params.link
        settings = settings_of(link, str(getattr(sc, "source", "<scenario>")), link_capacity)
        if settings is None:
            return cls(None, None, AirtimeMeter(None))
        if sc.params.formation.rate_hz != link.broadcast_rate_hz:
            log.warning("formation.rate_hz is %g Hz but params.link.broadcast_rate_hz (what every vessel's airtime "
                        "allocation counts) is %g Hz: set them equal", sc.params.formation.rate_hz,
                        link.broadcast_rate_hz)
        shared = bool(getattr(fleet, "shared", False))
        a = fleet_allocation(settings, vessels, bool(fleet.signed), shared)
        if not a.fits:
            log.warning("airtime OVERLOAD on %s: %d vessels do not fit even at the floors (planned %.0f %% of the "
                        "air, target %.0f %%); rates cut to their floors: %s", a.capacity, vessels,
                        100 * a.utilisation, 100 * a.target, a.cut_text())
        elif a.cuts:
            log.warning("airtime on %s: %d vessels fit only with rates cut: %s (planned %.0f %% of the air, "
                        "%.0f %% at the default rates)", a.capacity, vessels, a.cut_text(), 100 * a.utilisation,
                        100 * a.utilisation_default)
        else:
            log.info("airtime on %s: %d vessels fit at the default rates (planned %.0f %% of the air)", a.capacity,
                     vessels, 100 * a.utilisation)
        return cls(settings, a, AirtimeMeter(settings.capacity.utilisation))

    def announce_period_s(self, default_s: float) -> float:
        if self.allocation is None or self.settings is None:
            return default_s
        hz = slowed_rate_hz(self.allocation.rates_hz["announce"], self.settings.rates.announce_floor_hz,
                            self.flow.slowdown_s)
        return 1.0 / hz if hz > 0 else default_s

    def broadcast_due(self, now_s: float, tick_s: float) -> bool:
        """Whether this tick's structure broadcast goes out (every tick unless its rate was cut).

        On a fixed schedule (no drift), so over time the broadcasts keep the allocated rate.
        """
        a = self.allocation
        if a is None or a.rates_hz["structure"] * tick_s >= 1.0 - 1e-9:
            return True
        if now_s + 1e-9 < self._next_broadcast_s:
            return False
        period = 1.0 / a.rates_hz["structure"]
        nxt = self._next_broadcast_s + period
        self._next_broadcast_s = nxt if nxt > now_s else now_s + period
        return True

    def tick(self, now_s: float, fleet: Any, gcs: Any, default_announce_s: float, codec: Any) -> float:
        """Measure, follow the radio's txbuf, tell the GCS once; the announcement period to use now.

        codec: the ground station's FleetCodec (its dialect and ids speak the warning to the GCS).
        """
        c = fleet.counters
        if self.meter.update(now_s, c.tx_datagrams, c.tx_bytes, c.rx_datagrams, c.rx_bytes):
            self._check_plan()
        report = getattr(fleet, "radio_status", None)
        if report is not None and report is not self._radio_report:
            self._radio_report = report
            self.flow = flow_control_step(self.flow, report_txbuf_pct(report))
        a = self.allocation
        if a is not None and a.cuts and not self.told_gcs and gcs is not None and gcs.sock.remote is not None:
            self.told_gcs = True
            text = ("airtime OVERLOAD: " if not a.fits else "airtime cut: ") + a.cut_text()
            mod = codec.mod
            for msg in self.text_messages(mod, text, 1):
                # (msg.id is STATUSTEXT's own id field, not the message id)
                msg._header = mod.MAVLink_header(mod.MAVLINK_MSG_ID_STATUSTEXT, srcSystem=codec.system_id,
                                                 srcComponent=codec.component_id)
                gcs.forward_subset(msg)
        return self.announce_period_s(default_announce_s)

    def _check_plan(self) -> None:
        """Measured use well above the plan for a while: a vessel without the same capacity declared?"""
        a, u = self.allocation, self.meter.utilisation
        if a is None or not math.isfinite(u):
            return
        over = u > OVER_PLAN_FACTOR * max(a.utilisation, a.target)
        self.over_plan_windows = self.over_plan_windows + 1 if over else 0
        if self.over_plan_windows >= OVER_PLAN_WINDOWS and not self.warned_over_plan:
            self.warned_over_plan = True
            log.warning("airtime: measured %.0f %% of %s, the allocation planned %.0f %%: does every vessel declare "
                        "the same params.link.capacity?", 100 * u, a.capacity, 100 * a.utilisation)

    # ------------------------------------------------------------ reports
    def doc(self) -> dict[str, Any]:
        """The airtime status as a JSON-able document."""
        m, a = self.meter, self.allocation
        out: dict[str, Any] = {"capacity": a.capacity if a else None, "sent_b_s": _num(m.sent_b_s),
                               "heard_b_s": _num(m.heard_b_s), "measured": _num(m.utilisation),
                               "peak": _num(m.peak_utilisation) if a else None}
        if a is not None:
            out.update({"target": a.target, "verdict": a.verdict, "planned": _num(a.utilisation),
                        "planned_default": _num(a.utilisation_default), "slowdown_s": self.flow.slowdown_s,
                        "rates_hz": {k: _num(v) for k, v in a.rates_hz.items()},
                        "cut": {c.name: [c.default_hz, c.used_hz] for c in a.cuts},
                        "over_plan": self.over_plan_windows >= OVER_PLAN_WINDOWS})
        return out

    def brief(self) -> str:
        """A few words for the status answer ("" without a capacity)."""
        a = self.allocation
        if a is None:
            return ""
        u = self.meter.utilisation
        used = f"{100 * u:.0f} %" if math.isfinite(u) else "not yet measured"
        return f"airtime {used} of {a.capacity}" + ("" if a.verdict == "fits" else f" ({a.verdict.upper()})")

    def status_lines(self) -> list[str]:
        m, a = self.meter, self.allocation
        if m.windows == 0 and a is None:
            return []
        u = m.utilisation
        line = (f"  airtime: sent {m.sent_b_s:.0f} B/s, heard {m.heard_b_s:.0f} B/s"
                + (f", {100 * u:.0f} % of {a.capacity} (planned {100 * a.utilisation:.0f} %, target "
                   f"{100 * a.target:.0f} %)" if a is not None and math.isfinite(u) else
                   (f" on {a.capacity} (planned {100 * a.utilisation:.0f} %)" if a is not None else "")))
        lines = [line]
        if a is not None and a.cuts:
            lines.append(f"  airtime {'OVERLOAD' if not a.fits else 'cut'}: {a.cut_text()}")
        if self.over_plan_windows >= OVER_PLAN_WINDOWS:
            lines.append("  airtime ABOVE PLAN: does every vessel declare the same params.link.capacity?")
        return lines

    @staticmethod
    def text_messages(mod: Any, text: str, text_id: int) -> list[Any]:
        """STATUSTEXT chunks of one long text (MAVLink's id / chunk_seq convention)."""
        parts = [text[i:i + STATUSTEXT_CHARS] for i in range(0, len(text), STATUSTEXT_CHARS)][:MAX_CHUNKS]
        return [mod.MAVLink_statustext_message(MAV_SEVERITY_WARNING, p.encode("ascii", "replace"),
                                               text_id if len(parts) > 1 else 0, k)
                for k, p in enumerate(parts)]

    def status_messages(self, mod: Any, seq: int) -> list[Any]:
        """The airtime document for a status reply, as STATUSTEXT chunks with id airtime_text_id(seq)."""
        text = json.dumps(self.doc(), separators=(",", ":"))
        parts = [text[i:i + STATUSTEXT_CHARS] for i in range(0, len(text), STATUSTEXT_CHARS)]
        if len(parts) > MAX_CHUNKS:
            text = json.dumps({"capacity": self.doc()["capacity"], "truncated": True})
            parts = [text]
        tid = airtime_text_id(seq)
        return [mod.MAVLink_statustext_message(6, p.encode("ascii", "replace"), tid, k) for k, p in enumerate(parts)]


def parse_airtime_chunks(chunks: dict[int, str]) -> dict[str, Any] | None:
    """The airtime document from its STATUSTEXT chunks (chunk_seq -> text); None if incomplete or malformed."""
    if not chunks or sorted(chunks) != list(range(len(chunks))):
        return None
    try:
        doc = json.loads("".join(chunks[k] for k in range(len(chunks))))
    except ValueError:
        return None
    return doc if isinstance(doc, dict) else None
