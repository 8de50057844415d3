"""Benchmark: "how fast during flight" (the paper's outlook): the map update per laser sample
in a forest flight at 200 Hz, as a fraction of the sensor period (5 ms).

Flight: the kinematic twin at 120 Hz flown by the path follower, the RS 400 model at 200 Hz
(real raycaster, seeded noise), strategy ``distance_transform`` (occupancy grid + exact
incremental EDT + replanning), all components used directly as the loop wires them. World: a
1 km square with 50 trees (radius 3-6 m, seeded) plus three on the original path, which runs
east through the middle. Map: 1 m cells over 1.2 km x 1.2 km (1.44 M cells), EDT saturated at
the largest planning clearance (~43 m). The cost of one map update is the wall time of
``OccupancyGrid.integrate`` + ``IncrementalEDT.update`` for one perceived sample, as the strategy
records it (``update_cost_s``; the kernels are compiled before the flight).

Last line: one JSON object; ``value`` is the WORST update over the flight as a fraction of the
5 ms period (goal <= 1: every update fits in one sensor period); the mean fraction, the 99.9th
percentile, the number of samples and of map-changing samples, and the replan costs come along.
Run: ``.venv/bin/python benchmarks/map_update_in_flight.py [--seed N]``.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from sna.avoidance.grid_search import compile_kernels as compile_search
from sna.avoidance.map_strategy import DistanceTransformStrategy
from sna.dynamics.kinematic import KinematicAircraft, KinematicCommand, KinematicParams
from sna.guidance.path_follower import PathFollower
from sna.mapping.incremental import compile_kernels as compile_edt
from sna.mapping.occupancy import GridSpec
from sna.mapping.occupancy import compile_kernels as compile_occupancy
from sna.paths.bezier import BezierPath
from sna.randomness import stream
from sna.sensing.laser import LaserConfig, LaserRangeFinder, interpolate_pose
from sna.world.raycast import Raycaster
from sna.world.raycast import compile_kernels as compile_raycast
from sna.world.shapes import VerticalCylinder, World

RATE_HZ = 200.0
PERIOD_S = 1.0 / RATE_HZ
GOAL = 1.0


def forest(seed: int, original: BezierPath) -> World:
    rng = stream(seed, "benchmark.map_update_in_flight.forest")
    trees: list[VerticalCylinder] = []
    while len(trees) < 50:
        x, y = rng.uniform(100.0, 900.0, 2)
        if all(math.dist((x, y), t.centre_en_m) > 40.0 for t in trees):
            trees.append(
                VerticalCylinder(
                    len(trees) + 1, (float(x), float(y)), float(rng.uniform(3, 6)), 120.0
                )
            )
    for k, x in enumerate((300.0, 520.0, 760.0)):
        cp = original.closest_point((x, 500.0))
        y = cp.north_m + float(rng.uniform(-3.0, 3.0))
        trees = [t for t in trees if math.dist(t.centre_en_m, (x, y)) > 40.0]
        trees.append(VerticalCylinder(100 + k, (x, y), 5.0, 120.0))
    return World(obstacles=tuple(trees))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=3)
    args = parser.parse_args()
    for compile_kernels in (compile_occupancy, compile_edt, compile_search, compile_raycast):
        compile_kernels()
    original = BezierPath.from_points([(0.0, 500.0), (500.0, 480.0), (1000.0, 500.0)])
    world = forest(args.seed, original)
    spec = GridSpec.from_area(-100.0, -100.0, 1100.0, 1100.0, 1.0)
    strategy = DistanceTransformStrategy(original, spec)
    aircraft = KinematicAircraft(
        KinematicParams(),
        east_m=0.0,
        north_m=500.0,
        alt_msl_m=50.0,
        heading_rad=float(original.heading(0.0)),
        airspeed_mps=20.0,
    )
    follower = PathFollower(original, alt_cmd_msl_m=50.0, airspeed_cmd_mps=20.0)
    laser = LaserRangeFinder(
        LaserConfig(rate_hz=RATE_HZ), Raycaster(world), stream(args.seed, "laser")
    )
    state = aircraft.state()
    min_sep = math.inf
    for _ in range(round(80.0 / aircraft.dt_s)):
        command = follower.step(state, aircraft.dt_s)
        before = state
        state = aircraft.step(KinematicCommand(command.bank_cmd_rad, 20.0, 50.0))
        for sample in laser.samples_between(before, state):
            strategy.on_sample(sample.perceived, interpolate_pose(before, state, sample.t_s))
        decision = strategy.update(state)
        if decision.path is not None:
            follower.swap(decision.path)
        for tree in world.obstacles:
            cx, cy = tree.centre_en_m
            min_sep = min(
                min_sep, math.hypot(state.east_m - cx, state.north_m - cy) - tree.radius_m
            )
        if math.dist((state.east_m, state.north_m), original.end_m) <= 15.0:
            break
    cost = np.array(strategy.update_cost_s)
    frac = cost / PERIOD_S
    worst = float(frac.max())
    replan_ms = [round(1e3 * c, 1) for c in strategy.replan_cost_s]
    print(
        json.dumps(
            {
                "benchmark": "map_update_in_flight",
                "value": round(worst, 4),
                "unit": "worst map update / sensor period (5 ms at 200 Hz)",
                "goal": GOAL,
                "meets": worst <= GOAL,
                "mean_fraction": round(float(frac.mean()), 5),
                "p999_fraction": round(float(np.quantile(frac, 0.999)), 4),
                "mean_update_us": round(1e6 * float(cost.mean()), 2),
                "worst_update_us": round(1e6 * float(cost.max()), 1),
                "samples": int(cost.shape[0]),
                "map_changing_samples": strategy.map_updates,
                "grid_cells": spec.shape[0] * spec.shape[1],
                "replans": strategy.replans,
                "replan_failures": strategy.replan_failures,
                "replan_ms": replan_ms,
                "min_separation_m": round(min_sep, 2),
                "seed": args.seed,
            }
        )
    )


if __name__ == "__main__":
    main()
