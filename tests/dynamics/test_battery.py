"""The battery energy model (pure)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sna.dynamics.battery import DEFAULT_USABLE_CAPACITY_WH, BatteryPack


def test_default_pack_is_a_4s_10ah_at_80_percent() -> None:
    assert DEFAULT_USABLE_CAPACITY_WH == pytest.approx(118.4)
    assert BatteryPack().available_wh == pytest.approx(118.4)


def test_drain_integrates_power_over_time() -> None:
    pack = BatteryPack(100.0)
    used = pack.drain(0.0, 120.0, 1800.0)  # 120 W for half an hour
    assert used == pytest.approx(60.0)
    assert pack.soc(used) == pytest.approx(0.4)
    assert not pack.is_empty(used)


def test_drain_caps_at_the_available_energy_and_ignores_negative_power() -> None:
    pack = BatteryPack(10.0, initial_soc=0.5)
    assert pack.available_wh == pytest.approx(5.0)
    used = pack.drain(4.9, 1000.0, 3600.0)
    assert used == pytest.approx(5.0)
    assert pack.is_empty(used)
    assert pack.soc(used) == 0.0
    assert pack.drain(1.0, -50.0, 10.0) == 1.0


def test_endurance() -> None:
    assert BatteryPack(118.4).endurance_s(106.5) / 60 == pytest.approx(66.7, abs=0.05)
    with pytest.raises(ValueError):
        BatteryPack().endurance_s(0.0)


@pytest.mark.parametrize(
    ("capacity", "soc"), [(0.0, 1.0), (-1.0, 1.0), (math.nan, 1.0), (10.0, 1.1)]
)
def test_invalid_packs_are_rejected(capacity: float, soc: float) -> None:
    with pytest.raises(ValueError):
        BatteryPack(capacity, soc)


@given(
    soc0=st.floats(0.0, 1.0),
    draws=st.lists(st.tuples(st.floats(-100.0, 500.0), st.floats(0.0, 600.0)), max_size=30),
)
def test_soc_stays_in_range_and_never_rises(soc0: float, draws: list[tuple[float, float]]) -> None:
    pack = BatteryPack(50.0, soc0)
    used = 0.0
    last = pack.soc(used)
    assert last == pytest.approx(soc0)
    for power, dt in draws:
        used = pack.drain(used, power, dt)
        soc = pack.soc(used)
        assert 0.0 <= soc <= 1.0
        assert soc <= last + 1e-15
        last = soc
    assert used <= pack.available_wh
