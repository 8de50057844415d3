"""The simulation loop: the only place that knows time.

One run: a validated scenario → :func:`sna.sim.build.new_context` (aircraft, world, planned
path) → the parts from their sections (registries) → a :class:`RateTable` built once →
:func:`run_scenario` walks it in simulated time → :class:`~sna.sim.result.RunResult`.

The rate table (one row per task, in the order they run within a dynamics step):

====================  =================================================================
dynamics              every step (``sim.fdm_rate_hz``; the twin: ``sim.kinematic_rate_hz``)
navigation            every step, ``[estimation] mode = "estimated"`` only: the navigation
                      sensors into the filter, whose estimate is ``perceived`` (else the truth)
guidance and pilot    every ``divider``-th step (the autopilot's 60 Hz; the twin: every step)
sensor ``<id>``       every step: the samples due in it at the sensor's own rate, exact times
coverage              every step, evaluated at 1 Hz of simulated time once a window is full
truth                 every step: separation, clearance, collision, ground, goal, battery
observers             every step: each keeps its own rates (the log its topics')
====================  =================================================================

Parts never call the loop and never read a clock; observers never feed back.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sna.encounters.metrics import EncounterObserver
from sna.encounters.model import draw_encounter
from sna.errors import SimulationDiverged
from sna.guidance.path_follower import FollowerParams, PathFollower
from sna.limits import check_run
from sna.navigation import build_navigation
from sna.scenario import LoadedScenario
from sna.sim.build import (
    BuildContext,
    build_backend,
    build_sensors,
    build_strategy,
    build_weave,
    control_divider,
    new_context,
    run_id_of,
    start_problem,
)
from sna.sim.observers import LogObserver, MetricsObserver, Observer
from sna.sim.result import Outcome, RunResult, versions
from sna.world.separation import Separation
from sna.world.separation_watch import SeparationWatch

if TYPE_CHECKING:
    from sna.sensing.base import Sensor

__all__ = [
    "AIRCRAFT_RADIUS_M",
    "COVERAGE_SAMPLE_HZ",
    "GOAL_PROGRESS",
    "GROUND_CONTACT_HEIGHT_M",
    "Flight",
    "RateTable",
    "Task",
    "run_scenario",
]

GROUND_CONTACT_HEIGHT_M = 0.1
"""Height of the P 200's centre of gravity above its lowest structural point (CG z 0.016 m,
skid and nose contacts at z -0.08 m in aircraft/p200/p200.xml): the aircraft touches the ground
when its CG is this low (JSBSim's contact points then hold it up)."""

AIRCRAFT_RADIUS_M = 1.0
"""Half the P 200's 2 m wing span: an obstacle surface this close to the centre of gravity is
touched (outcome ``collision``)."""

GOAL_PROGRESS = 0.95
"""Fraction of the planned path's length to be flown before the goal counts."""

COVERAGE_SAMPLE_HZ = 1.0
"""How often the scan coverage of the corridor ahead is evaluated for ``mean_scan_coverage``."""


@dataclass(frozen=True, slots=True)
class Task:
    """One row of the rate table: ``run()`` every ``every`` dynamics steps."""

    name: str
    every: int
    run: Callable[[], None]


class RateTable:
    """The loop's schedule, built once: for each step phase, the tasks due, in table order."""

    def __init__(self, tasks: Sequence[Task]) -> None:
        self.tasks = tuple(tasks)
        self.cycle = math.lcm(*(t.every for t in self.tasks)) if self.tasks else 1
        self._phases = tuple(
            tuple(t.run for t in self.tasks if k % t.every == 0) for k in range(self.cycle)
        )

    def due(self, k: int) -> tuple[Callable[[], None], ...]:
        """The tasks of dynamics step ``k`` (1 is the first step after t = 0)."""
        return self._phases[k % self.cycle]

    @property
    def phases(self) -> tuple[tuple[Callable[[], None], ...], ...]:
        """The tasks of each step phase: ``phases[k % cycle]`` is :meth:`due` of step ``k``."""
        return self._phases

    def rows(self) -> list[tuple[str, int]]:
        """(name, every) per task, for documentation and tests."""
        return [(t.name, t.every) for t in self.tasks]


class Flight:
    """The mutable state of one run, and the tasks of its rate table as methods."""

    def __init__(self, context: BuildContext, backend: Any, pilot: Any) -> None:
        scenario = context.scenario
        self.context = context
        self.path = context.path
        self.flight_up_m = scenario.path.alt_msl_m - scenario.origin.alt_msl_m
        self.backend, self.pilot = backend, pilot
        self._backend_step = backend.step
        self.divider = control_divider(context)
        self.control_dt_s = (
            1.0 / scenario.sim.kinematic_rate_hz
            if context.dynamics == "kinematic"
            else 1.0 / context.gains.control_rate_hz
        )
        self.weave = build_weave(context)
        self.follower = PathFollower(
            self.path,
            FollowerParams(bank_limit_rad=scenario.autopilot.bank_limit_rad),
            alt_cmd_msl_m=scenario.path.alt_msl_m,
            airspeed_cmd_mps=scenario.path.airspeed_mps,
        )
        self.strategy = build_strategy(context)
        self.navigation = build_navigation(context)  # None in truth mode
        self.sensors: tuple[Sensor, ...] = ()
        self.observers: tuple[Observer, ...] = ()
        self.alt_offset_m = 0.0
        self.control_step = False
        self.clearance_m = math.inf
        self.separation_floor_m = math.inf
        self._separation_m: float | None = math.inf  # see separation_m
        self._truth_point = (0.0, 0.0, 0.0, 0.0)
        self.scan_coverage = math.nan
        self.coverage_updated = False
        self.outcome: Outcome | None = None
        self.message = ""

    def start(self, sensors: tuple[Sensor, ...], observers: tuple[Observer, ...]) -> None:
        """Engage the pilot on the first guidance command and build the truth checks."""
        self.sensors, self.observers = sensors, observers
        self._on_steps = tuple(observer.on_step for observer in observers)
        initial = self.strategy.initial_path  # an offline plan, if any
        if initial is not None and initial is not self.path:
            self.follower.swap(initial)
        world = self.context.world
        separation = Separation(world)
        self._watch = SeparationWatch(separation) if world.obstacles else None
        self._clearance = separation.height_above_ground_m
        self._goal = self.context.scenario.path.waypoints_m[-1]
        self._goal_radius_m = self.context.scenario.path.goal_radius_m
        self._coverage = _coverage_tracker(self.context, sensors)
        self._next_coverage_s = (
            self.context.scenario.coverage.window_s if self._coverage is not None else math.inf
        )
        self.state = self.previous = self.backend.state()
        # what guidance, the pilot and the strategy read: the truth, or the estimate of it
        nav = self.navigation
        self.perceived = self.state if nav is None else nav.start(self.state)
        self.on_sample = (
            self.strategy.on_sample if nav is None else nav.placing(self.strategy.on_sample)
        )
        self.guidance = self._guide(None)
        self.pilot.engage(self.perceived, self.guidance)
        self.command = self.pilot.command(self.perceived, self.guidance)
        for observer in observers:
            observer.on_start(self)

    def rate_table(self) -> RateTable:
        tasks = [] if self.navigation is None else [Task("navigation", 1, self.navigate)]
        tasks += [Task("guidance_and_pilot", self.divider, self.control)]
        tasks += [Task(f"sensor {s.id}", 1, self._sensor_task(s)) for s in self.sensors]
        if self._coverage is not None:
            tasks.append(Task("coverage", 1, self.coverage))
        tasks += [Task("truth", 1, self.truth), Task("observers", 1, self.observe)]
        return RateTable(tasks)

    def advance(self) -> None:
        """The dynamics task: one step of the backend under the current command."""
        self.previous = self.state
        self.state = self.perceived = self._backend_step(self.command)
        self.control_step = False
        self.coverage_updated = False

    def navigate(self) -> None:
        """Estimated mode: the navigation sensors of the step into the filter."""
        assert self.navigation is not None  # the task is in the table in estimated mode only
        self.perceived = self.navigation.update(self.previous, self.state)

    def control(self) -> None:
        """The strategy's decision, then guidance (with the scan weave) and the pilot."""
        state = self.perceived
        decision = self.strategy.update(state)
        if decision.path is not None:
            self.follower.swap(decision.path)
            for observer in self.observers:
                observer.on_path(self, decision.path)
        self.alt_offset_m = decision.altitude_offset_m
        if decision.events:
            self._events(decision.events)
        self.guidance = self._guide(self.guidance)
        self.command = self.pilot.command(state, self.guidance, self.alt_offset_m)
        self.control_step = True

    def _guide(self, previous: Any) -> Any:
        """One guidance step with the weave's three terms (:meth:`WeaveFlight.terms`,
        measured against the path course of the ``previous`` guidance step)."""
        state = self.perceived
        course = state.heading_rad if previous is None else previous.path_course_rad
        offset, bank, bias = self.weave.terms(
            state.t_s, state.airspeed_mps, state.groundspeed_mps, state.heading_rad, course
        )
        return self.follower.step(
            state,
            self.control_dt_s,
            course_offset_rad=offset,
            bank_offset_rad=bank,
            cross_track_bias_m=bias,
        )

    def _sensor_task(self, sensor: Sensor) -> Callable[[], None]:
        def sense() -> None:
            batch = sensor.samples_between(self.previous, self.state)
            if not batch.samples:
                return
            on_sample = self.on_sample
            coverage = self._coverage if sensor.mount is not None else None  # beams only
            for sample, pose in zip(batch.samples, batch.poses, strict=True):
                if coverage is not None:
                    coverage.add(sample)
                on_sample(sample.perceived, pose)
            for observer in self.observers:
                observer.on_samples(self, batch)

        return sense

    def coverage(self) -> None:
        """The corridor coverage of the beams, at 1 Hz once the first window is full."""
        state = self.state
        if state.t_s >= self._next_coverage_s:
            self._next_coverage_s += 1.0 / COVERAGE_SAMPLE_HZ
            self.scan_coverage = self._coverage.coverage(
                state.t_s, (state.east_m, state.north_m), self.guidance.path_course_rad
            )
            self.coverage_updated = True

    def truth(self) -> None:
        """Contact with the truth world, the goal and the battery decide the outcome."""
        state = self.state
        x, y, z = position = (state.east_m, state.north_m, state.up_m)
        floor = self.separation_floor_m
        watch = self._watch
        if watch is not None:  # the exact separation only where its floor does not decide
            t_s = state.t_s
            self._truth_point = (x, y, z, t_s)
            self._separation_m = None
            floor = self.separation_floor_m = watch.floor_m(x, y, z, t_s)
        clearance = self.clearance_m = self._clearance(position)
        goal_e, goal_n = self._goal
        if not floor > AIRCRAFT_RADIUS_M and self.separation_m <= AIRCRAFT_RADIUS_M:
            self.outcome = Outcome.COLLISION
        elif clearance <= GROUND_CONTACT_HEIGHT_M:
            self.outcome = Outcome.GROUND_IMPACT
        elif math.hypot(x - goal_e, y - goal_n) <= self._goal_radius_m and self._path_flown(state):
            self.outcome = Outcome.REACHED_GOAL
        elif state.battery_soc <= 0.0:
            self.outcome = Outcome.BATTERY_EMPTY

    @property
    def separation_m(self) -> float:
        """The truth separation of the step (m; :meth:`Separation.min_separation`, inf without
        obstacles), computed when first read: :attr:`separation_floor_m` is a lower bound of it
        (:class:`~sna.world.separation_watch.SeparationWatch`), enough to decide most steps."""
        s = self._separation_m
        if s is None:
            assert self._watch is not None  # None only when the watch is
            s = self._separation_m = self._watch.exact_m(*self._truth_point)
        return s

    def _path_flown(self, state: Any) -> bool:
        """The goal counts only once the path has been flown: the closest point on the planned
        path at least ``GOAL_PROGRESS`` of its length along (a path that ends near its start
        is not reached at t = 0)."""
        s_m = self.path.closest_point((state.east_m, state.north_m)).s_m
        return s_m >= GOAL_PROGRESS * self.path.length_m

    def observe(self) -> None:
        for on_step in self._on_steps:
            on_step(self)

    def _events(self, events: tuple[Any, ...]) -> None:
        for observer in self.observers:
            observer.on_events(self, events)

    def finish(self, run_id: str) -> RunResult:
        """Close the strategy's open records; the observers fill in the result (the log's
        outcome record carries the same ``run_id`` as result.json)."""
        self._events(self.strategy.finish(self.state.t_s))
        result = _bare_result(self.context, self.outcome or Outcome.TIMEOUT, self.state.t_s)
        result = _with(result, final_state=self.state, message=self.message, run_id=run_id)
        for observer in self.observers:
            result = observer.on_finish(self, result)
        return result


def _coverage_tracker(context: BuildContext, sensors: tuple[Sensor, ...]) -> Any:
    """The scan coverage of the range sensors' beams (None without one)."""
    mounts = [s.mount for s in sensors if s.mount is not None]
    if not mounts:
        return None
    from sna.sensing.coverage import DEFAULT_NEAR_M, CoverageTracker

    spec = context.scenario.coverage
    far = max(m.max_range_m for m in mounts)
    if far <= DEFAULT_NEAR_M:
        return None  # the 150 m-and-beyond corridor is out of reach: the metric does not apply
    # room for every segment of the window (the laser's 200 Hz at least; fans and scanners more)
    rate_hz = max(200.0, sum(getattr(s, "samples_per_s", 0.0) for s in sensors))
    return CoverageTracker(
        window_s=spec.window_s,
        width_m=spec.width_m,
        far_m=far,
        max_range_m=far,
        capacity=math.ceil(spec.window_s * rate_hz) + 1,
    )


def _bare_result(context: BuildContext, outcome: Outcome, t_s: float) -> RunResult:
    return RunResult(
        scenario=context.scenario.name,
        seed=context.seed,
        outcome=outcome,
        sim_time_s=t_s,
        path_length_m=0.0,
        energy_used_wh=math.nan,
        min_separation_m=None,
        dynamics=context.dynamics,
        versions=versions(),
    )


def _with(result: RunResult, **fields: Any) -> RunResult:
    import dataclasses

    return dataclasses.replace(result, **fields)


def run_scenario(
    loaded: LoadedScenario,
    *,
    seed: int | None = None,
    duration_s: float | None = None,
    dynamics: str | None = None,
    log_path: Path | None = None,
    observers: Sequence[Observer] = (),
    live: Any = None,
) -> RunResult:
    """Fly ``loaded`` headless and return its result.

    ``seed``, ``duration_s`` and ``dynamics`` override the scenario's values. With ``log_path``
    the run is logged to that MCAP file (written as ``.part`` and renamed when finished);
    ``observers`` are more observers after the metrics and the log; ``live`` (a
    :class:`sna.telemetry.live.LiveStream`, with ``log_path``) streams what the log writes, as
    it is written. Observers only watch: the
    flight is the same without them. A diverging model ends the run with outcome ``diverged``;
    what happens in flight never raises.
    """
    check_run(loaded, duration_s)
    context = new_context(loaded, seed, dynamics)
    duration_s = loaded.scenario.sim.duration_s if duration_s is None else duration_s
    run_id = run_id_of(loaded, context.seed, context.dynamics, duration_s)
    problem = start_problem(context)
    if problem is not None:  # a campaign draw put an obstacle on the start: not flown
        bare = _bare_result(context, Outcome.INVALID_START, 0.0)
        draw = draw_encounter(context.scenario, context.seed)
        encounter = None if draw is None else draw.to_json()
        return _with(bare, message=problem, run_id=run_id, encounter=encounter)
    metrics = MetricsObserver()
    try:
        flight = Flight(context, *build_backend(context))
    except SimulationDiverged as error:
        bare = _bare_result(context, Outcome.DIVERGED, 0.0)
        return _with(bare, message=str(error), run_id=run_id)
    chain: list[Observer] = [metrics, EncounterObserver()]
    if log_path is not None:
        chain.append(LogObserver(log_path, live, run_id))
    if flight.navigation is not None:
        from sna.navigation.observer import NavigationObserver

        chain.append(NavigationObserver(flight.navigation))
    flight.start(build_sensors(context), (*chain, *observers))
    table = flight.rate_table()
    advance, phases, cycle = flight.advance, table.phases, table.cycle
    try:
        for k in range(1, round(duration_s / flight.backend.dt_s) + 1):
            advance()
            for task in phases[k % cycle]:  # table.due(k), without its call
                task()
            if flight.outcome is not None:
                break
    except SimulationDiverged as error:
        flight.outcome, flight.message = Outcome.DIVERGED, str(error)
    except BaseException:  # a bug or an interrupt: the log's .part stays as written
        for observer in flight.observers:
            observer.on_abort(flight)
        raise
    return flight.finish(run_id)
