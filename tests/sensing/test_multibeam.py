"""The multibeam fan: N laser range finders, round-robin, one named stream per beam."""

from __future__ import annotations

import itertools
import math
from types import SimpleNamespace

import pytest

from sna.randomness import stream
from sna.sensing.laser import LaserRangeFinder, beam_direction_enu
from sna.sensing.multibeam import MultibeamSensor, MultibeamSpec, beam_stream_name
from sna.world.raycast import Raycaster
from sna.world.shapes import Box, GroundPlane, World

WALL = World((Box(10, (0.0, 300.0, 100.0), (600.0, 2.0, 400.0)),), ground=GroundPlane(0.0))


def fan(seed: int = 2, **fields) -> tuple[MultibeamSensor, MultibeamSpec]:
    spec = MultibeamSpec(**fields)
    context = SimpleNamespace(seed=seed, raycaster=lambda: Raycaster(WALL))
    return MultibeamSensor.from_spec(spec, context), spec


def steps(pose, t_end_s: float, dt_s: float, **fields):
    """Poses every ``dt_s`` along a turning flight north (heading and roll change)."""
    n = round(t_end_s / dt_s)
    return [
        pose(k * dt_s, north_m=15.0 * k * dt_s, heading_rad=0.02 * k * dt_s, roll_rad=0.1, **fields)
        for k in range(n + 1)
    ]


def samples(sensor, states):
    out = []
    for before, after in itertools.pairwise(states):
        batch = sensor.samples_between(before, after)
        out += list(zip(batch.samples, batch.poses, strict=True))
    return out


@pytest.mark.parametrize(
    ("azimuths", "elevations", "rate"),
    [
        ((-20.0, 0.0, 20.0), (0.0, 0.0, 0.0), 10.0),
        ((-30.0, -10.0, 10.0, 30.0, 5.0), (0, 2, -2, 0, 10), 50.0),
    ],
)
def test_beams_fire_round_robin_each_along_its_boresight(pose, azimuths, elevations, rate) -> None:
    sensor, spec = fan(
        azimuths_deg=azimuths, elevations_deg=tuple(map(float, elevations)), rate_hz=rate
    )
    states = steps(pose, 2.0, 1.0 / 120.0)
    got = samples(sensor, states)
    n = len(azimuths)
    assert len(got) == n * round(2.0 * rate) + 1  # and the first of the next round at t = 2 s
    configs = spec.beam_configs()
    for j, (sample, p) in enumerate(got):
        assert sample.t_s == pytest.approx(j / (n * rate), abs=1e-9)
        assert p.t_s == pytest.approx(sample.t_s, abs=1e-12)
        expected = beam_direction_enu(p, configs[j % n])
        assert sample.direction_enu == pytest.approx(expected, abs=1e-12)


def test_each_beam_is_the_laser_model_with_its_own_named_stream(pose) -> None:
    """Reuse, not a copy: beam k's samples are those of a lone LaserRangeFinder with beam k's
    configuration and the stream ``sensor.<id>.<k>`` (noise and dropouts included)."""
    sensor, spec = fan(
        seed=9,
        azimuths_deg=(-15.0, 0.0, 15.0),
        elevations_deg=(0.0, 0.0, 0.0),
        rate_hz=40.0,
        dropout_probability=0.2,
    )
    states = steps(pose, 3.0, 1.0 / 120.0)
    got = [s for s, _ in samples(sensor, states)]
    for k, config in enumerate(spec.beam_configs()):
        lone = LaserRangeFinder(
            config, Raycaster(WALL), stream(9, beam_stream_name("multibeam", k))
        )
        mine = got[k::3]
        theirs = []
        for before, after in itertools.pairwise(states):
            theirs += lone.samples_between(before, after)
        assert mine == theirs
        assert sum(s.range_m is not None for s in mine) > 50 and any(s.dropped for s in mine)


def test_cut_into_any_steps_the_samples_are_the_same(pose) -> None:
    coarse, _ = fan(rate_hz=30.0)
    fine, _ = fan(rate_hz=30.0)
    a = [s for s, _ in samples(coarse, steps(pose, 3.0, 0.05))]
    b = [s for s, _ in samples(fine, steps(pose, 3.0, 1.0 / 120.0))]
    assert [s.t_s for s in a] == pytest.approx([s.t_s for s in b], abs=1e-9)
    assert [s.range_m is None for s in a] == [s.range_m is None for s in b]
    ra = [s.range_m for s in a if s.range_m is not None]
    rb = [s.range_m for s in b if s.range_m is not None]
    # the same noise draws; the interpolated poses differ only by the turn's curvature
    assert ra == pytest.approx(rb, abs=0.05)


def test_power_and_sample_rate_of_the_whole_fan() -> None:
    sensor, _ = fan(
        azimuths_deg=(-10.0, 10.0), elevations_deg=(0.0, 0.0), rate_hz=25.0, power_w=2.0
    )
    assert sensor.power_w == 4.0
    assert sensor.samples_per_s == 50.0
    assert len(sensor.mounts) == 2 and sensor.mount.azimuth_rad == pytest.approx(math.radians(10.0))
