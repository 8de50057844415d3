"""The builder: one run's parts from its scenario, each from its own config section.

:class:`BuildContext` carries what every part may need (the loaded scenario, the seed, the
aircraft from its manifest, the truth world, the planned path); the registries of
:mod:`sna.registry` turn each section into its part: ``[[sensors]]`` into sensors,
``[avoidance] strategy`` into a strategy, ``dynamics`` into a backend and its pilot.
:func:`prepare` makes every check a run makes before it flies, so that the command line can
refuse bad input before it writes anything.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sna.aircraft import Aircraft, default_aircraft_root, load_aircraft
from sna.autopilot.gains import AutopilotGains, load_gains, load_kinematic_twin
from sna.errors import AircraftFileError, InputError, ScenarioError, TrimError
from sna.guidance.scan import ScanParams, ScanWeave, WeaveFlight, weave_unflyable
from sna.limits import check_run
from sna.paths.bezier import BezierPath
from sna.registry import DYNAMICS, SENSORS, STRATEGIES
from sna.scenario import LoadedScenario, Scenario
from sna.world.build import build_world
from sna.world.shapes import World

if TYPE_CHECKING:
    from sna.autopilot.pilots import Pilot
    from sna.avoidance.strategy import Strategy
    from sna.sensing.base import Sensor
    from sna.world.raycast import Raycaster

__all__ = [
    "BuildContext",
    "aircraft_root",
    "build_backend",
    "build_sensors",
    "build_strategy",
    "build_weave",
    "control_divider",
    "new_context",
    "prepare",
    "run_id_of",
    "start_problem",
]


def aircraft_root(loaded: LoadedScenario) -> Path | None:
    """The scenario's ``aircraft.root`` (resolved against the scenario file), or None."""
    root = loaded.scenario.aircraft.root
    if root is None:
        return None
    path = Path(root)
    return path if path.is_absolute() else loaded.path.parent / path


@dataclass(slots=True)
class BuildContext:
    """What the parts of one run are built from (truth and configuration; no run state)."""

    loaded: LoadedScenario
    seed: int
    dynamics: str
    aircraft: Aircraft
    gains: AutopilotGains
    world: World
    path: BezierPath
    _raycaster: Any = field(default=None, repr=False)

    @property
    def scenario(self) -> Scenario:
        return self.loaded.scenario

    def gains_twin_climb_max_mps(self) -> float:
        """The kinematic twin's climb-rate limit from the aircraft's gains file (m/s)."""
        return float(load_kinematic_twin(self.aircraft.gains_path)["climb_max_mps"])

    def raycaster(self) -> Raycaster:
        """One ray caster over the world, shared by every range sensor of the run."""
        if self._raycaster is None:
            from sna.world.raycast import Raycaster

            self._raycaster = Raycaster(self.world)
        return self._raycaster


def load_run_aircraft(loaded: LoadedScenario) -> Aircraft:
    """The scenario's aircraft from its manifest; its limits checked against the loading."""
    try:
        aircraft = load_aircraft(loaded.scenario.aircraft.model, aircraft_root(loaded))
    except AircraftFileError as error:
        raise ScenarioError(f"{loaded.path}: aircraft.model: {error}") from None
    payload = loaded.scenario.aircraft.payload_kg
    if payload > aircraft.payload_max_kg:
        raise ScenarioError(
            f"{loaded.path}: aircraft.payload_kg: must be <= {aircraft.payload_max_kg:g} for "
            f"{aircraft.name} (its manifest's limits.payload_max_kg), got {payload:g}"
        )
    return aircraft


def new_context(
    loaded: LoadedScenario, seed: int | None = None, dynamics: str | None = None
) -> BuildContext:
    """The context of one run (``seed`` and ``dynamics`` override the scenario's)."""
    scenario = loaded.scenario
    seed = scenario.seed if seed is None else seed
    aircraft = load_run_aircraft(loaded)
    path = BezierPath.from_points(scenario.path.waypoints_m, scenario.path.construction)
    return BuildContext(
        loaded=loaded,
        seed=seed,
        dynamics=scenario.dynamics if dynamics is None else dynamics,
        aircraft=aircraft,
        gains=load_gains(aircraft.gains_path),
        world=build_world(loaded, seed),
        path=path,
    )


def control_divider(context: BuildContext) -> int:
    """Dynamics steps per guidance and autopilot step (1 for the kinematic twin, whose pilot
    runs at its own step). JSBSim's rate must be a multiple of the autopilot's, whichever
    backend flies."""
    divider = _fdm_divider(context)
    return 1 if context.dynamics == "kinematic" else divider


def _fdm_divider(context: BuildContext) -> int:
    sim = context.scenario.sim
    ratio = sim.fdm_rate_hz / context.gains.control_rate_hz
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ScenarioError(
            f"{context.loaded.path}: sim.fdm_rate_hz: must be a multiple of the autopilot's "
            f"control rate {context.gains.control_rate_hz:g} Hz, got {sim.fdm_rate_hz:g}"
        )
    return round(ratio)


def build_sensors(context: BuildContext) -> tuple[Sensor, ...]:
    """One sensor per ``[[sensors]]`` table, by its kind's registered factory, under its
    ``faults`` (:mod:`sna.sensing.faults`); the navigation sensors aside: :mod:`sna.navigation`
    builds those."""
    from sna.navigation import is_navigation
    from sna.sensing.faults import with_faults

    return tuple(
        with_faults(SENSORS.get(spec.kind).factory(spec, context), spec, context)
        for spec in context.scenario.sensors
        if not is_navigation(spec)
    )


def build_strategy(context: BuildContext) -> Strategy:
    """The scenario's avoidance strategy, by its registered factory; under the terrain guard
    when the terrain database is on board (``avoidance.terrain_database``)."""
    strategy = STRATEGIES.get(context.scenario.avoidance.strategy).factory(context)
    return _terrain_guarded(strategy, context)


def _terrain_guarded(strategy: Strategy, context: BuildContext) -> Strategy:
    scenario = context.scenario
    spec = scenario.avoidance
    if spec.strategy == "none":
        return strategy
    if not spec.terrain_database:
        return _terrain_from_returns(strategy, context)
    from sna.avoidance.terrain import TerrainDatabase, TerrainGuard, TerrainGuardedStrategy

    config = _terrain_guard_config(context)
    mission_up_m = scenario.path.alt_msl_m - scenario.origin.alt_msl_m
    guard = TerrainGuard(TerrainDatabase(context.world), mission_up_m, config)
    return TerrainGuardedStrategy(strategy, guard, context.path)


def _terrain_guard_config(context: BuildContext, plan_climb_rate_mps: float | None = None) -> Any:
    """The terrain guard's tuning: the climb the autopilot flies (the TECS climb-rate limit; the
    twin is held below it too) as the stated climb performance, planned at 80 % of it, the
    clearance grown by the altitude loop's lag (``plan_climb_rate_mps`` overrides the plan)."""
    from sna.autopilot.tecs import TecsLimits
    from sna.avoidance.terrain import TerrainGuardConfig

    spec = context.scenario.avoidance
    climb_mps = min(TecsLimits().climb_max_mps, context.gains_twin_climb_max_mps())
    tracking_m = 10.0  # the altitude loop's lag behind a climbing command (about 6 m at 2.4 m/s)
    plan = min(spec.climb_rate_mps, 0.8 * climb_mps)
    return TerrainGuardConfig(
        clearance_m=spec.clearance_m + tracking_m,
        plan_climb_rate_mps=plan if plan_climb_rate_mps is None else plan_climb_rate_mps,
        climb_performance_mps=climb_mps,
        # the need holds the tracking allowance already: a lag within it is no reason to turn
        feasibility_margin_m=tracking_m,
    )


def _terrain_from_returns(strategy: Strategy, context: BuildContext) -> Strategy:
    """Without the database: terrain told from obstacles by the returns' geometry
    (``avoidance.terrain_from_returns``; auto: when the scenario has a terrain heightfield)."""
    scenario = context.scenario
    mode = scenario.avoidance.terrain_from_returns
    if mode == "off" or (mode == "auto" and scenario.terrain is None):
        return strategy
    from sna.avoidance.terrain import TerrainGuard
    from sna.avoidance.terrain_returns import (
        ReturnsTerrainConfig,
        TerrainFromReturnsStrategy,
        TerrainMemory,
    )

    returns = ReturnsTerrainConfig()
    # the memory is a lower bound of the terrain (its higher parts show only in a climb): climb
    # to the highest return ahead at once instead of planning a late climb towards it
    config = _terrain_guard_config(context, plan_climb_rate_mps=0.01)
    # the tightest reversal the autopilot flies (V^2 / (g tan(bank limit))): without lateral
    # sensing the turn's side is not chosen from the terrain, so it must reach as little as it can
    bank_rad = scenario.autopilot.bank_limit_rad
    radius_m = scenario.path.airspeed_mps**2 / (9.80665 * math.tan(bank_rad))
    config = dataclasses.replace(
        config,
        turn_radius_m=radius_m,
        # the returns are a lower bound of the terrain: the crest lies beyond and above the
        # highest return (37-49 m above it at the level-off in two ridges looked at), and a
        # level beam never sees what lies just below the aircraft: the need holds an allowance
        # for the unseen rise, the climb is held a laser range past the highest return, and
        # the turn-away keeps almost no margin for the altitude loop's lag
        clearance_m=config.clearance_m + returns.unseen_rise_m,
        behind_m=returns.hold_behind_m,
        feasibility_margin_m=returns.feasibility_margin_m,
    )
    memory = TerrainMemory(returns.cell_m)
    mission_up_m = scenario.path.alt_msl_m - scenario.origin.alt_msl_m
    guard = TerrainGuard(memory, mission_up_m, config)
    return TerrainFromReturnsStrategy(strategy, guard, context.path, memory, returns)


def build_weave(context: BuildContext) -> WeaveFlight:
    """The scan weave as flown, its bank feed-forward led by the roll response of the twin's
    fit to the JSBSim roll loop (``bank_tau_s``; both backends fly the same weave law)."""
    scan = context.scenario.scan
    params = ScanParams(math.radians(scan.amplitude_deg), scan.period_s, scan.enabled)
    if not params.active:
        return WeaveFlight(ScanWeave(params))
    twin = load_kinematic_twin(context.aircraft.gains_path)
    return WeaveFlight(ScanWeave(params, roll_tau_s=twin.get("bank_tau_s", 0.0)))


def start_problem(context: BuildContext) -> str | None:
    """Why the start cannot be (below the ground, inside an obstacle), or None."""
    from sna.sim.loop import AIRCRAFT_RADIUS_M, GROUND_CONTACT_HEIGHT_M
    from sna.world.start import start_problem as problem_at

    scenario = context.scenario
    init = scenario.initial
    up_m = init.alt_msl_m - scenario.origin.alt_msl_m
    return problem_at(
        context.world,
        (init.position_m[0], init.position_m[1], up_m),
        contact_height_m=GROUND_CONTACT_HEIGHT_M,
        radius_m=AIRCRAFT_RADIUS_M,
    )


def _check_weave_and_crab(context: BuildContext) -> None:
    """A weave the bank limit cannot fly, and a wind too strong to crab into, are refused."""
    from sna.dynamics.build import start_heading_rad

    loaded, scenario = context.loaded, context.scenario
    weave = build_weave(context).weave
    why = weave_unflyable(
        weave.params,
        scenario.path.airspeed_mps,
        scenario.autopilot.bank_limit_rad,
        weave.roll_tau_s,
    )
    if why is not None:
        raise ScenarioError(f"{loaded.path}: scan.amplitude_deg: {why}")
    try:
        start_heading_rad(context)
    except InputError as error:
        raise ScenarioError(f"{loaded.path}: environment.wind_speed_mps: {error}") from None


def build_backend(context: BuildContext) -> tuple[Any, Pilot]:
    """The dynamics backend at the initial state and its pilot, by the registered factory. A
    start where the aircraft does not trim is an input error (:class:`ScenarioError` with the
    model's reason), not a crash or a ``diverged`` run."""
    try:
        return DYNAMICS.get(context.dynamics).factory(context)
    except TrimError as error:
        raise ScenarioError(
            f"{context.loaded.path}: initial: the {context.aircraft.display_name} does not trim "
            f"here: {error}"
        ) from None


def run_id_of(
    loaded: LoadedScenario,
    seed: int | None = None,
    dynamics: str | None = None,
    duration_s: float | None = None,
) -> str:
    """The identity (:func:`sna.outputs.run_identity`) of the run that ``run_scenario`` makes
    with these arguments: what result.json's ``run_id`` and the log's metadata say."""
    from sna.outputs import run_identity
    from sna.sim.result import versions

    scenario = loaded.scenario
    return run_identity(
        loaded.text,
        loaded.overrides,
        scenario.seed if seed is None else seed,
        scenario.dynamics if dynamics is None else dynamics,
        scenario.sim.duration_s if duration_s is None else duration_s,
        versions(),
        input_files_sha256(loaded),
    )


_NOT_INPUTS = (".py", ".md", ".pyc", ".txt")
"""Files of an aircraft folder that no run reads: its derivation scripts, notes and caches."""


def input_files_sha256(loaded: LoadedScenario) -> str:
    """SHA-256 (hex) of the files besides the scenario text that decide a run's numbers: every
    file of the aircraft's folder that a run reads (its manifest, JSBSim model, gains file and
    JSBSim's engine and system files: all but scripts, notes and caches) and the data files the
    scenario names (``terrain.file``, ``map.obstacle_matrix``). Each counts by its name and
    content; one that cannot be read counts by its name (the run itself then says why)."""
    import hashlib

    scenario = loaded.scenario
    root = aircraft_root(loaded)
    folder = (root if root is not None else default_aircraft_root()) / scenario.aircraft.model
    named: list[tuple[str, Path]] = []
    if folder.is_dir():
        named += [
            (f"aircraft/{p.relative_to(folder).as_posix()}", p)
            for p in sorted(folder.rglob("*"))
            if p.is_file() and p.suffix not in _NOT_INPUTS and "__pycache__" not in p.parts
        ]
    for field_name, value in (
        ("terrain.file", scenario.terrain.file if scenario.terrain is not None else None),
        ("map.obstacle_matrix", scenario.map.obstacle_matrix),
    ):
        if value is not None:
            path = Path(value)
            named.append((field_name, path if path.is_absolute() else loaded.path.parent / path))
    digest = hashlib.sha256()
    for name, path in named:
        try:
            content = hashlib.sha256(path.read_bytes()).hexdigest()
        except OSError:
            content = "unreadable"
        digest.update(f"{name}\0{content}\n".encode())
    return digest.hexdigest()


@functools.cache
def _kinematic_checked(path: Path) -> bool:
    load_kinematic_twin(path)
    return True


def prepare(
    loaded: LoadedScenario,
    seed: int | None = None,
    dynamics: str | None = None,
    duration_s: float | None = None,
) -> World:
    """Every check a run makes before it flies (bounds, the aircraft and its files, rates, the
    world's geometry and files, the strategy's map, the weave, a start above the ground and
    clear of obstacles, the trim there), so the command line can refuse bad input before it
    writes anything. Returns the world."""
    check_run(loaded, duration_s)
    context = new_context(loaded, seed, dynamics)
    control_divider(context)
    scenario = loaded.scenario
    if context.dynamics != "jsbsim":
        _kinematic_checked(context.aircraft.gains_path)
    from sna.navigation import check_navigation, is_navigation

    check_navigation(loaded)
    if scenario.avoidance.strategy != "none" and all(is_navigation(s) for s in scenario.sensors):
        raise ScenarioError(
            f"{loaded.path}: avoidance.strategy: {scenario.avoidance.strategy!r} needs a "
            "sensor (a [[sensors]] table, or [sensor] in schema 1: what avoidance sees)"
        )
    _check_weave_and_crab(context)
    problem = start_problem(context)
    if problem is not None:
        raise ScenarioError(f"{loaded.path}: {problem}")
    if context.dynamics == "jsbsim":  # the aircraft files load and the start trims (~2 ms)
        backend, _ = build_backend(context)
        backend.close()
    check = STRATEGIES.get(scenario.avoidance.strategy).check
    if check is not None:
        check(context)  # e.g. the map strategies' obstacle matrix loads
    return context.world
