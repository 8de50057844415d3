"""Benchmark: one replan on 1000 x 1000 cells against one full scipy EDT of that grid (goal <= 2).

World: a 1 km square at 1 m cells with 50 trees of radius 5 m (seeded). The map is maintained by
:class:`IncrementalEDT` with a saturation of 40 cells (40 m); one replan is what the avoidance
does when the map changes: take the maintained distances (``distance_cells()``), derive the
inflated obstacles (clearance 20 m) and the danger, run A* (danger weight 1) from the current
position to the goal and prune the path by line of sight (:func:`plan_path`). Timed over several
start/goal pairs that cross the forest; baseline: ``scipy.ndimage.distance_transform_edt`` of the
same grid, timed in interleaved rounds with the replan (best of 5 each) in the same run.

Last line: one JSON object; ``value`` is the WORST replan time over the pairs divided by the
baseline (the median ratio is reported too).
Run: ``.venv/bin/python benchmarks/replan.py [--seed N]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import scipy.ndimage

from sna.avoidance.grid_search import GridSearchParams, compile_kernels, plan_path
from sna.mapping.incremental import IncrementalEDT
from sna.mapping.occupancy import GridSpec
from sna.randomness import stream

SHAPE = (1000, 1000)
GOAL = 2.0


def forest(seed: int) -> np.ndarray:
    rng = stream(seed, "benchmark.replan.forest")
    yy, xx = np.mgrid[0 : SHAPE[0], 0 : SHAPE[1]]
    occ = np.zeros(SHAPE, dtype=bool)
    for cx, cy in rng.uniform(80.0, 920.0, (50, 2)):
        occ |= (xx + 0.5 - cx) ** 2 + (yy + 0.5 - cy) ** 2 <= 5.0**2
    return occ


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    compile_kernels()  # numba, not cached on disk: compile before timing
    occ = forest(args.seed)
    spec = GridSpec((0.0, 0.0), 1.0, SHAPE)
    params = GridSearchParams(clearance_m=20.0, saturation_m=40.0, danger_weight=1.0)
    edt = IncrementalEDT(SHAPE, 40, occ)
    pairs = [
        ((10.0, 10.0), (990.0, 990.0)),
        ((10.0, 500.0), (990.0, 500.0)),
        ((500.0, 10.0), (500.0, 990.0)),
        ((10.0, 990.0), (990.0, 10.0)),
        ((200.0, 30.0), (800.0, 970.0)),
    ]
    ratios = []
    fulls = []
    for start, goal in pairs:
        # Interleaved rounds, best of each: other jobs on a shared machine slow both alike.
        best_full = best_plan = np.inf
        for _ in range(5):
            t0 = time.perf_counter()
            scipy.ndimage.distance_transform_edt(~occ)
            best_full = min(best_full, time.perf_counter() - t0)
            t0 = time.perf_counter()
            path = plan_path(edt.distance_cells(), spec, np.array(start), np.array(goal), params)
            best_plan = min(best_plan, time.perf_counter() - t0)
        ratios.append(best_plan / best_full)
        fulls.append(best_full)
        print(
            f"replan {start} -> {goal}: {best_plan * 1e3:6.1f} ms against a full EDT of "
            f"{best_full * 1e3:5.1f} ms = {best_plan / best_full:5.2f} x; {path.status.value}, "
            f"{path.expanded} nodes expanded, {path.length_m:.0f} m, "
            f"{path.waypoints_enu_m.shape[0]} waypoints"
        )
    full_s = float(np.median(fulls))
    worst = max(ratios)
    print(
        json.dumps(
            {
                "benchmark": "replan",
                "value": round(worst, 3),
                "unit": "replan time / full scipy EDT time (worst of 5 start/goal pairs)",
                "goal": GOAL,
                "meets": bool(worst <= GOAL),
                "median_ratio": round(float(np.median(ratios)), 3),
                "full_scipy_edt_ms": round(full_s * 1e3, 1),
            }
        )
    )


if __name__ == "__main__":
    main()
