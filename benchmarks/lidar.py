"""Benchmark: what a scanning lidar's points cost in the real loop, against the bare FDM step.

60 simulated seconds of the P 200 (JSBSim at 120 Hz) on a straight leg through a seeded forest
of 200 cylinders, strategy ``none`` (so the cost is the sensor's, not an avoidance strategy's),
no log. Three flights in one process, each paired with a bare JSBSim block of the same
simulated length right before it, in CPU time (``time.process_time``): without a sensor, with
the ``lidar`` at its SF40/C defaults (360 deg, 1 deg, 2001 points/s, 100 m), and at the SF40/C's
fastest stream (10005 points/s at 0.2 deg). The lidar's cost is the difference of the flights
with and without it: its rays (one ``cast_many_at`` call per dynamics step), poses, noise, the
sample objects, the scan coverage and the strategy's ``on_sample`` calls.

Reported: lidar points per CPU second, and one point's cost in bare FDM steps (``fdm.run()``
of the P 200: about 5 us). Goal: a point costs at most one bare FDM step (the 2001 points/s
stream then costs at most 2001 / 120 = 17 bare FDM steps per step). Median of 3 triples.
Prints one JSON line last.
"""

from __future__ import annotations

import json
import math
import sys
import time

from closed_loop import leg_through_trees  # the same world (benchmarks/ is on sys.path)

from sna.dynamics.jsbsim_fdm import bare_cpu_seconds_per_step
from sna.scenario import LoadedScenario
from sna.sim import run_scenario

SIM_S = 60.0
N_TREES = 200
REPEATS = 3
GOAL_FDM_STEPS_PER_POINT = 1.0
RATES = {"sf40c_2001": (2001.0, 1.0), "sf40c_10005": (10005.0, 0.2)}


def forest(lidar: tuple[float, float] | None) -> LoadedScenario:
    """The closed-loop benchmark's trees and leg; ``lidar`` = (points/s, resolution deg)."""
    sensor = ""
    if lidar is not None:
        sensor = (
            f'[[sensors]]\nkind = "lidar"\nid = "lidar"\npoints_per_s = {lidar[0]}\n'
            f"resolution_deg = {lidar[1]}\n"
        )
    return leg_through_trees("lidar_benchmark", SIM_S, sensor, "none", N_TREES)


def paired(loaded: LoadedScenario) -> tuple[float, float]:
    """(CPU s of the flight, CPU s of a bare JSBSim block of the same simulated length)."""
    bare = bare_cpu_seconds_per_step(round(SIM_S * 120.0), rate_hz=120.0) * SIM_S * 120.0
    t0 = time.process_time()
    result = run_scenario(loaded)
    cpu = time.process_time() - t0
    assert math.isclose(result.sim_time_s, SIM_S, abs_tol=0.01), result.outcome
    return cpu, bare


def measure(points_per_s: float, resolution_deg: float) -> dict[str, float]:
    """Median (by cost per point) of ``REPEATS`` triples: bare, no sensor, lidar."""
    rows = []
    for _ in range(REPEATS):
        floor_cpu, bare_a = paired(forest(None))
        lidar_cpu, bare_b = paired(forest((points_per_s, resolution_deg)))
        bare_step = 0.5 * (bare_a + bare_b) / (SIM_S * 120.0)
        points = math.floor(SIM_S * points_per_s) + 1
        per_point = (lidar_cpu - floor_cpu) / points
        rows.append(
            {
                "points_per_cpu_s": round(1.0 / per_point),
                "us_per_point": round(per_point * 1e6, 3),
                "fdm_steps_per_point": round(per_point / bare_step, 3),
                "bare_fdm_step_us": round(bare_step * 1e6, 3),
                "loop_with_lidar_over_bare": round(lidar_cpu / (bare_step * SIM_S * 120.0), 2),
                "loop_without_over_bare": round(floor_cpu / (bare_step * SIM_S * 120.0), 2),
            }
        )
    rows.sort(key=lambda r: r["us_per_point"])
    return rows[len(rows) // 2]


def main() -> int:
    run_scenario(forest(RATES["sf40c_2001"]), duration_s=2.0)  # compile the kernels first
    results = {name: measure(*rate) for name, rate in RATES.items()}
    for name, r in results.items():
        print(f"{name}: {r}")
    main_result = results["sf40c_2001"]
    worst = max(r["fdm_steps_per_point"] for r in results.values())
    line = {
        "benchmark": "lidar",
        "value": main_result["points_per_cpu_s"],
        "unit": "lidar points per CPU second in the closed loop (SF40/C defaults, 2001 points/s, "
        f"median of {REPEATS})",
        "goal": f"a point costs <= {GOAL_FDM_STEPS_PER_POINT} bare fdm.run() of the P 200",
        "meets": worst <= GOAL_FDM_STEPS_PER_POINT,
        "fdm_steps_per_point": {name: r["fdm_steps_per_point"] for name, r in results.items()},
        "runs": results,
    }
    print(json.dumps(line))
    return 0


if __name__ == "__main__":
    sys.exit(main())
