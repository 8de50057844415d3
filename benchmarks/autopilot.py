"""Benchmark: guidance + autopilot cost per simulated second at the default control rate,
divided by the bare ``fdm.run()`` cost of the P 200 per simulated second at 120 Hz, same
process run (issue 3, section 6). Goal: <= 0.5.

The state sequence is real: ``scenarios/paper_fig4.toml`` flown by JSBSim exactly as the loop
flies it (:func:`sna.sim.build_backend`, the follower and the pilot called every
``fdm_rate / control_rate`` steps), recording the state at every control step. The timed part
replays that sequence through a fresh :class:`~sna.guidance.path_follower.PathFollower` and
:class:`~sna.autopilot.pilots.AutopilotPilot` — ``follower.step`` then ``pilot.command``, as the
loop calls them, so the closest-point search follows the aircraft along the whole path — and
checks that the replay reproduces the recorded commands bit for bit (the same calls on the same
states).

The closest-point search is a numba kernel (:func:`sna.paths.bezier.compile_kernels`): its
one-time compilation per process is reported (``kernel_compile_s``), not counted per step.

Robust on a shared machine: the replay is cut into chunks of ``CHUNK`` control steps, every
chunk is timed in each of ``REPEATS`` full replays, and the fastest time of each chunk counts
(the cost when no other process interrupted it); their sum is the cost of the whole flight. The
baseline, :func:`sna.dynamics.jsbsim_fdm.bare_step_seconds`, is timed the same way (fastest
block) and interleaved with the replays.

Prints one JSON line last.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from sna.autopilot.gains import AutopilotGains, load_gains
from sna.autopilot.pilots import AutopilotPilot
from sna.dynamics.interface import AircraftState, SurfaceCommand
from sna.dynamics.jsbsim_fdm import bare_step_seconds
from sna.guidance.path_follower import FollowerParams, GuidanceCommand, PathFollower
from sna.paths.bezier import BezierPath, compile_kernels
from sna.scenario import Scenario, load_scenario
from sna.sim import build_backend

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "paper_fig4.toml"
CHUNK = 50
REPEATS = 15
ROUNDS = 3
FDM_RATE_HZ = 120.0
GOAL = 0.5


class _Setup:
    """What a replay needs: the scenario's path, follower tuning, gains and trim."""

    def __init__(self, scenario: Scenario, gains: AutopilotGains, trim: SurfaceCommand) -> None:
        self.scenario = scenario
        self.gains = gains
        self.trim = trim
        self.path = BezierPath.from_points(scenario.path.waypoints_m, scenario.path.construction)
        self.params = FollowerParams(bank_limit_rad=math.radians(scenario.autopilot.bank_limit_deg))
        self.control_dt_s = 1.0 / gains.control_rate_hz

    def fresh(self) -> tuple[PathFollower, AutopilotPilot]:
        follower = PathFollower(
            self.path,
            self.params,
            alt_cmd_msl_m=self.scenario.path.alt_msl_m,
            airspeed_cmd_mps=self.scenario.path.airspeed_mps,
        )
        pilot = AutopilotPilot(self.gains, self.trim, _limits_of(self.scenario))
        return follower, pilot


def _limits_of(scenario: Scenario) -> Any:
    from sna.autopilot.laws import AutopilotLimits

    return AutopilotLimits(bank_limit_rad=math.radians(scenario.autopilot.bank_limit_deg))


def record() -> tuple[_Setup, list[AircraftState], list[SurfaceCommand]]:
    """Fly paper_fig4 in JSBSim as the loop does; the states and commands at control steps."""
    scenario = load_scenario(SCENARIO).scenario
    gains = load_gains()
    divider = round(scenario.sim.fdm_rate_hz / gains.control_rate_hz)
    fdm, pilot_used = build_backend(scenario, scenario.seed, "jsbsim", gains)
    setup = _Setup(scenario, gains, pilot_used.trim)
    follower, pilot = setup.fresh()
    dt = setup.control_dt_s
    goal_e, goal_n = scenario.path.waypoints_m[-1]
    state = fdm.state()
    guidance = follower.step(state, dt)
    pilot.engage(state, guidance)
    command = pilot.command(state, guidance)
    states, commands = [state], [command]
    for k in range(1, round(scenario.sim.duration_s / fdm.dt_s) + 1):
        state = fdm.step(command)
        if k % divider == 0:
            guidance = follower.step(state, dt)
            command = pilot.command(state, guidance)
            states.append(state)
            commands.append(command)
        if math.hypot(state.east_m - goal_e, state.north_m - goal_n) <= scenario.path.goal_radius_m:
            break
    fdm.close()
    return setup, states, commands


def _replay(
    setup: _Setup, states: list[AircraftState], best: list[float], part: str
) -> tuple[list[GuidanceCommand], list[SurfaceCommand]]:
    """One replay; ``best[i]`` becomes the fastest time of chunk i so far. ``part`` is
    ``"both"`` (follower step + pilot command), ``"follower"`` or ``"pilot"`` (the pilot fed
    guidance computed beforehand)."""
    follower, pilot = setup.fresh()
    dt = setup.control_dt_s
    first = follower.step(states[0], dt)
    pilot.engage(states[0], first)
    guidance_out = [first]
    commands_out = [pilot.command(states[0], first)]
    rest = states[1:]
    step = follower.step
    command = pilot.command
    clock = time.perf_counter
    if part == "pilot":
        pre = [step(s, dt) for s in rest]
        guidance_out.extend(pre)
    for i, start in enumerate(range(0, len(rest), CHUNK)):
        chunk = rest[start : start + CHUNK]
        if part == "both":
            g_chunk: list[GuidanceCommand] = []
            c_chunk: list[SurfaceCommand] = []
            g_add, c_add = g_chunk.append, c_chunk.append
            t0 = clock()
            for s in chunk:
                g = step(s, dt)
                c = command(s, g)
                g_add(g)
                c_add(c)
            elapsed = clock() - t0
            guidance_out.extend(g_chunk)
            commands_out.extend(c_chunk)
        elif part == "follower":
            g_chunk = []
            g_add = g_chunk.append
            t0 = clock()
            for s in chunk:
                g_add(step(s, dt))
            elapsed = clock() - t0
            guidance_out.extend(g_chunk)
        else:
            pairs = list(zip(chunk, pre[start : start + CHUNK], strict=True))
            c_chunk = []
            c_add = c_chunk.append
            t0 = clock()
            for s, g in pairs:
                c_add(command(s, g))
            elapsed = clock() - t0
            commands_out.extend(c_chunk)
        best[i] = min(best[i], elapsed)
    return guidance_out, commands_out


def _list_cost_s(n: int) -> float:
    """Fastest time of appending ``n`` items to a list in a loop (the harness's own cost,
    reported, not subtracted)."""
    best = math.inf
    items = [None] * n
    for _ in range(REPEATS):
        out: list[None] = []
        add = out.append
        t0 = time.perf_counter()
        for x in items:
            add(x)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> int:
    t0 = time.perf_counter()
    compile_kernels()  # the closest-point kernel: once per process, not in the timed part
    compile_s = time.perf_counter() - t0
    setup, states, recorded = record()
    n_chunks = math.ceil((len(states) - 1) / CHUNK)
    n_calls = len(states) - 1
    best = {part: [math.inf] * n_chunks for part in ("both", "follower", "pilot")}
    bare_s = math.inf
    identical = True
    for _ in range(ROUNDS):
        bare_s = min(bare_s, bare_step_seconds())
        for _ in range(REPEATS):
            for part in ("both", "follower", "pilot"):
                _, commands = _replay(setup, states, best[part], part)
                if part != "follower":
                    identical = identical and commands == recorded
    harness_s = 2.0 * _list_cost_s(CHUNK) / CHUNK  # per call: the two appends of "both"
    per_call = {part: sum(times) / n_calls for part, times in best.items()}
    rate_hz = setup.gains.control_rate_hz
    guidance_per_sim_s = rate_hz * per_call["both"]
    bare_per_sim_s = FDM_RATE_HZ * bare_s
    ratio = guidance_per_sim_s / bare_per_sim_s
    if not identical:
        print("replay did not reproduce the recorded commands", file=sys.stderr)
    print(
        json.dumps(
            {
                "benchmark": "autopilot",
                "value": round(ratio, 3),
                "unit": "guidance+autopilot per sim s / bare fdm.run() per sim s",
                "goal": GOAL,
                "meets": ratio <= GOAL and identical,
                "control_rate_hz": rate_hz,
                "fdm_rate_hz": FDM_RATE_HZ,
                "step_us": round(per_call["both"] * 1e6, 3),
                "follower_us": round(per_call["follower"] * 1e6, 3),
                "pilot_us": round(per_call["pilot"] * 1e6, 3),
                "harness_us": round(harness_s * 1e6, 3),
                "bare_step_us": round(bare_s * 1e6, 3),
                "control_steps": n_calls,
                "kernel_compile_s": round(compile_s, 2),
                "replay_identical": identical,
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
