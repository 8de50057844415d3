"""The battery model (pure): open-circuit voltage against charge, internal resistance, sag."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sna.dynamics.battery import (
    DEFAULT_USABLE_CAPACITY_WH,
    NOMINAL_CELL_V,
    BatteryPack,
    cell_ocv_v,
)


def test_default_pack_is_a_4s_10ah_at_80_percent() -> None:
    pack = BatteryPack()
    assert DEFAULT_USABLE_CAPACITY_WH == pytest.approx(118.4)
    assert pack.usable_capacity_wh == pytest.approx(118.4)
    assert pack.available_ah == pytest.approx(8.0)
    assert pack.nominal_voltage_v == pytest.approx(14.8)
    assert BatteryPack.with_usable_wh(118.4).capacity_ah == pytest.approx(10.0)


def test_open_circuit_voltage_follows_the_published_curve() -> None:
    """Chen & Rincón-Mora (2006), eq. 1, at hand-computed points; monotonic in the charge."""
    assert cell_ocv_v(1.0) == pytest.approx(
        -1.031 * math.exp(-35) + 3.685 + 0.2156 - 0.1178 + 0.3201
    )
    assert cell_ocv_v(0.5) == pytest.approx(3.685 + 0.1078 - 0.02945 + 0.0400125, abs=1e-6)
    assert cell_ocv_v(0.0) == pytest.approx(3.685 - 1.031)
    zs = [k / 200 for k in range(201)]
    assert all(cell_ocv_v(a) < cell_ocv_v(b) for a, b in itertools.pairwise(zs))
    # the usable band (100 % to 20 %) averages close to the nominal 3.7 V and above it
    mean = sum(cell_ocv_v(0.2 + 0.8 * (k + 0.5) / 100) for k in range(100)) / 100
    assert NOMINAL_CELL_V < mean < 3.9


@pytest.mark.parametrize("power_w", [50.0, 130.0, 200.0, 500.0])
@pytest.mark.parametrize("charge_ah", [0.0, 4.0, 7.9])
def test_terminal_voltage_solves_the_resistive_drop(power_w: float, charge_ah: float) -> None:
    pack = BatteryPack()
    ocv = pack.open_circuit_v(charge_ah)
    v = pack.terminal_voltage_v(charge_ah, power_w)
    amps = power_w / v
    assert v == pytest.approx(ocv - amps * pack.internal_resistance_ohm, rel=1e-12)
    assert v < ocv
    assert pack.terminal_voltage_v(charge_ah, 0.0) == ocv
    assert BatteryPack(internal_resistance_ohm=0.0).terminal_voltage_v(charge_ah, power_w) == ocv


def test_beyond_the_maximum_power_the_voltage_is_held_at_half() -> None:
    pack = BatteryPack(internal_resistance_ohm=0.5)
    ocv = pack.open_circuit_v(0.0)
    assert pack.terminal_voltage_v(0.0, ocv * ocv / 2.0) == pytest.approx(0.5 * ocv)


def test_drain_integrates_the_current_and_sag_costs_charge() -> None:
    pack = BatteryPack()
    used = pack.drain(0.0, 130.0, 60.0)
    assert used == pytest.approx(130.0 / pack.terminal_voltage_v(0.0, 130.0) / 60.0)
    # the same power later in the flight (lower voltage) takes more charge
    late = pack.drain(6.0, 130.0, 60.0) - 6.0
    assert late > used
    ideal = BatteryPack(internal_resistance_ohm=0.0)
    assert ideal.drain(0.0, 130.0, 60.0) < used  # the resistance's I^2 R comes out of the pack


def test_drain_caps_at_the_available_charge_and_ignores_negative_power() -> None:
    pack = BatteryPack(capacity_ah=1.0, initial_soc=0.5)
    assert pack.available_ah == pytest.approx(0.4)
    used = pack.drain(0.39, 1000.0, 3600.0)
    assert used == pytest.approx(0.4)
    assert pack.is_empty(used)
    assert pack.soc(used) == 0.0
    assert pack.drain(0.1, -50.0, 10.0) == 0.1


def test_endurance_at_constant_power_integrates_the_sagging_voltage() -> None:
    pack = BatteryPack()
    p = 128.0
    t = pack.endurance_s(p)
    # between the ideal bounds: the lowest and the highest terminal voltage of the flight
    v_lo, v_hi = pack.terminal_voltage_v(8.0, p), pack.terminal_voltage_v(0.0, p)
    assert 8.0 * v_lo / p * 3600 < t < 8.0 * v_hi / p * 3600
    assert pack.energy_wh(p) == pytest.approx(p * t / 3600)
    # more power: less energy delivered (I^2 R and the lower voltage under load)
    assert pack.energy_wh(300.0) < pack.energy_wh(100.0)
    # a brute-force integration in time agrees
    used, steps = 0.0, 0
    while not pack.is_empty(used):
        used = pack.drain(used, p, 1.0)
        steps += 1
    assert steps == pytest.approx(t, abs=2.0)
    with pytest.raises(ValueError):
        pack.endurance_s(0.0)


@pytest.mark.parametrize("power_w", [60.0, 170.0, 400.0])
def test_soc_at_constant_power_matches_the_stepped_drain(power_w: float) -> None:
    pack = BatteryPack(initial_soc=0.9)
    soc_of = pack.soc_at_constant_power(power_w)
    used, energy = 0.0, 0.0
    for _ in range(3000):
        used = pack.drain(used, power_w, 1.0)
        energy += power_w * 1.0 / 3600.0
        if pack.is_empty(used):
            break
        assert soc_of(energy) == pytest.approx(pack.soc(used), abs=2e-4)
    assert soc_of(pack.energy_wh(power_w)) == pytest.approx(0.0, abs=1e-9)
    assert soc_of(pack.energy_wh(power_w) + 10.0) < 0.0  # runs on below 0 (the twin's check)


@pytest.mark.parametrize(
    ("capacity", "soc"), [(0.0, 1.0), (-1.0, 1.0), (math.nan, 1.0), (10.0, 1.1)]
)
def test_invalid_packs_are_rejected(capacity: float, soc: float) -> None:
    with pytest.raises(ValueError):
        BatteryPack(capacity, soc)
    with pytest.raises(ValueError):
        BatteryPack(internal_resistance_ohm=-0.1)


@given(
    soc0=st.floats(0.0, 1.0),
    draws=st.lists(st.tuples(st.floats(-100.0, 500.0), st.floats(0.0, 600.0)), max_size=30),
)
def test_soc_stays_in_range_and_never_rises(soc0: float, draws: list[tuple[float, float]]) -> None:
    pack = BatteryPack(5.0, soc0)
    used = 0.0
    last = pack.soc(used)
    assert last == pytest.approx(soc0)
    for power, dt in draws:
        used = pack.drain(used, power, dt)
        soc = pack.soc(used)
        assert 0.0 <= soc <= 1.0
        assert soc <= last + 1e-15
        last = soc
    assert used <= pack.available_ah


def _same(a: float, b: float) -> bool:
    """Bit for bit (NaN equal to NaN)."""
    return a == b or (math.isnan(a) and math.isnan(b))


@pytest.mark.parametrize(
    "pack",
    [
        BatteryPack(),
        BatteryPack(capacity_ah=1.0, initial_soc=0.5),
        BatteryPack(internal_resistance_ohm=0.0),
        BatteryPack(internal_resistance_ohm=0.5, cells=3),
    ],
)
@pytest.mark.parametrize("dt_s", [1.0 / 120.0, 1.0 / 240.0, 30.0])
def test_discharge_steps_bit_identical_to_the_pack_methods(pack: BatteryPack, dt_s: float) -> None:
    """:class:`Discharge` is the adapter's per-step arithmetic: the same numbers as drain, then
    terminal_voltage_v and soc at the new charge, over a flight of varying power (idle,
    negative, beyond the pack's maximum, NaN) down to empty."""
    from sna.dynamics.battery import Discharge

    discharge = Discharge(pack)
    rng = __import__("random").Random(7)
    charge = ref = 0.0
    powers = [0.0, -5.0, math.nan, 1e6] + [rng.uniform(-20.0, 400.0) for _ in range(2000)]
    steps = [(p, dt_s) for p in powers] + [(2000.0, 60.0)] * 40  # then to empty and beyond
    for k, (power, dt) in enumerate(steps):
        if k == 3:
            charge = ref = 0.0  # after the NaN: start over from a finite charge
        charge, volts, soc = discharge.step(charge, power, dt)
        ref = pack.drain(ref, power, dt)
        assert _same(charge, ref)
        assert _same(volts, pack.terminal_voltage_v(ref, power))
        assert _same(soc, pack.soc(ref))
    assert pack.is_empty(charge)  # the long full-power tail emptied it


@given(st.floats(min_value=-0.5, max_value=1.5) | st.just(math.nan) | st.just(-0.0))
def test_cell_ocv_clips_the_charge_like_min_max(z: float) -> None:
    clipped = min(max(z, 0.0), 1.0)
    expected = (
        -1.031 * math.exp(-35.0 * clipped)
        + 3.685
        + 0.2156 * clipped
        - 0.1178 * clipped * clipped
        + 0.3201 * clipped**3
    )
    assert _same(cell_ocv_v(z), expected)
