"""Obstacle values: validation, motion, terrain generators and files, world checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sna.errors import InputError
from sna.world.shapes import (
    STATIC,
    Box,
    ConstantVelocity,
    GroundPlane,
    ObstacleError,
    Sphere,
    Terrain,
    TerrainFileError,
    VerticalCylinder,
    WaypointTrack,
    World,
)


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: VerticalCylinder(1, (0, 0), radius_m=0.0, height_m=10), "radius_m"),
        (lambda: VerticalCylinder(1, (0, 0), radius_m=2.0, height_m=-1), "height_m"),
        (lambda: Box(1, (0, 0, 0), (1.0, 0.0, 1.0)), r"size_m\[1\]"),
        (lambda: Sphere(1, (0, 0, 0), -3.0), "radius_m"),
        (lambda: Sphere(1, (0, 0, math.nan), 3.0), r"centre_enu_m\[2\]"),
        (lambda: Sphere(1, (0, 0), 3.0), "centre_enu_m"),
        (lambda: Sphere(True, (0, 0, 0), 3.0), "id"),
        (lambda: Terrain(np.zeros((4, 4)), cell_m=0.0), "cell_m"),
        (lambda: Terrain(np.zeros(4), cell_m=1.0), "heights_m"),
        (lambda: Terrain(np.array([[0.0, np.inf], [0, 0]]), cell_m=1.0), "heights_m"),
        (lambda: WaypointTrack((0.0, 0.0), ((0, 0, 0), (1, 1, 1))), r"times_s\[1\]"),
        (lambda: WaypointTrack((0.0,), ((0, 0, 0),)), "times_s"),
        (lambda: WaypointTrack((0.0, 1.0), ((0, 0, 0),)), "offsets_enu_m"),
        (lambda: ConstantVelocity((1.0, 2.0)), "vel_enu_mps"),
        (lambda: Sphere(1, (0, 0, 0), 1.0, motion="fast"), "motion"),
    ],
)
def test_bad_values_raise_input_errors_naming_the_field(make, field) -> None:
    with pytest.raises(ObstacleError, match=f"^{field}") as info:
        make()
    assert isinstance(info.value, InputError)
    assert "\n" not in str(info.value)


def test_values_are_frozen_and_normalized() -> None:
    c = VerticalCylinder(np.int64(3), [1, 2], 5, 10)
    assert c.id == 3 and isinstance(c.id, int)
    assert c.centre_en_m == (1.0, 2.0)
    with pytest.raises(AttributeError):
        c.radius_m = 3.0  # type: ignore[misc]
    assert c.known is False and c.motion is STATIC
    assert c.xy_bounds_m() == (-4.0, -3.0, 6.0, 7.0)


def test_box_footprint_grows_with_yaw() -> None:
    b = Box(1, (0, 0, 0), (10, 2, 5), yaw_rad=math.pi / 2)
    assert b.xy_bounds_m() == pytest.approx((-1.0, -5.0, 1.0, 5.0))


def test_constant_velocity_and_track_displacements() -> None:
    cv = ConstantVelocity((2.0, -1.0, 0.5), t_ref_s=10.0)
    assert cv.displacement_enu_m(10.0) == (0.0, 0.0, 0.0)
    assert cv.displacement_enu_m(14.0) == pytest.approx((8.0, -4.0, 2.0))
    tr = WaypointTrack((0.0, 10.0, 20.0), ((0, 0, 0), (10, 0, 0), (10, 20, 0)))
    assert tr.displacement_enu_m(-5.0) == (0.0, 0.0, 0.0)
    assert tr.displacement_enu_m(5.0) == pytest.approx((5.0, 0.0, 0.0))
    assert tr.displacement_enu_m(10.0) == pytest.approx((10.0, 0.0, 0.0))
    assert tr.displacement_enu_m(15.0) == pytest.approx((10.0, 10.0, 0.0))
    assert tr.displacement_enu_m(99.0) == (10.0, 20.0, 0.0)
    s = Sphere(4, (100, 0, 50), 2.0, motion=tr)
    assert s.xy_bounds_m(15.0) == pytest.approx((108.0, 8.0, 112.0, 12.0))


def test_track_from_absolute_positions() -> None:
    tr = WaypointTrack.from_positions((0.0, 4.0), ((100, 0, 50), (100, 40, 50)), (100, 0, 50))
    assert tr.offsets_enu_m == ((0.0, 0.0, 0.0), (0.0, 40.0, 0.0))


def test_terrain_bilinear_heights() -> None:
    h = np.array([[0.0, 10.0, 20.0], [30.0, 40.0, 50.0]])
    t = Terrain(h, cell_m=5.0, origin_en_m=(100.0, 200.0))
    assert t.shape == (2, 3) and t.max_height_m == 50.0
    assert t.xy_bounds_m() == (100.0, 200.0, 110.0, 205.0)
    assert t.height_at(100.0, 200.0) == 0.0
    assert t.height_at(110.0, 205.0) == 50.0
    assert t.height_at(102.5, 202.5) == pytest.approx(20.0)  # centre of the first cell
    assert t.height_at(107.5, 200.0) == pytest.approx(15.0)
    assert t.height_at(99.0, 200.0) is None
    assert not t.heights_m.flags.writeable
    h[0, 0] = 99.0  # the terrain kept its own copy
    assert t.height_at(100.0, 200.0) == 0.0


def test_generators() -> None:
    f = Terrain.flat((5, 7), 2.0, height_m=3.0)
    assert f.shape == (5, 7) and np.all(f.heights_m == 3.0)
    r = Terrain.ridge(
        (101, 101),
        2.0,
        crest_point_en_m=(100.0, 100.0),
        crest_heading_rad=0.0,
        crest_height_m=50.0,
        half_width_m=20.0,
    )
    assert r.height_at(100.0, 10.0) == pytest.approx(50.0)  # on the north-south crest
    assert r.height_at(120.0, 10.0) == pytest.approx(50.0 / math.e)
    a = Terrain.hills((64, 64), 5.0, np.random.default_rng(1))
    b = Terrain.hills((64, 64), 5.0, np.random.default_rng(1))
    c = Terrain.hills((64, 64), 5.0, np.random.default_rng(2))
    assert np.array_equal(a.heights_m, b.heights_m)
    assert not np.array_equal(a.heights_m, c.heights_m)
    assert 0.0 < a.max_height_m <= 8 * 60.0
    with pytest.raises(ObstacleError, match=r"^max_radius_m"):
        Terrain.hills((8, 8), 1.0, np.random.default_rng(0), min_radius_m=10, max_radius_m=5)
    with pytest.raises(ObstacleError, match=r"^shape"):
        Terrain.flat((1, 8), 1.0)


def test_terrain_files(tmp_path) -> None:
    good = tmp_path / "good.npy"
    np.save(good, np.arange(12, dtype=np.float32).reshape(3, 4))
    t = Terrain.from_npy(good, 10.0, (5.0, 6.0))
    assert t.shape == (3, 4) and t.heights_m.dtype == np.float64
    assert t.height_at(15.0, 6.0) == 1.0

    with pytest.raises(TerrainFileError, match="not found") as info:
        Terrain.from_npy(tmp_path / "missing.npy", 1.0)
    assert isinstance(info.value, InputError)

    ints = tmp_path / "ints.npy"
    np.save(ints, np.zeros((4, 4), dtype=np.int16))
    with pytest.raises(TerrainFileError, match=r"dtype must be float32 or float64.*int16"):
        Terrain.from_npy(ints, 1.0)

    nan = tmp_path / "nan.npy"
    arr = np.zeros((4, 4))
    arr[2, 1] = np.nan
    np.save(nan, arr)
    with pytest.raises(TerrainFileError, match="1 NaN/infinite heights, first at row 2, column 1"):
        Terrain.from_npy(nan, 1.0)

    flat = tmp_path / "line.npy"
    np.save(flat, np.zeros(5))
    with pytest.raises(TerrainFileError, match="2-D grid"):
        Terrain.from_npy(flat, 1.0)

    junk = tmp_path / "junk.npy"
    junk.write_text("not an array")
    with pytest.raises(TerrainFileError, match="not a readable"):
        Terrain.from_npy(junk, 1.0)

    objs = tmp_path / "objs.npy"
    np.save(objs, np.array([[None, 1], [2, 3]], dtype=object), allow_pickle=True)
    with pytest.raises(TerrainFileError):
        Terrain.from_npy(objs, 1.0)


def test_world_checks_ids_and_terrain_bounds() -> None:
    ter = Terrain.flat((11, 11), 10.0)
    ok = World((VerticalCylinder(1, (50, 50), 5, 10), Sphere(2, (20, 20, 5), 3)), ter)
    assert ok.by_id(2).radius_m == 3.0 and ok.by_id(-1) is ok.ground and ok.by_id(-2) is ter
    with pytest.raises(KeyError):
        ok.by_id(77)
    with pytest.raises(ObstacleError, match=r"obstacles\[1\].id: 1 already used by obstacles\[0\]"):
        World((Sphere(1, (0, 0, 0), 1), Sphere(1, (5, 0, 0), 1)))
    with pytest.raises(ObstacleError, match=r"ground.id: -2 already used by terrain"):
        World((), ter, GroundPlane(0.0, id=-2))
    with pytest.raises(ObstacleError, match=r"obstacles\[0\]: footprint .* outside the terrain"):
        World((VerticalCylinder(1, (98, 50), 5, 10),), ter)
    track = WaypointTrack((0.0, 5.0), ((0, 0, 0), (500, 0, 0)))
    with pytest.raises(ObstacleError, match=r"at t = 5 s lies outside the terrain"):
        World((Sphere(3, (50, 50, 20), 2, motion=track),), ter)
    with pytest.raises(ObstacleError, match=r"obstacles\[0\]: not an obstacle shape"):
        World((ter,))  # type: ignore[arg-type]


def test_scalar_and_vector_heights_agree() -> None:
    t = Terrain.hills((40, 30), 3.0, np.random.default_rng(4), origin_en_m=(-10.0, 5.0))
    rng = np.random.default_rng(5)
    x = rng.uniform(-12.0, 80.0, 500)
    y = rng.uniform(3.0, 125.0, 500)
    vec = t.heights_at(x, y)
    for k in range(500):
        h = t.height_at(float(x[k]), float(y[k]))
        if h is None:
            assert math.isnan(vec[k])
        else:
            assert h == pytest.approx(vec[k], abs=1e-9)
    assert np.isnan(vec).any() and not np.isnan(vec).all()
