"""Benchmark of the beam raycaster (issue 4, section 6), in units of one bare JSBSim step.

Every figure is a per-beam wall time divided by one bare ``fdm.run()`` of the P 200
(``sna.dynamics.jsbsim_fdm.bare_step_seconds``), measured in the same process run:

- ``beam_1000_primitives``: one beam (a Python call of ``Raycaster.cast_range``, as the laser
  model makes it) into 1000 mixed cylinders, boxes and spheres over 3 km x 3 km (1 % of them
  moving) plus the ground plane, from random positions at 20-80 m, pitch -8..+3 deg. Goal <= 1.0.
- ``beam_terrain_1024``: one beam over a 1024 x 1024 heightfield (2 m cells, seeded hills up to
  80 m), from 5-40 m above the surface, pitch -10..+2 deg. Goal <= 2.0.
- ``growth_10_to_1000``: per-beam cost with 1000 primitives over the cost with 10 in the same
  area (denser, not larger). Goal <= 3.
- Extra: the brute-force numpy reference (``BruteForceCaster``, arrays packed once) in the
  same units and as a
  ratio to the fast path, and one full laser sample (``LaserRangeFinder.sample``, beam, noise
  and the sample value) for information.

Each timing is the best of 15 interleaved rounds; the baseline is the best of its own
repeats, measured at the start and again at the end. The last
line printed is one JSON object.

Run: ``.venv/bin/python benchmarks/raycast.py``
"""

from __future__ import annotations

import json
import math
import time

import numpy as np

from sna.dynamics.interface import AircraftState
from sna.dynamics.jsbsim_fdm import bare_step_seconds
from sna.randomness import stream
from sna.sensing.laser import LaserConfig, LaserRangeFinder
from sna.world.raycast import BruteForceCaster, Raycaster
from sna.world.shapes import (
    STATIC,
    Box,
    ConstantVelocity,
    GroundPlane,
    Obstacle,
    Sphere,
    Terrain,
    VerticalCylinder,
    World,
)

EXTENT_M = 3000.0
N_BEAMS = 4000
ROUNDS = 15


def mixed_primitives(n: int, rng: np.random.Generator) -> tuple[Obstacle, ...]:
    """``n`` cylinders, boxes and spheres (in turn) over the square; every 100th one moves."""
    out: list[Obstacle] = []
    for k in range(n):
        x, y = rng.uniform(0.0, EXTENT_M, 2)
        vel = (rng.uniform(-20.0, 20.0), rng.uniform(-20.0, 20.0), 0.0)
        motion = ConstantVelocity(vel) if k % 100 == 99 else STATIC
        kind = k % 3
        if kind == 0:
            r, h = rng.uniform(0.5, 8.0), rng.uniform(10.0, 120.0)
            out.append(VerticalCylinder(k, (x, y), r, h, motion=motion))
        elif kind == 1:
            size = (rng.uniform(5, 40), rng.uniform(5, 40), rng.uniform(5, 60))
            yaw = rng.uniform(-math.pi, math.pi)
            out.append(Box(k, (x, y, 0.5 * size[2]), size, yaw, motion=motion))
        else:
            z, r = rng.uniform(20.0, 100.0), rng.uniform(1.0, 10.0)
            out.append(Sphere(k, (x, y, z), r, motion=motion))
    return tuple(out)


def beams(rng: np.random.Generator, n: int, terrain: Terrain | None = None) -> list[tuple]:
    out = []
    for _ in range(n):
        if terrain is None:
            x, y = rng.uniform(0.0, EXTENT_M, 2)
            z = rng.uniform(20.0, 80.0)
            pitch = math.radians(rng.uniform(-8.0, 3.0))
        else:
            x0, y0, x1, y1 = terrain.xy_bounds_m()
            x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
            z = terrain.height_at(x, y) + rng.uniform(5.0, 40.0)
            pitch = math.radians(rng.uniform(-10.0, 2.0))
        h = rng.uniform(-math.pi, math.pi)
        c = math.cos(pitch)
        out.append((x, y, z, c * math.sin(h), c * math.cos(h), math.sin(pitch)))
    return out


def hit_fraction(rc: Raycaster, bs: list[tuple], t_s: float = 1.0) -> float:
    """Fraction of beams with a return (the first pass also compiles the kernels)."""
    return sum(1 for b in bs if rc.cast_range(*b, t_s, 360.0)[0] < math.inf) / len(bs)


def one_pass_s(rc: Raycaster, bs: list[tuple], t_s: float = 1.0) -> float:
    """Seconds per beam for one pass over ``bs``, through the Python call the laser makes."""
    cast = rc.cast_range
    t0 = time.perf_counter()
    for ox, oy, oz, dx, dy, dz in bs:
        cast(ox, oy, oz, dx, dy, dz, t_s, 360.0)
    return (time.perf_counter() - t0) / len(bs)


def best_interleaved(jobs: dict[str, tuple[Raycaster, list[tuple]]]) -> dict[str, float]:
    """Best per-beam time of each job over ROUNDS rounds that take turns, so a burst of load
    from other processes on the machine does not hit one figure only."""
    best = dict.fromkeys(jobs, math.inf)
    for _ in range(ROUNDS):
        for name, (rc, bs) in jobs.items():
            best[name] = min(best[name], one_pass_s(rc, bs))
    return best


def reference_per_beam_s(world: World, bs: list[tuple]) -> float:
    ref = BruteForceCaster(world)  # arrays packed once, outside the timing
    best = math.inf
    for _ in range(2):
        t0 = time.perf_counter()
        for b in bs:
            ref.cast(b[:3], b[3:], 1.0, 360.0)
        best = min(best, (time.perf_counter() - t0) / len(bs))
    return best


def laser_sample_s(rc: Raycaster) -> float:
    sensor = LaserRangeFinder(LaserConfig(rate_hz=200.0), rc, stream(0, "laser"))
    base = dict.fromkeys(AircraftState._fields, 0.0)
    base.update(east_m=1500.0, north_m=100.0, up_m=50.0, heading_rad=0.1, pitch_rad=-0.02)
    poses = [AircraftState(**{**base, "t_s": k / 200.0}) for k in range(5 * N_BEAMS)]
    t0 = time.perf_counter()
    for p in poses[:N_BEAMS]:
        sensor.sample(p)
    best = math.inf
    for r in range(1, 5):
        t0 = time.perf_counter()
        for p in poses[r * N_BEAMS : (r + 1) * N_BEAMS]:
            sensor.sample(p)
        best = min(best, (time.perf_counter() - t0) / N_BEAMS)
    return best


def main() -> int:
    base_s = bare_step_seconds(n_steps=20000, rate_hz=120.0)
    rng = np.random.default_rng(2026)

    ground = GroundPlane(0.0)
    w1000 = World(mixed_primitives(1000, rng), None, ground)
    w10 = World(mixed_primitives(10, rng), None, ground)
    rc1000 = Raycaster(w1000)
    rc10 = Raycaster(w10)
    bs = beams(rng, N_BEAMS)
    hit1000 = hit_fraction(rc1000, bs)
    hit10 = hit_fraction(rc10, bs)
    ref1000 = reference_per_beam_s(w1000, bs[:200])

    terrain = Terrain.hills(
        (1024, 1024), 2.0, np.random.default_rng(7), n_hills=60, max_height_m=80.0
    )
    wt = World((), terrain, None)
    rct = Raycaster(wt)
    bt = beams(rng, N_BEAMS, terrain)
    hitter = hit_fraction(rct, bt)
    reft = reference_per_beam_s(wt, bt[:3])

    best = best_interleaved({"p1000": (rc1000, bs), "p10": (rc10, bs), "terrain": (rct, bt)})
    t1000, t10, tter = best["p1000"], best["p10"], best["terrain"]
    sample_s = laser_sample_s(rc1000)
    # the baseline once more at the end: the best of both, like every other figure
    base_s = min(base_s, bare_step_seconds(n_steps=20000, rate_hz=120.0))

    fig1 = t1000 / base_s
    fig2 = tter / base_s
    fig3 = t1000 / t10
    meets = fig1 <= 1.0 and fig2 <= 2.0 and fig3 <= 3.0
    print(f"baseline bare fdm.run(): {base_s * 1e6:.2f} us")
    print(
        f"1000 primitives: {t1000 * 1e6:.2f} us/beam = {fig1:.3f} x baseline (goal <= 1.0), "
        f"{hit1000:.0%} of beams return"
    )
    print(
        f"10 primitives:   {t10 * 1e6:.2f} us/beam, {hit10:.0%} return; growth {fig3:.2f} x "
        "(goal <= 3)"
    )
    print(
        f"1024^2 terrain:  {tter * 1e6:.2f} us/beam = {fig2:.3f} x baseline (goal <= 2.0), "
        f"{hitter:.0%} return"
    )
    print(
        f"numpy reference: {ref1000 * 1e6:.0f} us/beam (1000 primitives) = "
        f"{ref1000 / base_s:.0f} x baseline, {ref1000 / t1000:.0f} x the fast path; "
        f"{reft * 1e3:.0f} ms/beam (terrain) = {reft / tter:.0f} x the fast path"
    )
    print(
        f"one laser sample (1000 primitives, 200 Hz config): {sample_s * 1e6:.2f} us = "
        f"{sample_s / base_s:.2f} x baseline"
    )
    result = {
        "benchmark": "raycast",
        "value": round(fig1, 4),
        "unit": "x bare fdm.run() per beam (1000 mixed primitives)",
        "goal": 1.0,
        "meets": meets,
        "baseline_fdm_run_us": round(base_s * 1e6, 3),
        "beam_1000_primitives_ratio": round(fig1, 4),
        "beam_1000_primitives_goal": 1.0,
        "beam_terrain_1024_ratio": round(fig2, 4),
        "beam_terrain_1024_goal": 2.0,
        "growth_10_to_1000": round(fig3, 3),
        "growth_goal": 3.0,
        "numpy_reference_1000_primitives_ratio": round(ref1000 / base_s, 1),
        "numpy_reference_over_fast_primitives": round(ref1000 / t1000, 1),
        "numpy_reference_terrain_ratio": round(reft / base_s, 1),
        "numpy_reference_over_fast_terrain": round(reft / tter, 1),
        "laser_sample_ratio": round(sample_s / base_s, 3),
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
