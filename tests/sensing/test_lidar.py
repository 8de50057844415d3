"""The scanning lidar: scan pattern, geometry against the laser's, the laser's noise model as
arrays, draws independent of how the steps cut the scan."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from sna.randomness import stream
from sna.sensing.laser import (
    LaserConfig,
    LaserRangeFinder,
    NoiseDraws,
    beam_direction_enu,
    beam_origin_enu_m,
    measure_ranges,
)
from sna.sensing.lidar import LidarSensor, LidarSpec
from sna.world.raycast import Raycaster
from sna.world.shapes import Box, ConstantVelocity, GroundPlane, Sphere, World

RING = World(
    (
        Box(10, (0.0, 60.0, 100.0), (200.0, 2.0, 400.0)),
        Box(11, (0.0, -60.0, 100.0), (200.0, 2.0, 400.0)),
        Box(12, (70.0, 0.0, 100.0), (2.0, 200.0, 400.0)),
        Sphere(13, (-80.0, 0.0, 100.0), 6.0, motion=ConstantVelocity((0.0, 5.0, 0.0))),
    ),
    ground=GroundPlane(0.0),
)


def lidar(seed: int = 2, **fields) -> LidarSensor:
    spec = LidarSpec(**fields)
    return LidarSensor(spec, Raycaster(RING), stream(seed, "sensor.lidar"))


def states(pose, t_end_s: float, dt_s: float):
    """A climbing, banked turn whose heading wraps through +-pi."""
    n = round(t_end_s / dt_s)
    return [
        pose(
            k * dt_s,
            east_m=2.0 * k * dt_s,
            north_m=3.0 * k * dt_s,
            heading_rad=math.remainder(3.0 + 0.3 * k * dt_s, 2 * math.pi),
            roll_rad=0.3 - 0.1 * k * dt_s,
            pitch_rad=0.05,
        )
        for k in range(n + 1)
    ]


def fly(sensor, poses):
    out = []
    for before, after in itertools.pairwise(poses):
        batch = sensor.samples_between(before, after)
        out += list(zip(batch.samples, batch.poses, strict=True))
    return out


@pytest.mark.parametrize(
    ("fov", "res", "n"), [(360.0, 1.0, 360), (360.0, 0.7, 514), (90.0, 1.0, 91), (100.0, 3.0, 34)]
)
def test_a_sweep_has_its_directions_once(fov: float, res: float, n: int) -> None:
    spec = LidarSpec(fov_deg=fov, resolution_deg=res)
    assert spec.points_per_sweep == n
    body = spec.body_directions()
    az = np.degrees(np.arctan2(body[:, 1], body[:, 0]))
    assert np.allclose(np.linalg.norm(body, axis=1), 1.0)
    if fov < 360.0:
        assert az[0] == pytest.approx(-fov / 2) and az[-1] <= fov / 2 + 1e-9
    assert len({round(float(a), 6) for a in az}) == n


@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), (0.3, -0.2, 0.1)])
def test_every_point_is_the_laser_geometry_at_its_own_time(pose, offset) -> None:
    """Oracle: the laser's scalar beam_direction_enu / beam_origin_enu_m at the laser's
    interpolated pose, per point, through a heading wrap, a bank and a climb."""
    sensor = lidar(
        fov_deg=120.0,
        resolution_deg=2.0,
        points_per_s=3000.0,
        elevation_deg=-3.0,
        boresight_azimuth_deg=10.0,
        mount_offset_m=offset,
    )
    got = fly(sensor, states(pose, 1.5, 1.0 / 120.0))
    assert len(got) == math.floor(1.5 * 3000.0) + 1
    n = sensor.spec.points_per_sweep
    rc = Raycaster(RING)
    for k, (sample, p) in enumerate(got[::7]):
        k *= 7
        assert sample.t_s == pytest.approx(k / 3000.0, abs=1e-12)
        az = 10.0 - 60.0 + 2.0 * (k % n)
        config = LaserConfig(
            boresight_azimuth_rad=math.radians(az),
            boresight_elevation_rad=math.radians(-3.0),
            mount_offset_body_m=offset,
        )
        assert sample.direction_enu == pytest.approx(beam_direction_enu(p, config), abs=1e-9)
        assert sample.origin_enu_m == pytest.approx(beam_origin_enu_m(p, config), abs=1e-9)
        hit = rc.cast(sample.origin_enu_m, sample.direction_enu, sample.t_s, 100.0)
        assert (hit is None) == (sample.truth_range_m is None)
        if hit is not None:
            assert sample.truth_range_m == pytest.approx(hit.range_m, abs=1e-6)
            assert sample.truth_obstacle_id == hit.obstacle_id


def test_the_array_model_is_the_lasers_scalar_model(pose) -> None:
    """measure_ranges + NoiseDraws on the laser's stream give the laser's own samples."""
    config = LaserConfig(rate_hz=200.0, noise_sigma_m=0.8, dropout_probability=0.15)
    wall = World((Box(10, (0.0, 300.0, 100.0), (400.0, 2.0, 400.0)),), ground=None)
    laser = LaserRangeFinder(config, Raycaster(wall), stream(4, "laser"))
    got = [laser.sample(pose(k / 200.0, heading_rad=0.002 * k)) for k in range(700)]
    true = np.array([math.inf if s.truth_range_m is None else s.truth_range_m for s in got])
    u, z = NoiseDraws(stream(4, "laser")).take(700)
    measured, dropped = measure_ranges(
        true, u, z, max_range_m=360.0, noise_sigma_m=0.8, noise_clip_m=1.0, dropout_probability=0.15
    )
    assert dropped.tolist() == [s.dropped for s in got] and dropped.any()
    assert [None if math.isnan(m) else m for m in measured.tolist()] == [s.range_m for s in got]


def test_draws_do_not_depend_on_how_they_are_taken() -> None:
    a = NoiseDraws(stream(1, "x"))
    b = NoiseDraws(stream(1, "x"))
    whole = a.take(1000)
    parts = [b.take(n) for n in (3, 250, 1, 0, 400, 346)]
    assert np.array_equal(whole[0], np.concatenate([p[0] for p in parts]))
    assert np.array_equal(whole[1], np.concatenate([p[1] for p in parts]))


def test_cut_into_any_steps_the_points_are_the_same(pose) -> None:
    fine = fly(lidar(noise_sigma_m=0.5, dropout_probability=0.1), states(pose, 1.0, 1.0 / 120.0))
    coarse = fly(lidar(noise_sigma_m=0.5, dropout_probability=0.1), states(pose, 1.0, 0.05))
    assert len(fine) == len(coarse) == 2002
    assert [s.dropped for s, _ in fine] == [s.dropped for s, _ in coarse]
    hits = [
        (a.range_m, b.range_m)
        for (a, _), (b, _) in zip(fine, coarse, strict=True)
        if a.range_m is not None and b.range_m is not None
    ]
    assert len(hits) > 500
    # the same noise; the poses between steps differ only by the turn's curvature
    assert max(abs(x - y) for x, y in hits) < 0.3


def test_a_missed_point_is_refused(pose) -> None:
    sensor = lidar()
    sensor.samples_between(pose(0.0), pose(0.01))
    with pytest.raises(ValueError, match="was missed"):
        sensor.samples_between(pose(0.5), pose(0.51))
