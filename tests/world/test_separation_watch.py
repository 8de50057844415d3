"""The separation watch: its floor never exceeds the separation the kernel computes, for static
and moving worlds along random flights, and it is tight enough to decide most steps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sna.world.separation import Separation
from sna.world.separation_watch import SeparationWatch, fastest_obstacle_mps
from sna.world.shapes import (
    STATIC,
    ConstantVelocity,
    Sphere,
    VerticalCylinder,
    WaypointTrack,
    World,
)


def _flight(rng: np.random.Generator, n: int, dt_s: float) -> np.ndarray:
    """(x, y, z, t) of a wandering aircraft at ``n`` steps of ``dt_s``."""
    heading = rng.uniform(0.0, 2.0 * math.pi) + np.cumsum(rng.normal(0.0, 0.05, n))
    speed = rng.uniform(10.0, 40.0)
    xy = rng.uniform(0.0, 400.0, 2) + np.cumsum(
        speed * dt_s * np.stack([np.cos(heading), np.sin(heading)], 1), axis=0
    )
    z = rng.uniform(5.0, 80.0) + np.cumsum(rng.normal(0.0, 0.2, n))
    return np.column_stack([xy, z, dt_s * np.arange(1, n + 1)])


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("moving_fraction", [0.0, 0.3, 1.0])
def test_the_floor_is_below_every_computed_separation(
    seed: int, moving_fraction: float, world_factory
) -> None:
    world = world_factory(seed, 40, moving_fraction=moving_fraction)
    separation = Separation(world)
    watch = SeparationWatch(separation)
    rng = np.random.default_rng(seed)
    decided = 0
    for x, y, z, t in _flight(rng, 1500, 1.0 / 120.0).tolist():
        floor = watch.floor_m(x, y, z, t)
        exact = separation.min_separation((x, y, z), t)[0]
        assert floor <= exact
        if rng.uniform() < 0.05 or floor < 0.5 * exact:  # a caller asks now and then
            assert watch.exact_m(x, y, z, t) == exact
        else:
            decided += 1
    assert decided > 0


def test_before_any_exact_value_the_floor_decides_nothing() -> None:
    watch = SeparationWatch(Separation(World((Sphere(1, (0.0, 0.0, 0.0), 1.0),))))
    assert watch.floor_m(50.0, 0.0, 0.0, 0.0) == -math.inf
    assert watch.exact_m(50.0, 0.0, 0.0, 0.0) == pytest.approx(49.0)
    assert watch.floor_m(60.0, 0.0, 0.0, 0.0) == pytest.approx(39.0, abs=1e-3)
    assert math.isnan(watch.floor_m(math.nan, 0.0, 0.0, 0.0))


def test_the_fastest_obstacle_bounds_every_motion() -> None:
    track = WaypointTrack((0.0, 2.0, 3.0), ((0.0, 0.0, 0.0), (6.0, 8.0, 0.0), (6.0, 8.0, 30.0)))
    obstacles = (
        VerticalCylinder(1, (0.0, 0.0), 2.0, 10.0, motion=STATIC),
        Sphere(2, (0.0, 0.0, 50.0), 1.0, motion=ConstantVelocity((3.0, 4.0, 12.0))),
        Sphere(3, (9.0, 0.0, 50.0), 1.0, motion=track),
    )
    assert fastest_obstacle_mps(World(obstacles[:1])) == 0.0
    assert fastest_obstacle_mps(World(obstacles[:2])) == pytest.approx(13.0)
    assert fastest_obstacle_mps(World(obstacles)) == pytest.approx(30.0)
