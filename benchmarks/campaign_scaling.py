"""Benchmark: campaign throughput on 2 workers vs 1, and the machinery's per-run overhead.

A campaign of 40 runs (one strategy), all in the same process run:

* baseline: the run function called in a plain loop in this process;
* the same 40 tasks through ``run_campaign`` with 1 local worker, then with 2.

Goals: throughput(2 workers) / throughput(1 worker) >= 1.8 (wall time of the whole
``run_campaign`` call each); per-run overhead of the campaign machinery <= 5 %: the 1-worker
campaign's run phase (first task submitted to last row stored: worker start-up, pickling,
dispatch, the results store with an fsync per row) against the loop. The report (summary,
markdown, PNG plots: a fixed cost per campaign, not per run) is timed and printed separately,
with the total overhead including it. Also printed: the run phase against the sum of the run
function's own times measured inside the workers (same campaign, so robust to the machine's
load drifting between the loop and the campaign; the machine is shared, so use ``--repeat``).

The runs are real: ``sna.campaign.flights.campaign_run`` on ``scenarios/campaign_forest.toml``
shortened to ``--sim-s`` simulated seconds (JSBSim, laser at 50 Hz, strategy adapted_path), each
run with its own sampled forest. Worker start-up (imports, the numba kernels' compilation: no
disk cache) is part of the machinery's cost. ``--stand-in`` times the CPU-bound stand-in
``stand_in_cpu_run`` instead (~0.3 s of pure-Python arithmetic), which isolates the machinery.

Last line: one JSON object. Run: ``.venv/bin/python benchmarks/campaign_scaling.py [--runs N]
[--task-s S]``.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from sna.campaign import CampaignSpec, CampaignTask, Uniform, campaign_task, run_campaign

GOAL_SPEEDUP = 1.8
GOAL_OVERHEAD_PCT = 5.0


def stand_in_cpu_run(iterations: int, task: CampaignTask) -> dict[str, Any]:
    """STAND-IN for a real run: ``iterations`` steps of integer arithmetic (CPU-bound, holds
    the GIL like JSBSim does), seeded by the task; returns result fields shaped like a run's."""
    x = task.seed & 0xFFFFFFFF
    for _ in range(iterations):
        x = (1103515245 * x + 12345) & 0x7FFFFFFF
    return {
        "outcome": "reached_goal" if x % 10 else "collision",
        "min_separation_m": float(x % 1000) / 10.0,
        "detection_range_m": 300.0 + float(task.overrides.get("gap_m", 0.0)),
        "extra_path_length_m": float(x % 97),
    }


def calibrate(task_s: float) -> int:
    """Iterations of the stand-in that take about ``task_s`` seconds on this machine."""
    probe = CampaignTask(0, 1, "stand_in")
    n = 20_000
    while True:
        start = time.perf_counter()
        stand_in_cpu_run(n, probe)
        elapsed = time.perf_counter() - start
        if elapsed > 0.05:
            return max(1, int(n * task_s / elapsed))
        n *= 4


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--task-s", type=float, default=0.3, help="stand-in run length [s]")
    parser.add_argument("--sim-s", type=float, default=30.0, help="simulated s per real run")
    parser.add_argument("--stand-in", action="store_true", help="time the CPU stand-in run")
    parser.add_argument(
        "--mp-context",
        default="fork",
        choices=("fork", "spawn", "forkserver"),
        help="fork (default): workers inherit the parent's compiled kernels",
    )
    parser.add_argument(
        "--repeat", type=int, default=1, help="take the fastest of N tries of each (noisy hosts)"
    )
    args = parser.parse_args()

    load_before = os.getloadavg()[0]
    if args.stand_in:
        iterations = calibrate(args.task_s)
        run_fn = functools.partial(stand_in_cpu_run, iterations)
        spec = CampaignSpec({"gap_m": Uniform(0.0, 10.0)}, seed=1)
        strategies = ("stand_in",)
        text = "benchmark stand-in campaign\n"
        run_name = "stand_in_cpu_run (CPU-bound stand-in, not sna.sim)"
    else:
        from sna.campaign.flights import campaign_definition, campaign_run
        from sna.scenario import LoadedScenario, parse_scenario

        source = Path(__file__).resolve().parents[1] / "scenarios" / "campaign_forest.toml"
        text = source.read_text().replace("duration_s = 150.0", f"duration_s = {args.sim_s}")
        loaded = LoadedScenario(parse_scenario(text, str(source)), source, text)
        spec = campaign_definition(loaded).spec
        run_fn = functools.partial(campaign_run, text, str(source))
        strategies = ("adapted_path",)
        run_name = f"campaign_run: campaign_forest, {args.sim_s:g} s simulated (sna.sim)"
        run_fn(campaign_task(spec, 0, strategies[0]))  # compile the kernels the workers inherit

    loop_s = math.inf
    walls = {1: math.inf, 2: math.inf}
    phases: dict[int, dict[str, float]] = {}
    in_worker_s: dict[int, float] = {}
    for _ in range(max(1, args.repeat)):
        start = time.perf_counter()
        for index in range(args.runs):
            run_fn(campaign_task(spec, index, strategies[0]))
        loop_s = min(loop_s, time.perf_counter() - start)
        for workers in (1, 2):
            with tempfile.TemporaryDirectory(prefix="sna-bench-") as tmp:
                start = time.perf_counter()
                result = run_campaign(
                    spec,
                    run_fn,
                    Path(tmp) / "campaign",
                    runs=args.runs,
                    strategies=strategies,
                    scenario_text=text,
                    workers=workers,
                    mp_context=args.mp_context,
                )
                wall_s = time.perf_counter() - start
                assert len(result.rows) == args.runs and result.errors == 0
                if wall_s < walls[workers]:
                    walls[workers] = wall_s
                    phases[workers] = result.timings_s
                    in_worker_s[workers] = sum(row["wall_s"] for row in result.rows)

    speedup = walls[1] / walls[2]
    runs_1_s = phases[1]["runs"]
    overhead_pct = 100.0 * (runs_1_s / loop_s - 1.0)
    per_run_overhead_ms = 1000.0 * (runs_1_s - loop_s) / args.runs
    total_overhead_pct = 100.0 * (walls[1] / loop_s - 1.0)
    # the same question asked inside one campaign (robust to the machine's load drifting
    # between the loop and the campaign): run phase against the run function's own time
    in_worker_pct = 100.0 * (runs_1_s / in_worker_s[1] - 1.0)
    print(
        f"run {loop_s / args.runs:.3f} s x {args.runs}: loop {loop_s:.2f} s, "
        f"1 worker {walls[1]:.2f} s (runs {runs_1_s:.2f} s, report {phases[1]['report']:.2f} s), "
        f"2 workers {walls[2]:.2f} s"
    )
    print(
        f"throughput 2/1 = {speedup:.2f} (goal >= {GOAL_SPEEDUP}); per-run overhead "
        f"{overhead_pct:.1f} % = {per_run_overhead_ms:.1f} ms per run (goal <= "
        f"{GOAL_OVERHEAD_PCT} %); with the report {total_overhead_pct:.1f} %; against the "
        f"run function's own time in the workers {in_worker_pct:.1f} %"
    )
    meets = speedup >= GOAL_SPEEDUP and overhead_pct <= GOAL_OVERHEAD_PCT
    print(
        json.dumps(
            {
                "benchmark": "campaign_scaling",
                "value": round(speedup, 3),
                "unit": "x throughput, 2 workers / 1 worker",
                "goal": GOAL_SPEEDUP,
                "meets": meets,
                "overhead_pct": round(overhead_pct, 2),
                "overhead_goal_pct": GOAL_OVERHEAD_PCT,
                "overhead_per_run_ms": round(per_run_overhead_ms, 2),
                "overhead_with_report_pct": round(total_overhead_pct, 2),
                "overhead_vs_in_worker_time_pct": round(in_worker_pct, 2),
                "report_s": round(phases[1]["report"], 3),
                "runs": args.runs,
                "run_s": round(loop_s / args.runs, 4),
                "loop_s": round(loop_s, 3),
                "one_worker_s": round(walls[1], 3),
                "two_workers_s": round(walls[2], 3),
                "run_fn": run_name,
                "cpus": os.cpu_count(),
                # other processes on the machine steal cores from the 2-worker campaign
                "load_avg_1min_before_after": [round(load_before, 2), round(os.getloadavg()[0], 2)],
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
