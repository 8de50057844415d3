"""The laser's batched path (one kernel call per dynamics step, :mod:`sna.sensing.laser_batch`)
against its per-sample path (:func:`interpolate_pose` + :meth:`LaserRangeFinder.sample`): the
same samples and poses, bit for bit, over random flights, sensors, worlds and seeds."""

from __future__ import annotations

import math
from itertools import pairwise

import numpy as np
import pytest

from sna.dynamics.interface import AircraftState
from sna.randomness import stream
from sna.sensing.base import SampleBatch
from sna.sensing.faults import FaultSpec, FaultySensor
from sna.sensing.laser import LaserConfig, LaserRangeFinder, LaserSample, LaserSensor
from sna.sensing.laser_batch import ieee_remainder
from sna.world.raycast import PackedWorld, Raycaster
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

N_FIELDS = len(AircraftState._fields)
ROLL, HEADING = AircraftState._fields.index("roll_rad"), AircraftState._fields.index("heading_rad")


def exact(value: object) -> str:
    """A text that tells every bit of the floats in ``value`` apart (repr round-trips a float
    and writes -0.0), with its types: equal texts mean equal numbers and types."""
    if isinstance(value, LaserSample):
        value = (
            value.t_s,
            value.origin_enu_m,
            value.direction_enu,
            value.range_m,
            value.truth_range_m,
            value.truth_obstacle_id,
            value.dropped,
        )
    if isinstance(value, tuple | list):
        return "(" + ",".join(exact(v) for v in value) + ")"
    return f"{type(value).__name__}:{value!r}"


# --------------------------------------------------------------------------------- the worlds


def forest(seed: int) -> World:
    """Trees, boxes and spheres within the beam's reach of the origin, two of them moving."""
    rng = np.random.default_rng(seed)
    obs: list = []
    for k in range(60):
        e, n = rng.uniform(-350.0, 350.0, 2)
        obs.append(VerticalCylinder(k + 1, (float(e), float(n)), float(rng.uniform(1, 8)), 150.0))
    for k in range(10):
        c = (*rng.uniform(-300.0, 300.0, 2), float(rng.uniform(20, 120)))
        size = tuple(float(x) for x in rng.uniform(2.0, 40.0, 3))
        obs.append(Box(100 + k, tuple(float(x) for x in c), size, float(rng.uniform(-3, 3))))
    obs.append(Sphere(200, (0.0, 150.0, 80.0), 6.0, motion=ConstantVelocity((3.0, -4.0, 0.5))))
    track = WaypointTrack((0.0, 5.0, 20.0), ((0.0, 0.0, 0.0), (40.0, 0.0, 10.0), (0.0, 80.0, 0.0)))
    obs.append(Sphere(201, (-100.0, 0.0, 70.0), 10.0, motion=track))
    return World(tuple(obs), ground=GroundPlane(0.0))


def hills(seed: int) -> World:
    """A bilinear heightfield under the flight (no ground plane)."""
    rng = np.random.default_rng(seed)
    heights = rng.uniform(0.0, 60.0, (41, 41))
    return World((), Terrain(heights, 25.0, (-500.0, -500.0)), ground=None)


WORLDS = {"forest": forest, "hills": hills}


# -------------------------------------------------------------------------------- the flights


def random_flight(seed: int, n_steps: int, dts: tuple[float, ...]) -> list[AircraftState]:
    """States of a random flight near the origin: every field random, attitude anywhere
    (roll and heading crossing +-pi often), steps of the given lengths (zero-length ones too)."""
    rng = np.random.default_rng(seed)
    t = -float(rng.uniform(0.0, 0.01))  # before the first sample (t_first_s >= 0)
    pos = rng.uniform(-50.0, 50.0, 3) + np.array([0.0, 0.0, 80.0])
    states = []
    for _ in range(n_steps):
        fields = rng.normal(0.0, 5.0, N_FIELDS)
        fields[0] = t
        fields[1:4] = pos
        fields[7] = rng.choice([rng.normal(0.0, 0.4), rng.uniform(-math.pi, math.pi)])
        fields[8] = rng.normal(0.0, 0.3)
        fields[9] = rng.choice([math.pi - abs(rng.normal(0, 0.05)), rng.uniform(-math.pi, 3)])
        if rng.random() < 0.05:
            fields[7], fields[9] = math.pi, -math.pi  # the wrap's edges exactly
        states.append(AircraftState(*fields.tolist()))
        t += float(rng.choice(dts))
        pos = pos + rng.normal(0.0, 3.0, 3)
    return states


def config(seed: int) -> LaserConfig:
    """A random but valid laser: rate, range, noise, dropouts, cone, mount and boresight."""
    rng = np.random.default_rng(seed)
    cone = rng.random() < 0.5
    return LaserConfig(
        rate_hz=float(rng.choice([10.0, 37.0, 120.0, 200.0])),
        max_range_m=float(rng.uniform(50.0, 360.0)),
        noise_sigma_m=float(rng.choice([0.0, 0.5, rng.uniform(0, 3)])),
        noise_clip_m=float(rng.choice([0.0, 1.0, rng.uniform(0, 3)])),
        dropout_probability=float(rng.choice([0.0, 0.3, 1.0])),
        divergence_rad=float(rng.uniform(1e-4, 0.05)) if cone else 0.0,
        n_rim_rays=int(rng.integers(3, 9)),
        mount_offset_body_m=(0.0, 0.0, 0.0) if rng.random() < 0.5 else (0.3, -0.1, 0.05),
        boresight_azimuth_rad=float(rng.normal(0.0, 0.3)),
        boresight_elevation_rad=float(rng.normal(-0.1, 0.3)),
        t_first_s=float(rng.choice([0.0, 0.0031])),
    )


def twins(cfg: LaserConfig, world: World, seed: int) -> tuple[LaserRangeFinder, LaserRangeFinder]:
    """Two finders of the same sensor and noise stream: one for each path."""
    rc = Raycaster(world)
    return (
        LaserRangeFinder(cfg, rc, stream(seed, "laser")),
        LaserRangeFinder(cfg, rc, stream(seed, "laser")),
    )


def per_sample(finder: LaserRangeFinder, a: AircraftState, b: AircraftState) -> tuple[list, list]:
    pairs = finder.samples_with_poses_between(a, b)
    return [s for s, _ in pairs], [p for _, p in pairs]


# ------------------------------------------------------------------------------------- tests


def test_ieee_remainder_is_math_remainder_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    pi = math.pi
    edges = [0.0, -0.0, pi, -pi, 2 * pi, -2 * pi, 3 * pi, -3 * pi, 5 * pi, 1e-300, -1e-300]
    edges += [math.nextafter(x, d) for x in (pi, -pi, 3 * pi) for d in (0.0, 10.0, -10.0)]
    xs = [*edges, *rng.uniform(-7.0, 7.0, 20000).tolist(), *rng.uniform(-1e3, 1e3, 2000).tolist()]
    for y in (2.0 * pi, 1.0, 0.7):
        got = [exact(ieee_remainder(x, y)) for x in xs]
        assert got == [exact(math.remainder(x, y)) for x in xs]


@pytest.mark.parametrize("world_name", sorted(WORLDS))
@pytest.mark.parametrize("seed", range(6))
def test_batched_path_is_the_per_sample_path_bit_for_bit(world_name: str, seed: int) -> None:
    cfg = config(seed)
    fast, slow = twins(cfg, WORLDS[world_name](seed), seed)
    states = random_flight(seed, 400, (1 / 120, 1 / 60, 1 / 200, 0.0, 0.013, 0.3))
    n_samples = n_returns = 0
    for a, b in pairwise(states):
        samples, poses = fast.samples_in_step(a, b)
        ref_samples, ref_poses = per_sample(slow, a, b)
        assert exact(samples) == exact(ref_samples)
        assert exact(poses) == exact(ref_poses)
        assert all(type(p) is AircraftState for p in poses)
        n_samples += len(samples)
        n_returns += sum(s.truth_range_m is not None for s in samples)
    assert fast.next_sample_time_s == slow.next_sample_time_s
    assert n_samples > 100 and n_returns > 10  # the family exercised hits and misses


@pytest.mark.parametrize("seed", range(3))
def test_long_steps_cross_the_row_buffer_and_the_draw_blocks(seed: int) -> None:
    # 0.5 s steps at 200 Hz: 100 samples a step, several kernel calls and draw blocks per step
    cfg = LaserConfig(rate_hz=200.0, dropout_probability=0.2, divergence_rad=5e-4)
    fast, slow = twins(cfg, forest(seed), seed)
    states = random_flight(seed, 40, (0.5, 0.37, 1 / 120))
    for a, b in pairwise(states):
        got = fast.samples_in_step(a, b)
        assert exact(got) == exact(per_sample(slow, a, b))


def test_mixing_the_two_paths_on_one_finder_keeps_the_stream(pose) -> None:
    cfg = LaserConfig(rate_hz=200.0, noise_sigma_m=0.7)
    mixed, slow = twins(cfg, forest(3), 3)
    states = random_flight(3, 300, (1 / 120,))
    for k, (a, b) in enumerate(pairwise(states)):
        got = mixed.samples_in_step(a, b) if k % 3 else per_sample(mixed, a, b)
        assert exact(got) == exact(per_sample(slow, a, b))


def test_states_with_int_or_numpy_fields_give_the_same_numbers(pose) -> None:
    cfg = LaserConfig(rate_hz=200.0)
    fast, slow = twins(cfg, forest(1), 1)
    a = pose(0.0, heading_rad=3, north_m=np.float64(2.5), battery_soc=1)
    b = pose(0.02, heading_rad=-3, roll_rad=np.float64(0.1), battery_soc=1)
    samples, poses = fast.samples_in_step(a, b)
    ref_samples, ref_poses = per_sample(slow, a, b)
    assert len(samples) == 5
    assert samples == ref_samples and poses == ref_poses  # equal values (floats for ints)


def test_a_missed_sample_is_refused_as_before(pose) -> None:
    fast, slow = twins(LaserConfig(rate_hz=100.0), forest(0), 0)
    for finder in (fast, slow):
        with pytest.raises(ValueError, match="was missed"):
            finder.samples_with_poses_between(pose(0.5), pose(0.51))
    with pytest.raises(ValueError, match=r"laser sample due at t = 0\.0 s was missed"):
        fast.samples_in_step(pose(0.5), pose(0.51))
    assert fast.samples_in_step(pose(-0.5), pose(-0.4)) == ([], [])  # nothing due yet


class PerSampleLaser:
    """The laser sensor as it was before the batched path: one sample at a time."""

    kind = "laser"

    def __init__(self, sensor: LaserSensor) -> None:
        self.id, self.finder, self.mount = sensor.id, sensor.finder, sensor.mount

    def samples_between(self, before: AircraftState, after: AircraftState) -> SampleBatch:
        return SampleBatch(self.id, *per_sample(self.finder, before, after))


@pytest.mark.parametrize("seed", range(3))
def test_the_sensor_and_its_faults_hand_on_the_same_batches(seed: int) -> None:
    cfg = config(seed + 10)
    world = forest(seed)
    faults = (
        FaultSpec(kind="bias", start_s=0.5, duration_s=0.5, bias_m=7.0),
        FaultSpec(kind="noise", start_s=1.2, duration_s=0.6, noise_sigma_m=2.0),
        FaultSpec(kind="stuck", start_s=2.0, duration_s=0.4),
        FaultSpec(kind="latency", start_s=2.6, duration_s=0.3, delay_s=0.05),
        FaultSpec(kind="off", start_s=3.2, duration_s=0.2),
        FaultSpec(kind="bias", rate_per_min=20.0, duration_s=0.3, bias_m=-3.0),
    )
    fast, slow = twins(cfg, world, seed)
    sensors = [LaserSensor("laser", fast), PerSampleLaser(LaserSensor("laser", slow))]
    fast, slow = twins(cfg, world, seed)
    inner = [LaserSensor("laser", fast), PerSampleLaser(LaserSensor("laser", slow))]
    faulty = [FaultySensor(s, faults, seed) for s in inner]
    states = random_flight(seed, 500, (1 / 120,))
    for a, b in pairwise(states):
        for pair in (sensors, faulty):
            got, ref = (s.samples_between(a, b) for s in pair)
            assert got.sensor_id == ref.sensor_id
            assert exact(list(got.samples)) == exact(list(ref.samples))
            assert exact(list(got.poses)) == exact(list(ref.poses))


def test_a_ray_caster_with_writable_arrays_gets_its_own_compiled_entry() -> None:
    # the compiled entry is chosen by the argument types: writable world arrays are another type
    world = forest(4)
    packed = Raycaster(world).packed
    writable = PackedWorld(packed.floats.copy(), packed.ints.copy())
    cfg = LaserConfig(rate_hz=200.0, divergence_rad=5e-4)
    fast = LaserRangeFinder(cfg, Raycaster(world, packed=writable), stream(4, "laser"))
    slow = LaserRangeFinder(cfg, Raycaster(world), stream(4, "laser"))
    for a, b in pairwise(random_flight(4, 200, (1 / 120,))):
        assert exact(fast.samples_in_step(a, b)) == exact(per_sample(slow, a, b))


def test_compile_kernels_compiles_the_signature_a_laser_uses() -> None:
    from sna.sensing import laser_batch

    laser_batch.compile_kernels()
    before = set(laser_batch.step_kernel.signatures)
    assert before  # the warm-up left the kernel compiled
    LaserRangeFinder(LaserConfig(rate_hz=200.0), Raycaster(forest(0)), stream(0, "laser"))
    assert set(laser_batch.step_kernel.signatures) == before  # a real laser needs no other
