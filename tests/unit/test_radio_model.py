"""usv_common.radio_model: air-time arithmetic, the presets, and the utilisation prediction."""
from __future__ import annotations

import dataclasses
import itertools
import math

import pytest

from usv_common.radio_model import (
    PRESETS,
    Flow,
    RadioModelError,
    frame_air_time_s,
    frames_for_packet,
    get_preset,
    packet_air_time_s,
    predict_utilisation,
    serial_capacity_b_s,
    turns_per_s,
)

SIK57 = PRESETS["sik57"]
MAVLINK2_MAX_B = 10 + 255 + 2 + 13   # header, payload, CRC, signature


@pytest.mark.parametrize("payload_b", [0, 1, 21, 95, 248])
def test_frame_air_time_is_overhead_plus_payload_at_the_air_rate(payload_b: int) -> None:
    expected = (SIK57.frame_overhead_b + payload_b) * 8 / 64000.0
    assert frame_air_time_s(SIK57, payload_b) == pytest.approx(expected, rel=1e-12)


def test_ecc_doubles_the_payload_bytes_not_the_overhead() -> None:
    ecc = dataclasses.replace(SIK57, ecc=True)
    diff = frame_air_time_s(ecc, 100) - frame_air_time_s(SIK57, 100)
    assert diff == pytest.approx(100 * 8 / SIK57.air_bit_s, rel=1e-12)


@pytest.mark.parametrize("payload_b", [-1, 249, 10_000])
def test_frame_payload_outside_the_radio_limits_is_refused(payload_b: int) -> None:
    with pytest.raises(RadioModelError, match="frame payload"):
        frame_air_time_s(SIK57, payload_b)


@pytest.mark.parametrize(("packet_b", "frames"), [(1, [1]), (248, [248]), (249, [248, 1]),
                                                   (MAVLINK2_MAX_B, [248, 32]), (500, [248, 248, 4])])
def test_a_packet_longer_than_a_frame_is_split(packet_b: int, frames: list[int]) -> None:
    assert frames_for_packet(SIK57, packet_b) == frames
    assert packet_air_time_s(SIK57, packet_b) == pytest.approx(sum(frame_air_time_s(SIK57, p) for p in frames))


def test_presets_are_the_documented_radios() -> None:
    assert set(PRESETS) == {"sik57", "sik250", "mesh"}
    assert (SIK57.serial_baud, SIK57.air_bit_s, SIK57.medium) == (57600, 64000.0, "serial")
    assert (PRESETS["sik250"].serial_baud, PRESETS["sik250"].air_bit_s) == (230400, 250000.0)
    assert PRESETS["mesh"].medium == "udp" and PRESETS["mesh"].serial_baud is None
    assert serial_capacity_b_s(SIK57) == pytest.approx(5760.0)
    assert serial_capacity_b_s(PRESETS["sik250"]) == pytest.approx(23040.0)
    assert serial_capacity_b_s(PRESETS["mesh"]) is None


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_is_physically_sane(name: str) -> None:
    p = get_preset(name)
    assert p.name == name
    assert p.loss == 0.0                                  # a good link unless a test asks for loss
    assert 0 < p.frame_overhead_b < p.max_frame_payload_b
    assert p.queue_limit_b >= MAVLINK2_MAX_B              # the largest packet fits in an empty buffer
    # a full-sized packet fits in SiK's largest transmit window (131 ms)
    assert packet_air_time_s(p, MAVLINK2_MAX_B) < 0.131
    # the turnaround is dead air but shorter than a small frame's air time x 2
    assert 0 <= p.turnaround_s < 2 * frame_air_time_s(p, 21)
    if p.serial_baud is not None:
        # SiK sends the serial bytes of one packet faster over the air than they arrive over serial
        assert p.air_bit_s > p.serial_baud


def test_unknown_preset_names_the_known_ones() -> None:
    with pytest.raises(RadioModelError, match="mesh, sik250, sik57"):
        get_preset("sik999")


@pytest.mark.parametrize("change", [{"medium": "radio"}, {"serial_baud": None}, {"air_bit_s": 0.0},
                                    {"air_bit_s": math.nan}, {"loss": 1.0}, {"loss": -0.1},
                                    {"queue_limit_b": 0}, {"turnaround_s": -1.0}, {"max_frame_payload_b": 0}])
def test_bad_preset_values_are_refused(change: dict[str, object]) -> None:
    with pytest.raises(RadioModelError):
        dataclasses.replace(SIK57, **change)


def test_udp_preset_with_a_baud_is_refused() -> None:
    with pytest.raises(RadioModelError, match="serial_baud"):
        dataclasses.replace(PRESETS["mesh"], serial_baud=57600)


@pytest.mark.parametrize(("size_b", "rate_hz"), [(0, 1.0), (-5, 1.0), (10, -1.0), (10, math.inf), (10, math.nan)])
def test_bad_flows_are_refused(size_b: int, rate_hz: float) -> None:
    with pytest.raises(RadioModelError):
        Flow("a", size_b, rate_hz)


def test_one_sender_alone_pays_no_turnaround() -> None:
    u = predict_utilisation(SIK57, [Flow("a", 100, 10.0)])
    assert u == pytest.approx(10 * frame_air_time_s(SIK57, 100))


def test_two_equal_senders_alternate_and_pay_a_turnaround_per_packet() -> None:
    u = predict_utilisation(SIK57, [Flow("a", 100, 10.0), Flow("b", 100, 10.0)])
    assert u == pytest.approx(20 * frame_air_time_s(SIK57, 100) + 20 * SIK57.turnaround_s)


def test_a_dominant_sender_pays_only_around_the_others_packets() -> None:
    # 90 packets/s from a, 10 from b: at most 2 changes per packet of b
    assert turns_per_s({"a": 90.0, "b": 10.0}) == pytest.approx(20.0)
    assert turns_per_s({"a": 5.0}) == 0.0
    assert turns_per_s({}) == 0.0


def fleet_flows(n: int, state_hz: float = 2.0, signed: bool = True) -> list[Flow]:
    extra = 13 if signed else 0
    flows = [Flow("gs", 67 + extra, 10.0)]
    for i in range(n):
        flows += [Flow(f"v{i}", 82 + extra, state_hz), Flow(f"v{i}", 21 + extra, 1.0)]
    return flows


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_prediction_grows_with_rate_size_and_fleet(name: str) -> None:
    p = PRESETS[name]
    by_n = [predict_utilisation(p, fleet_flows(n)) for n in (1, 3, 6, 12, 24)]
    assert all(a < b for a, b in itertools.pairwise(by_n))
    by_rate = [predict_utilisation(p, fleet_flows(6, hz)) for hz in (0.5, 1.0, 2.0, 4.0)]
    assert all(a < b for a, b in itertools.pairwise(by_rate))
    assert predict_utilisation(p, fleet_flows(6, signed=False)) < predict_utilisation(p, fleet_flows(6))
    assert predict_utilisation(p, []) == 0.0


def test_overload_is_reported_above_one() -> None:
    assert predict_utilisation(SIK57, fleet_flows(30, state_hz=4.0)) > 1.0
    # and the same traffic fits on the faster radios
    assert predict_utilisation(PRESETS["sik250"], fleet_flows(30, state_hz=4.0)) < 1.0
    assert predict_utilisation(PRESETS["mesh"], fleet_flows(30, state_hz=4.0)) < 0.2
