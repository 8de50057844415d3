"""The raycaster: exact cases, oracles (numpy brute force, dense marching) and invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sna.world.raycast import NO_HIT_ID, Raycaster, brute_force_cast, unit_vector
from sna.world.separation import signed_distance_m
from sna.world.shapes import (
    Box,
    ConstantVelocity,
    GroundPlane,
    Sphere,
    Terrain,
    VerticalCylinder,
    WaypointTrack,
    World,
)

HYP = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def cast(world: World, o, d, t=0.0, rmax=360.0):
    return Raycaster(world).cast(o, d, t, rmax)


# ------------------------------------------------------------------------------ exact cases


def test_cylinder_head_on_range_is_distance_minus_radius() -> None:
    w = World((VerticalCylinder(7, (0.0, 200.0), radius_m=5.0, height_m=100.0),), ground=None)
    hit = cast(w, (0.0, 0.0, 50.0), (0.0, 1.0, 0.0))
    assert hit is not None
    assert hit.range_m == pytest.approx(195.0, abs=1e-12)
    assert hit.obstacle_id == 7
    assert hit.point_enu_m == pytest.approx((0.0, 195.0, 50.0))


def test_cylinder_beam_over_the_top_misses_and_vertical_beam_hits_the_cap() -> None:
    w = World((VerticalCylinder(1, (0.0, 100.0), radius_m=5.0, height_m=40.0),), ground=None)
    assert cast(w, (0.0, 0.0, 41.0), (0.0, 1.0, 0.0)) is None
    down = cast(w, (1.0, 100.0, 90.0), (0.0, 0.0, -1.0))
    assert down is not None and down.range_m == pytest.approx(50.0)


def test_sphere_offset_beam_chord() -> None:
    w = World((Sphere(3, (0.0, 100.0, 0.0), 10.0),), ground=None)
    hit = cast(w, (6.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    assert hit is not None and hit.range_m == pytest.approx(100.0 - 8.0)


def test_yawed_box_hits_its_corner_face() -> None:
    # a 20 m cube turned 45 degrees: the beam along +y meets the corner at sqrt(2) * 10 m
    w = World((Box(2, (0.0, 100.0, 0.0), (20.0, 20.0, 20.0), yaw_rad=math.pi / 4),), ground=None)
    hit = cast(w, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    assert hit is not None and hit.range_m == pytest.approx(100.0 - 10.0 * math.sqrt(2.0))
    # unrotated it is the face at 10 m
    w0 = World((Box(2, (0.0, 100.0, 0.0), (20.0, 20.0, 20.0)),), ground=None)
    assert cast(w0, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)).range_m == pytest.approx(90.0)


def test_ground_plane_dive_and_no_return_upwards() -> None:
    w = World((), ground=GroundPlane(10.0, id=-1))
    hit = cast(w, (0.0, 0.0, 110.0), (0.0, math.cos(0.5), -math.sin(0.5)))
    assert hit is not None
    assert hit.range_m == pytest.approx(100.0 / math.sin(0.5))
    assert hit.obstacle_id == -1
    assert cast(w, (0.0, 0.0, 110.0), (0.0, 1.0, 0.01)) is None
    # a ground hit beyond the maximum range is no return, not a range of 360 m
    assert cast(w, (0.0, 0.0, 110.0), (0.0, 1.0, -0.1)) is None


def test_flat_terrain_range_and_footprint_edge() -> None:
    ter = Terrain.flat((11, 11), 10.0, (0.0, 0.0), height_m=20.0)
    w = World((), ter, ground=None)
    hit = cast(w, (50.0, 50.0, 30.0), (0.0, 0.0, -1.0))
    assert hit is not None and hit.range_m == pytest.approx(10.0) and hit.obstacle_id == -2
    # off the footprint there is no terrain
    assert cast(w, (150.0, 50.0, 30.0), (0.0, 0.0, -1.0)) is None


def test_bilinear_cell_is_hit_where_the_saddle_is() -> None:
    # one cell with corners 0, 10, 10, 0: h(u, v) = 10 (u + v - 2uv); at the centre h = 5
    ter = Terrain(np.array([[0.0, 10.0], [10.0, 0.0]]), 10.0)
    w = World((), ter, ground=None)
    for u, v in ((0.5, 0.5), (0.25, 0.75), (0.1, 0.3)):
        h = 10.0 * (u + v - 2 * u * v)
        hit = cast(w, (10.0 * u, 10.0 * v, 50.0), (0.0, 0.0, -1.0))
        assert hit is not None and hit.range_m == pytest.approx(50.0 - h, abs=1e-9)


@pytest.mark.parametrize(
    "obstacle",
    [
        VerticalCylinder(1, (0.0, 0.0), 5.0, 20.0),
        Box(1, (0.0, 0.0, 10.0), (4.0, 4.0, 40.0), 0.3),
        Sphere(1, (0.0, 0.0, 10.0), 3.0),
    ],
)
def test_beam_starting_inside_returns_zero(obstacle) -> None:
    w = World((obstacle,), ground=None)
    for d in ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (-0.3, 0.2, -0.9)):
        hit = cast(w, (0.5, -0.5, 10.0), d)
        assert hit is not None and hit.range_m == 0.0 and hit.obstacle_id == 1


def test_beam_starting_under_terrain_or_ground_returns_zero() -> None:
    ter = Terrain.flat((3, 3), 10.0, height_m=20.0)
    assert cast(World((), ter, ground=None), (5.0, 5.0, 19.0), (0, 0, 1)).range_m == 0.0
    assert cast(World(()), (5.0, 5.0, -1.0), (0, 0, 1)).range_m == 0.0


def test_no_return_in_fast_path_is_inf_and_sentinel_id() -> None:
    rc = Raycaster(World((), ground=None))
    assert rc.cast_range(0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 360.0) == (math.inf, NO_HIT_ID)


def test_zero_direction_is_rejected() -> None:
    with pytest.raises(ValueError, match="direction"):
        unit_vector((0.0, 0.0, 0.0))


# ------------------------------------------------------------------------------ moving shapes


def test_moving_sphere_is_evaluated_at_the_sample_time() -> None:
    mov = Sphere(5, (-100.0, 200.0, 50.0), 4.0, motion=ConstantVelocity((20.0, 0.0, 0.0)))
    rc = Raycaster(World((mov,), ground=None))
    o, d = (0.0, 0.0, 50.0), (0.0, 1.0, 0.0)
    assert rc.cast(o, d, t_s=0.0) is None  # still 100 m to the west
    hit = rc.cast(o, d, t_s=5.0)  # now on the beam
    assert hit is not None and hit.range_m == pytest.approx(196.0) and hit.obstacle_id == 5
    assert rc.cast(o, d, t_s=10.0) is None  # passed


def test_waypoint_track_box_follows_its_track() -> None:
    track = WaypointTrack((0.0, 10.0), ((0.0, 0.0, 0.0), (0.0, -100.0, 0.0)))
    b = Box(9, (0.0, 300.0, 50.0), (10.0, 10.0, 10.0), motion=track)
    rc = Raycaster(World((b,), ground=None))
    for t, expect in ((-1.0, 295.0), (0.0, 295.0), (5.0, 245.0), (10.0, 195.0), (99.0, 195.0)):
        assert rc.cast((0.0, 0.0, 50.0), (0.0, 1.0, 0.0), t_s=t).range_m == pytest.approx(expect)


# ------------------------------------------------------------------------------------ oracles


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_oracle_against_numpy_brute_force(seed, world_factory, beam_factory) -> None:
    world = world_factory(seed, 40, terrain=True)
    moving = world_factory(seed + 100, 40, moving_fraction=0.5)
    rng = np.random.default_rng(seed)
    hits = 0
    for w in (world, moving):
        rc = Raycaster(w)
        for _ in range(150):
            o, d = beam_factory(rng)
            t = float(rng.uniform(0.0, 15.0))
            fast = rc.cast(o, d, t, 360.0)
            ref = brute_force_cast(w, o, d, t, 360.0)
            assert (fast is None) == (ref is None), (o, d, t, fast, ref)
            if fast is not None:
                hits += 1
                assert fast.range_m == pytest.approx(ref.range_m, abs=1e-7, rel=1e-9)
                if abs(fast.range_m - ref.range_m) < 1e-12 or fast.obstacle_id == ref.obstacle_id:
                    continue
                # two solids at exactly the same range: either id is right
                pytest.fail(f"id mismatch {fast} vs {ref}")
    assert hits > 100  # the scenes are dense enough to test something


def _surface_gap(world: World, hit) -> float:
    """How far the reported hit point is from the surface of the solid it names."""
    x, y, z = hit.point_enu_m
    if world.ground is not None and hit.obstacle_id == world.ground.id:
        return abs(z - world.ground.height_m)
    if world.terrain is not None and hit.obstacle_id == world.terrain.id:
        return abs(z - world.terrain.height_at(x, y))
    return abs(signed_distance_m(world.by_id(hit.obstacle_id), hit.point_enu_m, 0.0))


@pytest.mark.parametrize("seed", [11, 12])
def test_oracle_against_dense_marching(seed, world_factory, beam_factory, marcher) -> None:
    step = 0.01
    world = world_factory(seed, 25, terrain=True)
    rng = np.random.default_rng(seed)
    rc = Raycaster(world)
    grazes = 0
    n = 60
    for _ in range(n):
        o, d = beam_factory(rng)
        fast = rc.cast(o, d, 0.0, 200.0)
        r_m, id_m = marcher(world, o, d, 0.0, 200.0, step)
        if r_m is None:
            if fast is not None:  # only a graze shorter than the march step may slip through
                grazes += 1
                assert _surface_gap(world, fast) < 1e-6
            continue
        assert fast is not None, (o, d, r_m)
        assert r_m - step - 1e-9 <= fast.range_m <= r_m + 1e-9
        if fast.range_m > 0.0:
            assert _surface_gap(world, fast) < 1e-6
        if fast.range_m < r_m - 1e-6:
            continue  # entered between two march samples; ids may differ at a corner
        assert fast.obstacle_id == id_m
    assert grazes <= 2


def test_big_terrain_against_brute_force() -> None:
    ter = Terrain.hills((1024, 1024), 2.0, np.random.default_rng(5), n_hills=40, max_height_m=80)
    w = World((), ter, ground=None)
    rc = Raycaster(w)
    rng = np.random.default_rng(6)
    hits = 0
    for _ in range(6):
        x, y = rng.uniform(100.0, 1900.0, 2)
        o = np.array([x, y, ter.height_at(x, y) + rng.uniform(2.0, 30.0)])
        d = np.array([*rng.normal(size=2), -rng.uniform(0.0, 0.15)])
        fast = rc.cast(o, d)
        ref = brute_force_cast(w, o, d)
        assert (fast is None) == (ref is None)
        if fast is not None:
            hits += 1
            assert fast.range_m == pytest.approx(ref.range_m, abs=1e-7)
    assert hits >= 2


def test_index_cell_size_does_not_change_results(world_factory, beam_factory) -> None:
    w = world_factory(21, 60)
    casters = [Raycaster(w, index_cell_m=c) for c in (0.7, 13.0, 5000.0)] + [Raycaster(w)]
    rng = np.random.default_rng(21)
    for _ in range(100):
        o, d = beam_factory(rng)
        out = {rc.cast_range(*o, *d, 0.0, 360.0) for rc in casters}
        assert len(out) == 1


def test_cast_many_equals_cast(world_factory, beam_factory) -> None:
    w = world_factory(31, 40, terrain=True)
    rc = Raycaster(w)
    rng = np.random.default_rng(31)
    beams = [beam_factory(rng) for _ in range(50)]
    org = np.array([b[0] for b in beams])
    dirs = np.array([b[1] for b in beams])
    r, ids = rc.cast_many(org, dirs, 0.0, 360.0)
    for k, (o, d) in enumerate(beams):
        r1, id1 = rc.cast_range(*o, *d, 0.0, 360.0)
        assert ids[k] == id1
        assert r[k] == pytest.approx(r1, rel=1e-12) or (r[k] == r1 == math.inf)


# --------------------------------------------------------------------------------- properties

seeds = st.integers(min_value=0, max_value=2**31 - 1)
unit3 = st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(
    lambda v: 1e-3 < math.hypot(*v)
)


@HYP
@given(seed=seeds, d=unit3, rmax=st.floats(1.0, 500.0))
def test_range_within_zero_and_max(seed, d, rmax, world_factory, beam_factory) -> None:
    w = world_factory(seed, 20, terrain=bool(seed % 2))
    o, _ = beam_factory(np.random.default_rng(seed))
    hit = Raycaster(w).cast(o, d, 0.0, rmax)
    if hit is not None:
        assert 0.0 <= hit.range_m <= rmax


@HYP
@given(seed=seeds, d=unit3)
def test_adding_an_obstacle_never_lengthens_the_range(
    seed, d, world_factory, beam_factory, obstacles_factory
) -> None:
    w = world_factory(seed, 15, terrain=bool(seed % 2))
    rng = np.random.default_rng(seed + 1)
    o, _ = beam_factory(rng)
    extra = obstacles_factory(rng, 3, first_id=1000)
    before = Raycaster(w).cast(o, d)
    after = Raycaster(World(w.obstacles + tuple(extra), w.terrain, w.ground)).cast(o, d)
    if before is not None:
        assert after is not None and after.range_m <= before.range_m


@HYP
@given(seed=seeds, d=unit3, frac=st.floats(0.0, 0.999))
def test_beam_from_inside_any_obstacle_returns_zero(seed, d, frac, obstacles_factory) -> None:
    rng = np.random.default_rng(seed)
    (ob,) = obstacles_factory(rng, 1)
    # a point strictly inside: shrink towards the shape's centre
    if isinstance(ob, VerticalCylinder):
        c = np.array([*ob.centre_en_m, ob.base_up_m + 0.5 * ob.height_m])
        p = c + frac * np.array([ob.radius_m * 0.7, 0.0, 0.49 * ob.height_m])
    elif isinstance(ob, Box):
        p = np.array(ob.centre_enu_m) + frac * np.array([0.0, 0.0, 0.49 * ob.size_m[2]])
    else:
        p = np.array(ob.centre_enu_m) + frac * np.array([0.0, 0.99 * ob.radius_m, 0.0])
    hit = Raycaster(World((ob,), ground=None)).cast(p, d)
    assert hit is not None and hit.range_m == 0.0 and hit.obstacle_id == ob.id


def _rotated(world: World, a: float) -> World:
    c, s = math.cos(a), math.sin(a)

    def rot(x: float, y: float) -> tuple[float, float]:
        return (c * x - s * y, s * x + c * y)

    out = []
    for o in world.obstacles:
        if isinstance(o, VerticalCylinder):
            out.append(
                VerticalCylinder(o.id, rot(*o.centre_en_m), o.radius_m, o.height_m, o.base_up_m)
            )
        elif isinstance(o, Box):
            out.append(
                Box(o.id, (*rot(*o.centre_enu_m[:2]), o.centre_enu_m[2]), o.size_m, o.yaw_rad + a)
            )
        else:
            out.append(Sphere(o.id, (*rot(*o.centre_enu_m[:2]), o.centre_enu_m[2]), o.radius_m))
    return World(tuple(out), None, world.ground)


@HYP
@given(seed=seeds, d=unit3, angle=st.floats(-math.pi, math.pi))
def test_rotating_scene_and_beam_about_the_vertical_keeps_the_range(
    seed, d, angle, world_factory, beam_factory
) -> None:
    w = world_factory(seed, 20)  # terrain grids are axis-aligned: primitives and ground only
    o, _ = beam_factory(np.random.default_rng(seed))
    c, s = math.cos(angle), math.sin(angle)
    dn = unit_vector(d)
    o2 = (c * o[0] - s * o[1], s * o[0] + c * o[1], o[2])
    d2 = (c * dn[0] - s * dn[1], s * dn[0] + c * dn[1], dn[2])
    a = Raycaster(w).cast(o, dn)
    b = Raycaster(_rotated(w, angle)).cast(o2, d2)
    assert (a is None) == (b is None) or abs((a or b).range_m - 360.0) < 1e-6
    if a is not None and b is not None:
        assert b.range_m == pytest.approx(a.range_m, abs=1e-6)


@HYP
@given(seed=seeds, t=st.floats(0.0, 30.0), d=unit3)
def test_moving_world_equals_the_static_world_frozen_at_that_time(
    seed, t, d, world_factory, beam_factory
) -> None:
    w = world_factory(seed, 20, moving_fraction=0.6)
    frozen = []
    for o in w.obstacles:
        dx, dy, dz = o.motion.displacement_enu_m(t)
        if isinstance(o, VerticalCylinder):
            cx, cy = o.centre_en_m
            frozen.append(
                VerticalCylinder(o.id, (cx + dx, cy + dy), o.radius_m, o.height_m, o.base_up_m + dz)
            )
        elif isinstance(o, Box):
            cx, cy, cz = o.centre_enu_m
            frozen.append(Box(o.id, (cx + dx, cy + dy, cz + dz), o.size_m, o.yaw_rad))
        else:
            cx, cy, cz = o.centre_enu_m
            frozen.append(Sphere(o.id, (cx + dx, cy + dy, cz + dz), o.radius_m))
    o, _ = beam_factory(np.random.default_rng(seed))
    a = Raycaster(w).cast(o, d, t_s=t)
    b = Raycaster(World(tuple(frozen), None, w.ground)).cast(o, d, t_s=0.0)
    assert (a is None) == (b is None)
    if a is not None:
        assert a.range_m == pytest.approx(b.range_m, abs=1e-7)


@pytest.mark.parametrize("cell_m", [1.0, 2.0, 7.0, None])
def test_nearer_obstacle_behind_a_farther_ones_footprint_is_found(cell_m) -> None:
    # a thin diagonal slab whose footprint box covers the beam from y = 9 on, crossed at y = 30,
    # and a small ball at y = 20 that lives only in later index cells: the ball must win
    slab = Box(1, (0.0, 30.0, 10.0), (60.0, 1.0, 20.0), yaw_rad=math.pi / 4)
    ball = Sphere(2, (0.0, 20.0, 10.0), 1.0)
    far = Sphere(3, (40.0, 80.0, 10.0), 1.0)  # widens the index grid
    w = World((slab, ball, far), ground=None)
    hit = Raycaster(w, index_cell_m=cell_m).cast((0.0, 0.0, 10.0), (0.0, 1.0, 0.0))
    assert hit is not None and hit.obstacle_id == 2 and hit.range_m == pytest.approx(19.0)
    w2 = World((slab, far), ground=None)
    hit2 = Raycaster(w2, index_cell_m=cell_m).cast((0.0, 0.0, 10.0), (0.0, 1.0, 0.0))
    assert hit2 is not None and hit2.obstacle_id == 1
    assert hit2.range_m == pytest.approx(30.0 - 0.5 * math.sqrt(2.0))


def test_compile_kernels_leaves_compiled_signatures() -> None:
    from sna.world import raycast, separation

    raycast.compile_kernels()
    separation.compile_kernels()
    assert raycast._cast_kernel.signatures and raycast._cast_many_kernel.signatures
    assert separation._min_sep_kernel.signatures


def test_cast_many_at_casts_each_beam_at_its_own_time(world_factory, beam_factory) -> None:
    """Against cast_range beam by beam, with moving obstacles (a ball crossing the beams)."""
    w = world_factory(32, 30, terrain=False)
    ball = Sphere(77, (-40.0, 120.0, 60.0), 4.0, motion=ConstantVelocity((20.0, 0.0, 0.0)))
    w = World((*w.obstacles, ball), ground=w.ground)
    rc = Raycaster(w)
    rng = np.random.default_rng(32)
    beams = [beam_factory(rng) for _ in range(40)]
    beams += [(np.array([0.0, 0.0, 60.0]), np.array([0.0, 1.0, 0.0]))] * 40
    org = np.array([b[0] for b in beams])
    dirs = np.array([unit_vector(b[1]) for b in beams])
    times = np.linspace(0.0, 4.0, len(beams))
    r, ids = rc.cast_many_at(org, dirs, times, 300.0)
    for k, (o, d) in enumerate(zip(org, dirs, strict=True)):
        r1, id1 = rc.cast_range(*o.tolist(), *d.tolist(), float(times[k]), 300.0)
        assert ids[k] == id1
        assert r[k] == r1
    assert 77 in ids.tolist()  # the ball is on the beam only for a while
    assert not np.all(ids[40:] == 77)
