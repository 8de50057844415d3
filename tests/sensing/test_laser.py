"""The RS 400 model (Table 1): geometry with attitude, noise, dropouts, timing, determinism."""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import pytest
from scipy import stats

from sna.errors import InputError
from sna.randomness import stream
from sna.sensing.laser import (
    LaserConfig,
    LaserRangeFinder,
    PerceivedSample,
    SensorConfigError,
    beam_direction_enu,
    beam_origin_enu_m,
    interpolate_pose,
)
from sna.world.raycast import Raycaster
from sna.world.shapes import (
    Box,
    ConstantVelocity,
    GroundPlane,
    Sphere,
    VerticalCylinder,
    World,
)

WALL = World((Box(10, (0.0, 300.0, 100.0), (400.0, 2.0, 400.0)),), ground=GroundPlane(0.0))


def sensor(world: World, seed: int = 1, **cfg) -> LaserRangeFinder:
    return LaserRangeFinder(LaserConfig(**cfg), Raycaster(world), stream(seed, "laser"))


# ---------------------------------------------------------------------------------- config


@pytest.mark.parametrize(
    ("kw", "field"),
    [
        ({"rate_hz": 5.0}, "rate_hz"),
        ({"rate_hz": 250.0}, "rate_hz"),
        ({"rate_hz": math.nan}, "rate_hz"),
        ({"max_range_m": 0.0}, "max_range_m"),
        ({"noise_sigma_m": -0.1}, "noise_sigma_m"),
        ({"dropout_probability": 1.5}, "dropout_probability"),
        ({"divergence_rad": 0.5}, "divergence_rad"),
        ({"n_rim_rays": 2}, "n_rim_rays"),
        ({"mount_offset_body_m": (0.0, 1.0)}, "mount_offset_body_m"),
        ({"boresight_elevation_rad": math.inf}, "boresight_elevation_rad"),
    ],
)
def test_bad_config_raises_input_error_naming_the_field(kw, field) -> None:
    with pytest.raises(SensorConfigError, match=f"^{field}:") as info:
        LaserConfig(**kw)
    assert isinstance(info.value, InputError)


def test_rate_limits_of_table_1_are_accepted() -> None:
    assert LaserConfig(rate_hz=10).period_s == pytest.approx(0.1)
    assert LaserConfig(rate_hz=200.0).period_s == pytest.approx(0.005)
    assert LaserConfig().max_range_m == 360.0
    assert LaserConfig.TABLE1_DIVERGENCE_RAD == pytest.approx(5e-4)


# -------------------------------------------------------------------------------- geometry


def test_beam_follows_heading_and_pitch(pose) -> None:
    cfg = LaserConfig()
    assert beam_direction_enu(pose(), cfg) == pytest.approx((0.0, 1.0, 0.0))
    assert beam_direction_enu(pose(heading_rad=math.pi / 2), cfg) == pytest.approx((1.0, 0, 0))
    d = beam_direction_enu(pose(pitch_rad=0.2, heading_rad=math.pi), cfg)
    assert d == pytest.approx((0.0, -math.cos(0.2), math.sin(0.2)))


def test_beam_pitches_down_with_the_aircraft_and_hits_the_ground(pose) -> None:
    s = sensor(World((), ground=GroundPlane(0.0)), noise_sigma_m=0.0)
    level = s.sample(pose(0.0))
    assert level.range_m is None and level.truth_obstacle_id is None
    dive = s.sample(pose(0.1, pitch_rad=-0.5))
    assert dive.range_m == pytest.approx(100.0 / math.sin(0.5))
    assert dive.truth_obstacle_id == -1
    assert dive.point_enu_m[2] == pytest.approx(0.0, abs=1e-9)


def test_bank_swings_an_off_axis_beam_down_to_the_ground(pose) -> None:
    # a beam 10 deg right of the nose: level it stays on the horizon; in a 60 deg right bank it
    # points below the horizon (body y axis tilts down) and finds the ground
    cfg = {"boresight_azimuth_rad": math.radians(10.0), "noise_sigma_m": 0.0}
    s = sensor(World((), ground=GroundPlane(0.0)), **cfg)
    assert s.sample(pose(0.0, up_m=30.0)).range_m is None
    bank = s.sample(pose(0.1, up_m=30.0, roll_rad=math.radians(60.0)))
    expect_dz = -math.sin(math.radians(10.0)) * math.sin(math.radians(60.0))
    assert bank.direction_enu[2] == pytest.approx(expect_dz)
    assert bank.range_m == pytest.approx(30.0 / -expect_dz)
    # a pure bank never moves a beam that lies on the body x axis
    d0 = beam_direction_enu(pose(), LaserConfig())
    assert beam_direction_enu(pose(roll_rad=1.2), LaserConfig()) == pytest.approx(d0)


def test_mount_offset_rotates_with_attitude(pose) -> None:
    cfg = LaserConfig(mount_offset_body_m=(0.5, 0.0, 0.1))  # 0.5 m ahead, 0.1 m below
    assert beam_origin_enu_m(pose(), cfg) == pytest.approx((0.0, 0.5, 99.9))
    turned = beam_origin_enu_m(pose(heading_rad=math.pi / 2), cfg)
    assert turned == pytest.approx((0.5, 0.0, 99.9))
    up = beam_origin_enu_m(pose(pitch_rad=math.pi / 2), cfg)
    assert up == pytest.approx((0.0, 0.1, 100.5))  # nose up: the belly faces north


def test_divergence_cone_clips_an_edge_the_centre_ray_misses(pose) -> None:
    # cylinder edge 1 cm beside the centre ray at 100 m; the Table 1 cone is 2.5 cm in radius
    cyl = World((VerticalCylinder(5, (5.01, 100.0), 5.0, 200.0),), ground=None)
    thin = sensor(cyl, noise_sigma_m=0.0)
    assert thin.sample(pose(0.0)).range_m is None
    cone = sensor(
        cyl, noise_sigma_m=0.0, divergence_rad=LaserConfig.TABLE1_DIVERGENCE_RAD, n_rim_rays=8
    )
    smp = cone.sample(pose(0.0))
    # a rim ray meets the curved side ~0.39 m before the tangent point
    assert smp.range_m == pytest.approx(99.61, abs=0.05) and smp.truth_obstacle_id == 5
    # 5 cm beside the ray it is out of the cone as well
    far = World((VerticalCylinder(5, (5.05, 100.0), 5.0, 200.0),), ground=None)
    assert sensor(far, divergence_rad=5e-4, n_rim_rays=8).sample(pose(0.0)).range_m is None


def test_moving_obstacle_is_seen_at_the_exact_sample_time(pose) -> None:
    ball = Sphere(3, (-50.0, 150.0, 100.0), 2.5, motion=ConstantVelocity((10.0, 0.0, 0.0)))
    s = sensor(World((ball,), ground=None), rate_hz=10.0, noise_sigma_m=0.0)
    seen = {}
    while s.next_sample_time_s <= 10.0 + 1e-9:
        smp = s.sample(pose(s.next_sample_time_s))
        seen[round(smp.t_s, 6)] = smp.truth_obstacle_id
    hits = sorted(t for t, i in seen.items() if i == 3)
    # on the beam while |x| <= 2.5 m, i.e. 4.75 s <= t <= 5.25 s
    assert hits == pytest.approx([4.8, 4.9, 5.0, 5.1, 5.2])


# ----------------------------------------------------------------------------- measurement


def test_noise_is_clipped_gaussian_with_the_stated_sigma(pose) -> None:
    s = sensor(WALL, seed=7, rate_hz=200.0)
    err = []
    for _ in range(20000):
        smp = s.sample(pose(s.next_sample_time_s))
        assert smp.truth_range_m == pytest.approx(299.0)
        err.append(smp.range_m - smp.truth_range_m)
    e = np.array(err)
    assert np.abs(e).max() <= 1.0 + 1e-9
    # clipped N(0, 0.5) at +-2 sigma: P(|e| = 1) = 2 * (1 - Phi(2)); variance known in closed form
    p_clip = 2.0 * stats.norm.sf(2.0)
    var = 0.25 * ((1 - p_clip) - 2 * 2.0 * stats.norm.pdf(2.0)) + p_clip * 1.0
    assert np.mean(np.isclose(np.abs(e), 1.0)) == pytest.approx(p_clip, abs=0.006)
    assert e.std() == pytest.approx(math.sqrt(var), rel=0.03)
    assert abs(e.mean()) < 0.015
    # and the unclipped core looks Gaussian: its quantiles match
    assert np.quantile(e, 0.75) == pytest.approx(0.5 * stats.norm.ppf(0.75), abs=0.02)


def test_noise_free_and_custom_sigma(pose) -> None:
    exact = sensor(WALL, noise_sigma_m=0.0).sample(pose(0.0))
    assert exact.range_m == pytest.approx(299.0)
    s = sensor(WALL, seed=3, noise_sigma_m=0.1, noise_clip_m=5.0, rate_hz=200.0)
    e = np.array([s.sample(pose(s.next_sample_time_s)).range_m - 299.0 for _ in range(4000)])
    assert e.std() == pytest.approx(0.1, rel=0.05)


def test_measured_range_never_leaves_zero_to_max(pose) -> None:
    near = World((Box(1, (0.0, 0.3, 100.0), (10.0, 0.2, 10.0)),), ground=None)  # 0.2 m ahead
    s = sensor(near, seed=2, rate_hz=200.0)
    r = [s.sample(pose(s.next_sample_time_s)).range_m for _ in range(500)]
    assert min(r) == 0.0 and max(r) <= 1.2
    edge = World((Box(1, (0.0, 360.0, 100.0), (10.0, 0.5, 10.0)),), ground=None)  # at 359.75 m
    s = sensor(edge, seed=2, rate_hz=200.0)
    r = [s.sample(pose(s.next_sample_time_s)).range_m for _ in range(500)]
    assert max(r) == 360.0 and min(r) >= 358.75


def test_no_return_is_none_never_a_fake_max_range(pose) -> None:
    s = sensor(World((), ground=GroundPlane(0.0)), seed=4, rate_hz=100.0)
    for _ in range(200):
        smp = s.sample(pose(s.next_sample_time_s, pitch_rad=0.05))
        assert smp.range_m is None and smp.point_enu_m is None and not smp.has_return
        assert smp.truth_range_m is None and not smp.dropped
    # just beyond 360 m: still no return
    beyond = World((Box(1, (0.0, 362.0, 100.0), (10.0, 2.0, 10.0)),), ground=None)
    assert sensor(beyond).sample(pose(0.0)).range_m is None


def test_dropouts_at_the_configured_probability(pose) -> None:
    s = sensor(WALL, seed=5, rate_hz=200.0, dropout_probability=0.3)
    out = [s.sample(pose(s.next_sample_time_s)) for _ in range(10000)]
    dropped = np.array([o.dropped for o in out])
    assert dropped.mean() == pytest.approx(0.3, abs=0.015)
    assert all(
        o.range_m is None and o.truth_range_m == pytest.approx(299.0) for o in out if o.dropped
    )
    assert all(o.range_m is not None for o in out if not o.dropped)
    every = sensor(WALL, dropout_probability=1.0)
    assert every.sample(pose(0.0)).range_m is None
    never = sensor(WALL, rate_hz=200.0, dropout_probability=0.0)
    assert all(never.sample(pose(never.next_sample_time_s)).has_return for _ in range(1000))


# ------------------------------------------------------------------------------ determinism


def _run(seed: int, pose) -> list:
    s = sensor(WALL, seed=seed, rate_hz=50.0, dropout_probability=0.2)
    return [s.sample(pose(s.next_sample_time_s, pitch_rad=0.001 * k)) for k in range(300)]


def test_same_seed_same_samples_other_seed_other_samples(pose) -> None:
    a, b, c = _run(11, pose), _run(11, pose), _run(12, pose)
    assert a == b
    assert [x.range_m for x in a] != [x.range_m for x in c]
    assert [x.dropped for x in a] != [x.dropped for x in c]


def test_random_stream_stays_aligned_whether_or_not_the_beam_hits(pose) -> None:
    # the same seed in two worlds: samples that hit in both carry the same noise
    a = sensor(WALL, seed=9, rate_hz=100.0)
    sky = World((), ground=None)
    b = sensor(sky, seed=9, rate_hz=100.0)
    c = sensor(WALL, seed=9, rate_hz=100.0)
    for k in range(100):
        t = a.next_sample_time_s
        ra = a.sample(pose(t)).range_m
        b.sample(pose(t))  # no return: still consumes its draw
        if k % 2:
            assert c.sample(pose(t)).range_m == ra
        else:
            c.sample(pose(t, heading_rad=math.pi))  # looks away from the wall


# ---------------------------------------------------------------------------------- timing


def test_200_hz_sensor_samples_at_exact_times_on_a_120_hz_fdm(pose) -> None:
    s = sensor(WALL, rate_hz=200.0, noise_sigma_m=0.0)
    dt = 1.0 / 120.0
    samples = []
    for k in range(120):
        before = pose(k * dt, north_m=15.0 * k * dt)
        after = pose((k + 1) * dt, north_m=15.0 * (k + 1) * dt)
        samples += s.samples_between(before, after)
    t = np.array([x.t_s for x in samples])
    assert len(samples) == 201  # t = 0, 0.005, ..., 1.0
    assert t == pytest.approx(np.arange(201) / 200.0, abs=1e-12)
    # the pose was interpolated to each sample time: the origin moves at 15 m/s exactly
    north = np.array([x.origin_enu_m[1] for x in samples])
    assert north == pytest.approx(15.0 * t, abs=1e-9)
    assert np.array([x.range_m for x in samples]) == pytest.approx(299.0 - 15.0 * t)
    assert s.next_sample_time_s == pytest.approx(1.005)


def test_sample_at_the_wrong_time_is_refused(pose) -> None:
    s = sensor(WALL, rate_hz=50.0, t_first_s=2.0)
    with pytest.raises(ValueError, match=r"due at t = 2\.0"):
        s.sample(pose(1.99))
    s.sample(pose(2.0))
    assert s.next_sample_time_s == pytest.approx(2.02)
    with pytest.raises(ValueError, match="missed"):
        s.samples_between(pose(5.0), pose(5.01))


def test_interpolate_pose_wraps_heading_and_is_exact_at_the_ends(pose) -> None:
    a = pose(1.0, heading_rad=math.pi - 0.1, east_m=0.0, roll_rad=-0.2)
    b = pose(2.0, heading_rad=-math.pi + 0.1, east_m=10.0, roll_rad=0.2)
    mid = interpolate_pose(a, b, 1.5)
    assert mid.east_m == pytest.approx(5.0)
    assert abs(mid.heading_rad) == pytest.approx(math.pi)  # across the wrap, not through 0
    assert mid.roll_rad == pytest.approx(0.0)
    q = interpolate_pose(a, b, 1.25)
    assert q.heading_rad == pytest.approx(math.pi - 0.05)
    assert interpolate_pose(a, b, 1.0) == a
    assert interpolate_pose(a, b, 2.0) == b
    with pytest.raises(ValueError, match="outside"):
        interpolate_pose(a, b, 2.5)


# --------------------------------------------------------------------------- truth vs perception


def test_perceived_view_carries_no_truth(pose) -> None:
    smp = sensor(WALL).sample(pose(0.0))
    p = smp.perceived
    assert isinstance(p, PerceivedSample)
    assert set(p._fields) == {"t_s", "origin_enu_m", "direction_enu", "range_m"}
    assert p.range_m == smp.range_m
    truth = {f.name for f in fields(smp)} - set(p._fields)
    assert truth == {"truth_range_m", "truth_obstacle_id", "dropped"}
