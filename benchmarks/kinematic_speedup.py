"""Benchmark: the kinematic twin against the JSBSim backend, same process run (issue 3, section 5).

(a) One dynamics step: ``JSBSimFDM.step`` / ``KinematicAircraft.step``, goal >= 20. Each backend
    replays the command sequence the loop gave it in a real flight of
    ``scenarios/paper_fig4.toml`` (recorded first: the follower and the backend's pilot every
    ``fdm_rate / control_rate`` steps, so the command changes every second step as in the loop),
    from a freshly built and trimmed backend, so each one flies its own real flight. The replay is
    cut into chunks of ``CHUNK`` steps; each chunk's fastest time over ``REPEATS`` replays counts
    (the cost when no other process interrupted it) and their sum over the flight is divided by
    the number of steps.
(b) A whole run per simulated second: ``sna.sim.run_scenario(load_scenario(paper_fig4),
    dynamics=...)``, no log, no sensor (the scenario has none), JSBSim / kinematic, goal >= 5.
    ``run_ratio`` includes the start-up (building and trimming the backend, the path, the
    follower: what a campaign pays per run); ``run_ratio_loop_only`` subtracts the start-up,
    timed separately as the same calls ``run_scenario`` makes before its loop (fastest of
    ``RUN_REPEATS`` each, so the difference is an estimate). Wall time per simulated second
    of the run (``RunResult.sim_time_s``). The process is warm: the one-time numba
    compilation of the kernels a run uses (closest point, world; about 1 s each per process,
    see ``compile_kernels()`` in their modules) happens in the recording flights first.

``floor_step_us`` is the cheapest conceivable Python step (a method that integrates nothing and
only builds and keeps the fresh :class:`~sna.dynamics.interface.AircraftState` a step must
return); ``max_step_ratio_in_python`` = JSBSim step / that floor bounds what any CPython twin
returning an ``AircraftState`` per step could reach.

Prints one JSON line last: ``value`` is the step ratio (a); the run ratios and their goal are
extra keys and ``meets`` needs both goals.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

from sna.autopilot.gains import load_gains
from sna.dynamics.interface import AircraftState
from sna.guidance.path_follower import FollowerParams, PathFollower
from sna.paths.bezier import BezierPath
from sna.scenario import load_scenario
from sna.sim import build_backend, run_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "paper_fig4.toml"
CHUNK = 200
REPEATS = 9
RUN_REPEATS = 9
STEP_GOAL = 20.0
RUN_GOAL = 5.0


def _follower(scenario: Any) -> PathFollower:
    path = BezierPath.from_points(scenario.path.waypoints_m, scenario.path.construction)
    return PathFollower(
        path,
        FollowerParams(bank_limit_rad=math.radians(scenario.autopilot.bank_limit_deg)),
        alt_cmd_msl_m=scenario.path.alt_msl_m,
        airspeed_cmd_mps=scenario.path.airspeed_mps,
    )


def fly_commands(dynamics: str) -> list[Any]:
    """The command held during each dynamics step of a paper_fig4 flight, as the loop flies it."""
    scenario = load_scenario(SCENARIO).scenario
    gains = load_gains()
    divider = round(scenario.sim.fdm_rate_hz / gains.control_rate_hz)
    dt = 1.0 / gains.control_rate_hz
    follower = _follower(scenario)
    backend, pilot = build_backend(scenario, scenario.seed, dynamics, gains)
    goal_e, goal_n = scenario.path.waypoints_m[-1]
    state = backend.state()
    guidance = follower.step(state, dt)
    pilot.engage(state, guidance)
    command = pilot.command(state, guidance)
    commands = []
    for k in range(1, round(scenario.sim.duration_s / backend.dt_s) + 1):
        commands.append(command)
        state = backend.step(command)
        if k % divider == 0:
            guidance = follower.step(state, dt)
            command = pilot.command(state, guidance)
        if math.hypot(state.east_m - goal_e, state.north_m - goal_n) <= scenario.path.goal_radius_m:
            break
    if hasattr(backend, "close"):
        backend.close()
    return commands


def step_seconds(dynamics: str, commands: list[Any]) -> float:
    """Seconds per ``backend.step`` over the recorded flight (sum of the fastest chunks)."""
    scenario = load_scenario(SCENARIO).scenario
    gains = load_gains()
    chunks = [commands[i : i + CHUNK] for i in range(0, len(commands), CHUNK)]
    best = [math.inf] * len(chunks)
    clock = time.perf_counter
    for _ in range(REPEATS):
        backend, _ = build_backend(scenario, scenario.seed, dynamics, gains)
        step = backend.step
        for i, chunk in enumerate(chunks):
            t0 = clock()
            for command in chunk:
                step(command)
            elapsed = clock() - t0
            if elapsed < best[i]:
                best[i] = elapsed
        if hasattr(backend, "close"):
            backend.close()
    return sum(best) / len(commands)


class _FloorBackend:
    """The cheapest conceivable Python backend step: nothing integrated, one fresh
    :class:`AircraftState` built from stored floats and kept (what ``step`` must return)."""

    __slots__ = ("_state", "_values")

    def __init__(self, state: AircraftState) -> None:
        self._values = tuple(state)
        self._state = state

    def step(self, command: Any) -> AircraftState:
        state = tuple.__new__(AircraftState, self._values)
        self._state = state
        return state


def floor_step_seconds(commands: list[Any]) -> float:
    """Seconds per :meth:`_FloorBackend.step`, timed like :func:`step_seconds`."""
    backend = _FloorBackend(AircraftState(*([0.0] * len(AircraftState._fields))))
    chunks = [commands[i : i + CHUNK] for i in range(0, len(commands), CHUNK)]
    best = [math.inf] * len(chunks)
    step = backend.step
    for _ in range(REPEATS):
        for i, chunk in enumerate(chunks):
            t0 = time.perf_counter()
            for command in chunk:
                step(command)
            best[i] = min(best[i], time.perf_counter() - t0)
    return sum(best) / len(commands)


def run_seconds() -> dict[str, tuple[float, float, float]]:
    """Per backend: (fastest whole ``run_scenario``, fastest start-up, simulated seconds of the
    run). The two backends' runs alternate, so load from other processes hits both alike."""
    loaded = load_scenario(SCENARIO)
    scenario = loaded.scenario
    found = {name: [math.inf, math.inf, math.nan] for name in ("jsbsim", "kinematic")}
    for _ in range(RUN_REPEATS):
        for dynamics, best in found.items():
            t0 = time.perf_counter()
            result = run_scenario(loaded, dynamics=dynamics)
            best[0] = min(best[0], time.perf_counter() - t0)
            best[2] = result.sim_time_s
            t0 = time.perf_counter()
            gains = load_gains()  # the calls run_scenario makes before its loop
            _follower(scenario)
            backend, _ = build_backend(scenario, scenario.seed, dynamics, gains)
            backend.state()
            best[1] = min(best[1], time.perf_counter() - t0)
            if hasattr(backend, "close"):
                backend.close()
    return {name: (v[0], v[1], v[2]) for name, v in found.items()}


def main() -> int:
    jsb_commands = fly_commands("jsbsim")
    kin_commands = fly_commands("kinematic")
    jsb_step = step_seconds("jsbsim", jsb_commands)
    kin_step = step_seconds("kinematic", kin_commands)
    floor_step = floor_step_seconds(kin_commands)
    runs = run_seconds()
    jsb_run, jsb_start, jsb_sim_s = runs["jsbsim"]
    kin_run, kin_start, kin_sim_s = runs["kinematic"]
    step_ratio = jsb_step / kin_step
    run_ratio = (jsb_run / jsb_sim_s) / (kin_run / kin_sim_s)
    loop_ratio = ((jsb_run - jsb_start) / jsb_sim_s) / ((kin_run - kin_start) / kin_sim_s)
    print(
        json.dumps(
            {
                "benchmark": "kinematic_speedup",
                "value": round(step_ratio, 3),
                "unit": "JSBSimFDM.step / KinematicAircraft.step",
                "goal": STEP_GOAL,
                "meets": step_ratio >= STEP_GOAL and run_ratio >= RUN_GOAL,
                "jsbsim_step_us": round(jsb_step * 1e6, 3),
                "kinematic_step_us": round(kin_step * 1e6, 3),
                "floor_step_us": round(floor_step * 1e6, 3),
                "max_step_ratio_in_python": round(jsb_step / floor_step, 1),
                "run_ratio": round(run_ratio, 3),
                "run_goal": RUN_GOAL,
                "run_meets": run_ratio >= RUN_GOAL,
                "run_ratio_loop_only": round(loop_ratio, 3),
                "jsbsim_run_ms_per_sim_s": round(jsb_run / jsb_sim_s * 1e3, 4),
                "kinematic_run_ms_per_sim_s": round(kin_run / kin_sim_s * 1e3, 4),
                "jsbsim_startup_ms": round(jsb_start * 1e3, 2),
                "kinematic_startup_ms": round(kin_start * 1e3, 2),
                "jsbsim_sim_time_s": jsb_sim_s,
                "kinematic_sim_time_s": kin_sim_s,
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
