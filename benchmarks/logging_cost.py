"""Benchmark: the cost of the MCAP run log per simulated second, against the bare JSBSim FDM's.

Workload (default rates of ``sna.telemetry.topics.TOPICS``): the loop calls ``log_state`` on
every 120 Hz dynamics step, ``log_laser`` at 100 Hz (returns from three towers), the obstacles
when ``due``, a 200 x 200 danger map when ``due``, and a few events; 60 simulated seconds of the
steady turn of ``tests/telemetry/flight_log.py``. The inputs (states, laser samples, obstacles,
the map) are computed before timing: only the logger is timed (best of 5 runs, each into a fresh
file, interleaved with 5 baseline measurements).

Baseline, same process: ``sna.dynamics.jsbsim_fdm.bare_step_seconds(n_steps, 120.0) * 120``,
the bare FDM's wall time per simulated second. Goal: logging is no dearer than the bare FDM
(ratio <= 1): the closed-loop goals (benchmarks/closed_loop.py: <= 3.0 with the log, <= 2.0
without) leave the log one bare FDM's worth per simulated second. Measured on the 2-core
machines it is not met: the pure-python ``mcap`` writer alone costs about 8 µs per message
(~97 messages per simulated second at default rates), while the P 200's bare JSBSim step costs
only about 5 µs (0.6 ms per simulated second).

Also measured (not part of the goal): the same logging with the live stream as a second sink
(``sna.telemetry.live.LiveStream``, a Foxglove WebSocket server on a free loopback port, no
viewer, not paced), ``logging_with_live_ms_per_sim_s``.

Last line: one JSON object. Run: ``.venv/bin/python benchmarks/logging_cost.py [--quick]``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from sna.dynamics.jsbsim_fdm import bare_step_seconds
from sna.telemetry import EventLevel, PathKind, RunLogger
from sna.telemetry.live import LiveStream

GOAL_RATIO = 1.0
FLIGHT = Path(__file__).resolve().parents[1] / "tests" / "telemetry" / "flight_log.py"


def _flight_module():
    spec = importlib.util.spec_from_file_location("flight_log", FLIGHT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def log_once(flight, path: Path, states, laser, danger, obstacles, live=None) -> float:
    """Wall seconds to log the prepared flight into ``path`` (and to ``live``, if given)."""
    radius = flight.AIRSPEED_MPS / flight.turn_rate_radps()
    t0 = time.perf_counter()
    log = RunLogger(path, origin=flight.ORIGIN, live=live)
    log.open(seed=7, scenario_name="benchmark", scenario_text=flight.SCENARIO_TEXT)
    log.log_path(0.0, "planned", PathKind.PLANNED, flight.circle_points(radius, (radius, 0.0)))
    for i, state in enumerate(states):
        t_s = state.t_s
        log.log_state(state, cmd_roll_rad=flight.BANK_RAD, cross_track_m=0.1, alt_error_m=0.2)
        if log.due("moving", t_s):
            log.log_obstacles(t_s, obstacles[i])
        sample = laser.get(i)
        if sample is not None:
            log.log_laser(t_s, *sample)
        if log.due("grid", t_s):
            log.log_danger_map(t_s, danger, flight.GRID_ORIGIN, flight.GRID_CELL_M, flight.UP_M)
        if i % 1200 == 0:
            log.log_event(t_s, EventLevel.INFO, f"tick {i}")
    log.log_outcome(states[-1].t_s, "completed")
    log.close()
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="10 s of flight, short baseline")
    args = parser.parse_args()
    duration_s = 10.0 if args.quick else 60.0
    flight = _flight_module()

    states = [flight.steady_turn(i / 120.0) for i in range(round(duration_s * 120) + 1)]
    laser: dict[int, tuple] = {}
    for i in range(0, len(states), round(120 / 100) or 1):
        s = states[i]
        hit = flight.laser_hit(s)
        if hit is None:
            laser[i] = (math.nan, False, None)
        else:
            nose = (math.sin(s.heading_rad), math.cos(s.heading_rad), 0.0)
            point = tuple(p + hit[0] * u for p, u in zip(s.pos_enu_m, nose, strict=True))
            laser[i] = (hit[0], True, point)
    obstacles = {i: flight.obstacles_at(s.t_s) for i, s in enumerate(states) if i % 24 == 0}
    yy, xx = np.mgrid[0:200, 0:200]
    danger = np.clip(1.0 - np.hypot(xx - 120, yy - 80) / 30.0, 0.0, 1.0)

    # Interleaved rounds (the machines are shared): best logging time and best FDM step.
    log_times, fdm_steps, live_times = [], [], []
    n_fdm = 3000 if args.quick else 10000
    with tempfile.TemporaryDirectory() as tmp, LiveStream("127.0.0.1", 0, speed=None) as live:
        for k in range(5):
            path = Path(tmp) / f"run{k}.mcap"
            log_times.append(log_once(flight, path, states, laser, danger, obstacles))
            fdm_steps.append(bare_step_seconds(n_steps=n_fdm, rate_hz=120.0))
            live_path = Path(tmp) / f"live{k}.mcap"
            live_times.append(log_once(flight, live_path, states, laser, danger, obstacles, live))
        size_bytes = path.stat().st_size
    log_s_per_sim_s = min(log_times) / duration_s
    fdm_s_per_sim_s = min(fdm_steps) * 120.0
    ratio = log_s_per_sim_s / fdm_s_per_sim_s
    print(
        json.dumps(
            {
                "benchmark": "logging_cost",
                "value": round(ratio, 4),
                "unit": "logging wall s per simulated s / bare FDM wall s per simulated s",
                "goal": f"<= {GOAL_RATIO}",
                "meets": ratio <= GOAL_RATIO,
                "logging_ms_per_sim_s": round(log_s_per_sim_s * 1e3, 3),
                "bare_fdm_ms_per_sim_s": round(fdm_s_per_sim_s * 1e3, 3),
                "logging_with_live_ms_per_sim_s": round(min(live_times) / duration_s * 1e3, 3),
                "log_mb_per_sim_min": round(size_bytes / 1e6 * 60.0 / duration_s, 3),
                "simulated_s": duration_s,
            }
        )
    )


if __name__ == "__main__":
    main()
