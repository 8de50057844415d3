"""Shared helpers for the sensing tests: aircraft poses."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from sna.dynamics.interface import AircraftState


def make_pose(t_s: float = 0.0, **fields: float) -> AircraftState:
    """A level pose at 100 m heading north at 15 m/s, with ``fields`` overridden."""
    base = dict.fromkeys(AircraftState._fields, 0.0)
    base.update(
        t_s=t_s,
        up_m=100.0,
        v_north_mps=15.0,
        airspeed_mps=15.0,
        alt_msl_m=100.0,
        battery_soc=1.0,
    )
    base.update(fields)
    return AircraftState(**base)


@pytest.fixture(scope="session")
def pose() -> Callable[..., AircraftState]:
    return make_pose
