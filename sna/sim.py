"""The simulation loop (the only place that knows time) and the run's result.

One run: a validated :class:`~sna.scenario.Scenario` → dynamics backend trimmed at the initial
state → the loop steps the dynamics at ``sim.fdm_rate_hz`` and calls each part when it is due →
:class:`RunResult`. Parts never call the loop and never read a clock; observers (metrics, the
log) watch the same values but never feed back.
"""

from __future__ import annotations

import importlib.metadata
import json
import logging
import math
import platform
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from sna import __version__
from sna.dynamics.interface import AircraftState, Dynamics, SurfaceCommand
from sna.errors import SimulationDiverged
from sna.scenario import LoadedScenario, Scenario

__all__ = [
    "Outcome",
    "RunResult",
    "build_dynamics",
    "run_scenario",
    "versions",
]

log = logging.getLogger(__name__)


class Outcome(StrEnum):
    """How a run ended. ``error`` is reserved for a run that crashed inside a campaign."""

    REACHED_GOAL = "reached_goal"
    COLLISION = "collision"
    GROUND_IMPACT = "ground_impact"
    TIMEOUT = "timeout"
    DIVERGED = "diverged"
    BATTERY_EMPTY = "battery_empty"
    ERROR = "error"


def versions() -> dict[str, str]:
    """Versions of sna and the libraries that decide a run's numbers (sorted keys)."""
    found = {"python": platform.python_version(), "sna": __version__}
    for name in ("jsbsim", "numpy", "scipy", "control"):
        try:
            found[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            found[name] = "unknown"
    return dict(sorted(found.items()))


@dataclass(frozen=True, slots=True)
class RunResult:
    """What a run produced, in SI units. ``to_json()`` gives the stable keys of result.json."""

    scenario: str
    seed: int
    outcome: Outcome
    sim_time_s: float
    path_length_m: float
    energy_used_wh: float
    min_separation_m: float | None
    versions: dict[str, str] = field(default_factory=versions)
    final_state: AircraftState | None = None
    message: str = ""

    def to_json(self) -> dict[str, Any]:
        """The result as a JSON-ready dict with stable, documented keys."""
        return {
            "scenario": self.scenario,
            "seed": self.seed,
            "outcome": self.outcome.value,
            "sim_time_s": _finite_or_none(self.sim_time_s),
            "path_length_m": _finite_or_none(self.path_length_m),
            "energy_used_wh": _finite_or_none(self.energy_used_wh),
            "min_separation_m": _finite_or_none(self.min_separation_m),
            "message": self.message,
            "versions": dict(self.versions),
        }

    def to_json_text(self) -> str:
        """``result.json``'s exact text (deterministic: same result, same bytes)."""
        return json.dumps(self.to_json(), indent=2, allow_nan=False) + "\n"


def _finite_or_none(value: float | None) -> float | None:
    if value is None or not math.isfinite(value):
        return None
    return round(float(value), 6)


def build_dynamics(scenario: Scenario, seed: int) -> tuple[Dynamics, Callable[[], SurfaceCommand]]:
    """The scenario's dynamics backend, trimmed at its initial state, and its trim command."""
    from sna.dynamics.jsbsim_fdm import FdmConfig, JSBSimFDM

    config = FdmConfig(
        model=scenario.aircraft.model,
        rate_hz=scenario.sim.fdm_rate_hz,
        payload_kg=scenario.aircraft.payload_kg,
        origin_lat_deg=scenario.origin.lat_deg,
        origin_lon_deg=scenario.origin.lon_deg,
        origin_alt_msl_m=scenario.origin.alt_msl_m,
        wind_from_rad=scenario.environment.wind_from_rad,
        wind_speed_mps=scenario.environment.wind_speed_mps,
        turbulence=scenario.environment.turbulence,
        seed=seed,
        battery_initial_soc=scenario.aircraft.battery_soc,
    )
    fdm = JSBSimFDM(config)
    init = scenario.initial
    trim = fdm.trim(
        east_m=init.position_m[0],
        north_m=init.position_m[1],
        alt_msl_m=init.alt_msl_m,
        heading_rad=init.heading_rad,
        airspeed_mps=init.airspeed_mps,
    )
    command = SurfaceCommand(
        aileron_norm=trim.aileron_norm,
        elevator_norm=trim.elevator_norm,
        rudder_norm=trim.rudder_norm,
        throttle_norm=trim.throttle_norm,
    )
    return fdm, lambda: command


def run_scenario(
    loaded: LoadedScenario,
    *,
    seed: int | None = None,
    duration_s: float | None = None,
) -> RunResult:
    """Fly ``loaded`` headless and return its result (writes no files).

    ``seed`` and ``duration_s`` override the scenario's values. A diverging model ends the run
    with outcome ``diverged``; it never raises for what happens in flight.
    """
    scenario = loaded.scenario
    seed = scenario.seed if seed is None else seed
    duration_s = scenario.sim.duration_s if duration_s is None else duration_s
    goal_e, goal_n = scenario.path.waypoints_m[-1]
    goal_radius_m = scenario.path.goal_radius_m
    ground_up_m = 0.0  # the ground plane is the ENU origin's height

    try:
        dynamics, pilot = build_dynamics(scenario, seed)
    except SimulationDiverged as error:
        return _result(loaded, seed, Outcome.DIVERGED, None, 0.0, str(error))

    state = dynamics.state()
    n_steps = round(duration_s / dynamics.dt_s)
    path_length_m = 0.0
    outcome = Outcome.TIMEOUT
    message = ""
    try:
        for _ in range(n_steps):
            previous = state
            state = dynamics.step(pilot())
            path_length_m += math.dist(
                (previous.east_m, previous.north_m, previous.up_m),
                (state.east_m, state.north_m, state.up_m),
            )
            if state.up_m <= ground_up_m:
                outcome = Outcome.GROUND_IMPACT
                break
            if math.hypot(state.east_m - goal_e, state.north_m - goal_n) <= goal_radius_m:
                outcome = Outcome.REACHED_GOAL
                break
            if state.battery_soc <= 0.0:
                outcome = Outcome.BATTERY_EMPTY
                break
    except SimulationDiverged as error:
        outcome = Outcome.DIVERGED
        message = str(error)
    return _result(loaded, seed, outcome, state, path_length_m, message)


def _result(
    loaded: LoadedScenario,
    seed: int,
    outcome: Outcome,
    state: AircraftState | None,
    path_length_m: float,
    message: str,
) -> RunResult:
    return RunResult(
        scenario=loaded.scenario.name,
        seed=seed,
        outcome=outcome,
        sim_time_s=state.t_s if state is not None else 0.0,
        path_length_m=path_length_m,
        energy_used_wh=state.energy_used_wh if state is not None else 0.0,
        min_separation_m=None,
        final_state=state,
        message=message,
    )
