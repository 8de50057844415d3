"""Benchmark: the exact incremental EDT against a full scipy recompute, in the same run.

Grid 1000 x 1000 cells, 1 % of them (10 000) occupied at random (seeded), saturation 32 cells.
Baseline: one full ``scipy.ndimage.distance_transform_edt`` of the grid (median of several; the
incremental map's own full path adds squaring and truncation on top, so this baseline is the
stricter one). Cases (median time per update over many random draws, each update undone
untimed afterwards):

* insert 1, 10, 100 random free cells       goals >= 200x, >= 50x, >= 10x
* remove 1 and 10 random occupied cells       goal >= 20x (for <= 10)

Every case is checked for exactness against a full recompute once at its end. Also measured: the
map-update cost per laser sample (``OccupancyGrid.integrate_beam`` + ``IncrementalEDT.update``)
for a 200 Hz laser on an aircraft flying through a forest of 50 trees (radius 5 m) on a 1 km
square at 1 m cells, as a fraction of the 5 ms sensor period.

Last line: one JSON object; ``value`` is the worst ratio relative to its goal (>= 1 meets).
Run: ``.venv/bin/python benchmarks/edt_incremental.py [--seed N] [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np
import scipy.ndimage

from sna.mapping import incremental, occupancy
from sna.mapping.incremental import IncrementalEDT, truncated_squared_edt
from sna.mapping.occupancy import GridSpec, OccupancyGrid, OccupancyParams
from sna.randomness import stream

SHAPE = (1000, 1000)
D_MAX = 32
GOALS = {
    "insert_1": 200.0,
    "insert_10": 50.0,
    "insert_100": 10.0,
    "remove_1": 20.0,
    "remove_10": 20.0,
}


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def update_cases(seed: int, quick: bool) -> dict[str, dict[str, float | bool | int]]:
    rng = stream(seed, "benchmark.edt_incremental")
    n = SHAPE[0] * SHAPE[1]
    occ = np.zeros(n, dtype=bool)
    occ[rng.choice(n, n // 100, replace=False)] = True
    occ = occ.reshape(SHAPE)
    edt = IncrementalEDT(SHAPE, D_MAX, occ)
    full_s = median_time(lambda: scipy.ndimage.distance_transform_edt(~edt.occupied), 7)
    full_trunc_s = median_time(lambda: truncated_squared_edt(edt.occupied, D_MAX), 3)
    print(
        f"full scipy EDT 1000x1000, 1 % occupied: {full_s * 1e3:.1f} ms (median of 7); "
        f"with squaring and truncation: {full_trunc_s * 1e3:.1f} ms"
    )
    results: dict[str, dict[str, float | bool | int]] = {}
    reps = {1: 200, 10: 60, 100: 20} if not quick else {1: 30, 10: 10, 100: 5}
    for kind in ("insert", "remove"):
        for k in (1, 10, 100) if kind == "insert" else (1, 10):
            times = []
            methods: dict[str, int] = {}
            for _ in range(reps[k]):
                if kind == "insert":
                    free = np.flatnonzero(~edt.occupied.ravel())
                    cells = np.stack(np.divmod(rng.choice(free, k, replace=False), SHAPE[1]), 1)
                    t0 = time.perf_counter()
                    stats = edt.insert(cells)
                    times.append(time.perf_counter() - t0)
                    edt.remove(cells)
                else:
                    taken = np.flatnonzero(edt.occupied.ravel())
                    cells = np.stack(np.divmod(rng.choice(taken, k, replace=False), SHAPE[1]), 1)
                    t0 = time.perf_counter()
                    stats = edt.remove(cells)
                    times.append(time.perf_counter() - t0)
                    edt.insert(cells)
                methods[stats.method.value] = methods.get(stats.method.value, 0) + 1
            exact = bool(np.array_equal(edt.sq_cells, truncated_squared_edt(edt.occupied, D_MAX)))
            med = float(np.median(times))
            name = f"{kind}_{k}"
            ratio = full_s / med
            results[name] = {
                "ratio": round(ratio, 1),
                "goal": GOALS[name],
                "meets": bool(ratio >= GOALS[name] and exact),
                "median_ms": round(med * 1e3, 4),
                "max_ms": round(max(times) * 1e3, 4),
                "exact": exact,
            }
            print(
                f"{name:>10}: median {med * 1e3:8.4f} ms, max {max(times) * 1e3:8.3f} ms, "
                f"{ratio:8.1f}x faster than full (goal {GOALS[name]:.0f}x), exact={exact}, "
                f"paths {methods}"
            )
    results["_full_ms"] = {"scipy_edt": round(full_s * 1e3, 2)}
    return results


def forest_samples(seed: int, quick: bool) -> dict[str, float | int]:
    """Per-sample map-update cost in a 200 Hz forest flight (synthetic kinematic flight)."""
    rng = stream(seed, "benchmark.edt_incremental.forest")
    spec = GridSpec((0.0, 0.0), 1.0, SHAPE)
    # clear_on_no_return: the costlier setting (every sample walks up to 360 cells)
    grid = OccupancyGrid(spec, OccupancyParams(max_range_m=360.0, clear_on_no_return=True))
    edt = IncrementalEDT(SHAPE, D_MAX)
    trees = rng.uniform(50.0, 950.0, (50, 2))
    radius_m = 5.0
    rate_hz = 200.0
    dt_s = 1.0 / rate_hz
    speed_mps = 20.0
    duration_s = 45.0 if not quick else 8.0
    pos = np.array([20.0, 500.0, 50.0])
    heading_rad = math.pi / 2.0  # east (clockwise from north)
    costs = []
    cpu = []  # this thread's CPU time: the cost without the waits of a shared machine
    hits = 0
    for i in range(int(duration_s * rate_hz)):
        t_s = i * dt_s
        # a gentle scan weave of +-10 deg at 0.2 Hz
        h = heading_rad + math.radians(10.0) * math.sin(2.0 * math.pi * 0.2 * t_s)
        d = np.array([math.sin(h), math.cos(h), 0.0])
        rel = trees - pos[:2]
        along = rel @ d[:2]
        perp2 = (rel * rel).sum(axis=1) - along**2
        ok = (along > 0.0) & (perp2 <= radius_m**2)
        rng_m = None
        if ok.any():
            r = along[ok] - np.sqrt(radius_m**2 - perp2[ok])
            r = r[r >= 0.0]  # (the straight synthetic flight may pass through a trunk)
            if r.size and r.min() <= 360.0:
                rng_m = float(r.min())
        t0 = time.perf_counter()
        c0 = time.thread_time()
        changes = grid.integrate_beam(pos, d, rng_m)
        if not changes.empty:
            edt.update(insert=changes.occupied, remove=changes.freed)
        cpu.append(time.thread_time() - c0)
        costs.append(time.perf_counter() - t0)
        hits += rng_m is not None
        pos = pos + speed_mps * dt_s * np.array([math.sin(heading_rad), math.cos(heading_rad), 0])
    exact = bool(np.array_equal(edt.sq_cells, truncated_squared_edt(grid.occupied, D_MAX)))
    c = np.array(costs)
    k = np.array(cpu)
    out = {
        "samples": int(c.size),
        "returns": hits,
        "mean_us": round(float(c.mean()) * 1e6, 1),
        "p99_us": round(float(np.percentile(c, 99)) * 1e6, 1),
        "max_us": round(float(c.max()) * 1e6, 1),
        "cpu_mean_us": round(float(k.mean()) * 1e6, 1),
        "cpu_max_us": round(float(k.max()) * 1e6, 1),
        "mean_fraction_of_period": round(float(c.mean()) / dt_s, 5),
        "p99_fraction_of_period": round(float(np.percentile(c, 99)) / dt_s, 5),
        "max_fraction_of_period": round(float(c.max()) / dt_s, 4),
        "cpu_max_fraction_of_period": round(float(k.max()) / dt_s, 4),
        "occupied_cells": int(grid.occupied.sum()),
        "exact": exact,
    }
    print(
        f"forest flight, {out['samples']} laser samples at 200 Hz ({hits} returns): map update "
        f"wall mean {out['mean_us']} us, p99 {out['p99_us']} us, max {out['max_us']} us; "
        f"CPU mean {out['cpu_mean_us']} us, max {out['cpu_max_us']} us; of the 5 ms period: "
        f"mean {out['mean_fraction_of_period']:.2%}, p99 {out['p99_fraction_of_period']:.2%}, "
        f"wall max {out['max_fraction_of_period']:.1%}, CPU max "
        f"{out['cpu_max_fraction_of_period']:.1%}; exact={exact}"
    )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = parser.parse_args()
    occupancy.compile_kernels()  # numba, not cached on disk: compile before timing
    incremental.compile_kernels()
    cases = update_cases(args.seed, args.quick)
    sample = forest_samples(args.seed, args.quick)
    rel = {k: v["ratio"] / v["goal"] for k, v in cases.items() if not k.startswith("_")}
    worst = min(rel.values())
    line = {
        "benchmark": "edt_incremental",
        "value": round(worst, 3),
        "unit": "worst (speed-up / goal) over the cases",
        "goal": 1.0,
        "meets": bool(worst >= 1.0 and all(v["meets"] for k, v in cases.items() if k[0] != "_")),
    }
    line.update({k: v for k, v in cases.items() if not k.startswith("_")})
    line["full_scipy_edt_ms"] = cases["_full_ms"]["scipy_edt"]
    line["per_sample_update"] = sample
    print(json.dumps(line))


if __name__ == "__main__":
    main()
