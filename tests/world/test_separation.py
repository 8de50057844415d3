"""Separation, clearance and contact: exact cases, the brute-force oracle and invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sna.world.raycast import NO_HIT_ID, Raycaster
from sna.world.separation import (
    Contact,
    Separation,
    brute_force_height_above_ground_m,
    brute_force_min_separation,
    signed_distance_m,
)
from sna.world.shapes import Box, GroundPlane, Sphere, Terrain, VerticalCylinder, World


def test_signed_distances_of_each_shape() -> None:
    cyl = VerticalCylinder(1, (0, 0), radius_m=5, height_m=10)
    assert signed_distance_m(cyl, (8, 0, 5), 0.0) == pytest.approx(3.0)
    assert signed_distance_m(cyl, (0, 0, 13), 0.0) == pytest.approx(3.0)
    assert signed_distance_m(cyl, (8, 0, 14), 0.0) == pytest.approx(5.0)  # to the rim
    assert signed_distance_m(cyl, (0, 0, 5), 0.0) == pytest.approx(-5.0)
    box = Box(2, (0, 0, 0), (4, 2, 2), yaw_rad=math.pi / 2)  # long side now along north
    assert signed_distance_m(box, (0, 5, 0), 0.0) == pytest.approx(3.0)
    assert signed_distance_m(box, (3, 0, 0), 0.0) == pytest.approx(2.0)
    assert signed_distance_m(box, (0, 0, 0), 0.0) == pytest.approx(-1.0)
    sph = Sphere(3, (1, 1, 1), 2)
    assert signed_distance_m(sph, (1, 1, 6), 0.0) == pytest.approx(3.0)


@pytest.mark.parametrize("seed", [0, 1])
def test_indexed_kernel_matches_brute_force(seed, world_factory) -> None:
    w = world_factory(seed, 300, moving_fraction=0.2, extent_m=2000.0)
    sep = Separation(w)
    rng = np.random.default_rng(seed)
    for _ in range(300):
        p = (*rng.uniform(-400.0, 2400.0, 2), rng.uniform(-10.0, 150.0))
        t = float(rng.uniform(0.0, 20.0))
        fast = sep.min_separation(p, t)
        ref = brute_force_min_separation(w, p, t)
        assert fast[0] == pytest.approx(ref[0], abs=1e-9)
        assert fast[1] == ref[1]


def test_empty_world_has_infinite_separation() -> None:
    sep = Separation(World((), ground=None))
    assert sep.min_separation((0, 0, 0), 0.0) == (math.inf, NO_HIT_ID)
    assert sep.height_above_ground_m((0, 0, 0)) == math.inf
    assert sep.contact((0, 0, 0), 0.0) is Contact.NONE


def test_height_above_ground_and_terrain() -> None:
    ter = Terrain.flat((11, 11), 10.0, height_m=30.0)
    w = World((), ter, GroundPlane(5.0))
    sep = Separation(w)
    assert sep.height_above_ground_m((50, 50, 100)) == pytest.approx(70.0)  # over terrain
    assert sep.height_above_ground_m((500, 50, 100)) == pytest.approx(95.0)  # off its grid
    assert sep.height_above_ground_m((50, 50, 20)) == pytest.approx(-10.0)


def test_contact_classification() -> None:
    w = World((VerticalCylinder(4, (0, 0), 5, 50),), None, GroundPlane(0.0))
    sep = Separation(w)
    assert sep.contact((20, 0, 30), 0.0) is Contact.NONE
    assert sep.contact((5, 0, 30), 0.0) is Contact.COLLISION  # touching counts
    assert sep.contact((6, 0, 30), 0.0, radius_m=1.0) is Contact.COLLISION
    assert sep.contact((20, 0, 0.0), 0.0) is Contact.GROUND_IMPACT
    assert sep.contact((20, 0, 0.5), 0.0, radius_m=1.0) is Contact.GROUND_IMPACT
    assert sep.contact((3, 0, 0.0), 0.0) is Contact.COLLISION  # both: the obstacle wins


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    d=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(
        lambda v: math.hypot(*v) > 1e-3
    ),
)
def test_no_beam_reaches_an_obstacle_closer_than_the_separation(
    seed, d, world_factory, beam_factory
) -> None:
    # the distance to the nearest surface bounds every beam's range to an obstacle from below
    w = world_factory(seed, 25, ground=False, moving_fraction=0.3)
    o, _ = beam_factory(np.random.default_rng(seed))
    t = float(seed % 17)
    sep, _ = Separation(w).min_separation(tuple(o), t)
    hit = Raycaster(w).cast(o, d, t_s=t)
    if hit is not None:
        assert hit.range_m >= max(sep, 0.0) - 1e-9
        if sep > 0.0:
            # and the surface point it found is at distance ~0 from that obstacle
            ob = w.by_id(hit.obstacle_id)
            assert abs(signed_distance_m(ob, hit.point_enu_m, t)) < 1e-6


def test_clearance_kernel_matches_the_shapes() -> None:
    ter = Terrain.hills((50, 60), 4.0, np.random.default_rng(8), origin_en_m=(10.0, -20.0))
    for ground in (None, GroundPlane(3.0)):
        w = World((), ter, ground)
        sep = Separation(w)
        rng = np.random.default_rng(9)
        for _ in range(300):
            p = (rng.uniform(0.0, 260.0), rng.uniform(-30.0, 200.0), rng.uniform(-20.0, 200.0))
            ref = brute_force_height_above_ground_m(w, p)
            got = sep.height_above_ground_m(p)
            assert got == pytest.approx(ref, abs=1e-9) or got == ref == math.inf


@pytest.mark.parametrize("ground_m", [None, 0.0, -12.5, 37.25])
def test_the_clearance_without_terrain_is_the_kernels_bit_for_bit(ground_m) -> None:
    from sna.world.separation import _clearance_kernel

    ground = None if ground_m is None else GroundPlane(ground_m)
    world = World((Sphere(1, (0.0, 0.0, 0.0), 1.0),), None, ground)
    sep = Separation(world)
    rng = np.random.default_rng(7)
    for x, y, z in rng.uniform(-1e4, 1e4, (500, 3)).tolist():
        fast = sep.height_above_ground_m((x, y, z))
        assert fast == _clearance_kernel(sep._F, sep._I, x, y, z)
        assert fast == brute_force_height_above_ground_m(world, (x, y, z))
