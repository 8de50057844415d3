"""The simulation loop (the only place that knows time) and the run's result.

One run: a validated :class:`~sna.scenario.Scenario` → dynamics backend trimmed at the initial
state → the loop steps the dynamics at ``sim.fdm_rate_hz`` and calls each part when it is due →
:class:`RunResult`. Parts never call the loop and never read a clock; observers (metrics, the
log) watch the same values but never feed back.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import json
import logging
import math
import platform
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np

from sna import __version__
from sna.autopilot.gains import AutopilotGains, load_gains, load_kinematic_twin
from sna.autopilot.laws import AutopilotLimits
from sna.autopilot.pilots import AutopilotPilot, KinematicPilot, Pilot
from sna.avoidance.adapted_path import AdaptedPathConfig, Advisory, Manoeuvre
from sna.avoidance.categories import CategoryTable, Direction
from sna.avoidance.detection import Detection, DetectionConfig
from sna.avoidance.strategy import (
    AdaptedPathStrategy,
    NoAvoidance,
    Strategy,
    events_to_json,
)
from sna.dynamics.interface import AircraftState, SurfaceCommand
from sna.errors import InputError, ScenarioError, SimulationDiverged, TrimError
from sna.guidance.path_follower import FollowerParams, PathFollower
from sna.guidance.scan import ScanParams, ScanWeave
from sna.limits import check_run
from sna.outputs import run_identity
from sna.paths.bezier import BezierPath
from sna.randomness import stream
from sna.scenario import LoadedScenario, Scenario
from sna.telemetry import EventLevel, GeoOrigin, PathKind, RunLogger, scene_obstacles
from sna.telemetry.frames import laser_mount_flu
from sna.world.build import build_world
from sna.world.separation import Separation
from sna.world.shapes import STATIC, World

__all__ = [
    "AIRCRAFT_RADIUS_M",
    "GROUND_CONTACT_HEIGHT_M",
    "TRACKING_SETTLE_S",
    "Outcome",
    "RunResult",
    "adapted_path_config",
    "aircraft_root",
    "build_backend",
    "build_strategy",
    "prepare",
    "run_id_of",
    "run_scenario",
    "versions",
]

GROUND_CONTACT_HEIGHT_M = 0.1
"""Height of the P 200's centre of gravity above its lowest structural point (CG z 0.016 m,
skid and nose contacts at z -0.08 m in aircraft/p200/p200.xml): the aircraft touches the ground
when its CG is this low (JSBSim's contact points then hold it up)."""

AIRCRAFT_RADIUS_M = 1.0
"""Half the P 200's 2 m wing span: an obstacle surface this close to the centre of gravity is
touched (outcome ``collision``)."""

COVERAGE_SAMPLE_HZ = 1.0
"""How often the scan coverage of the corridor ahead is evaluated for ``mean_scan_coverage``."""

TRACKING_SETTLE_S = 10.0
"""Tracking errors are counted from this time on (the first seconds join the path)."""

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
    min_terrain_clearance_m: float | None = None
    mean_scan_coverage: float | None = None
    rms_cross_track_m: float | None = None
    max_cross_track_m: float | None = None
    max_altitude_error_m: float | None = None
    dynamics: str = "jsbsim"
    detections: tuple[dict[str, Any], ...] = ()
    advisories: tuple[dict[str, Any], ...] = ()
    manoeuvres: tuple[dict[str, Any], ...] = ()
    extra_path_m: float | None = None
    rejoin_error_m: float | None = None
    versions: dict[str, str] = field(default_factory=versions)
    final_state: AircraftState | None = None
    message: str = ""
    run_id: str = ""
    """The run's identity (sna.outputs.run_identity), also in its log: they belong together."""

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
            "min_terrain_clearance_m": _finite_or_none(self.min_terrain_clearance_m),
            "collision": self.outcome is Outcome.COLLISION,
            "mean_scan_coverage": _finite_or_none(self.mean_scan_coverage),
            "rms_cross_track_m": _finite_or_none(self.rms_cross_track_m),
            "max_cross_track_m": _finite_or_none(self.max_cross_track_m),
            "max_altitude_error_m": _finite_or_none(self.max_altitude_error_m),
            "dynamics": self.dynamics,
            "detections": [dict(d) for d in self.detections],
            "advisories": [dict(a) for a in self.advisories],
            "manoeuvres": [dict(m) for m in self.manoeuvres],
            "extra_path_m": _finite_or_none(self.extra_path_m),
            "rejoin_error_m": _finite_or_none(self.rejoin_error_m),
            "message": self.message,
            "run_id": self.run_id,
            "versions": dict(self.versions),
        }

    def to_json_text(self) -> str:
        """``result.json``'s exact text (deterministic: same result, same bytes)."""
        return json.dumps(self.to_json(), indent=2, allow_nan=False) + "\n"


def _finite_or_none(value: float | None) -> float | None:
    if value is None or not math.isfinite(value):
        return None
    return round(float(value), 6)


def _wind_enu_mps(scenario: Scenario) -> tuple[float, float, float]:
    """The steady wind as an ENU vector (the scenario gives where it blows FROM)."""
    env = scenario.environment
    return (
        -env.wind_speed_mps * math.sin(env.wind_from_rad),
        -env.wind_speed_mps * math.cos(env.wind_from_rad),
        0.0,
    )


def aircraft_root(loaded: LoadedScenario) -> Path | None:
    """The scenario's ``aircraft.root`` (resolved against the scenario file), or None."""
    root = loaded.scenario.aircraft.root
    if root is None:
        return None
    path = Path(root)
    return path if path.is_absolute() else loaded.path.parent / path


def _gains(loaded: LoadedScenario) -> AutopilotGains:
    root = aircraft_root(loaded)
    model = loaded.scenario.aircraft.model
    return load_gains(None if root is None else root / model / "autopilot_gains.json")


def _twin(loaded: LoadedScenario) -> dict[str, float]:
    root = aircraft_root(loaded)
    model = loaded.scenario.aircraft.model
    return load_kinematic_twin(None if root is None else root / model / "autopilot_gains.json")


def build_backend(
    scenario: Scenario,
    seed: int,
    dynamics: str,
    gains: AutopilotGains,
    root: Path | None = None,
    twin: dict[str, float] | None = None,
) -> tuple[Any, Pilot]:
    """The dynamics backend, trimmed (JSBSim) or set (kinematic) at the initial state, and the
    pilot that flies it from guidance commands."""
    init = scenario.initial
    limits = AutopilotLimits(bank_limit_rad=math.radians(scenario.autopilot.bank_limit_deg))
    if dynamics == "kinematic":
        from sna.dynamics.kinematic import KinematicAircraft, KinematicParams

        params = KinematicParams(
            dt_s=1.0 / scenario.sim.kinematic_rate_hz,
            **(load_kinematic_twin() if twin is None else twin),
        )
        aircraft = KinematicAircraft(
            params,
            east_m=init.position_m[0],
            north_m=init.position_m[1],
            alt_msl_m=init.alt_msl_m,
            heading_rad=init.heading_rad,
            airspeed_mps=init.airspeed_mps,
            origin_alt_msl_m=scenario.origin.alt_msl_m,
            wind_enu_mps=_wind_enu_mps(scenario),
            battery_soc=scenario.aircraft.battery_soc,
        )
        return aircraft, KinematicPilot(gains, limits)

    from sna.dynamics.jsbsim_fdm import FdmConfig, JSBSimFDM, Turbulence

    config = FdmConfig(
        model=scenario.aircraft.model,
        aircraft_root=root,
        rate_hz=scenario.sim.fdm_rate_hz,
        payload_kg=scenario.aircraft.payload_kg,
        origin_lat_deg=scenario.origin.lat_deg,
        origin_lon_deg=scenario.origin.lon_deg,
        origin_alt_msl_m=scenario.origin.alt_msl_m,
        wind_from_rad=scenario.environment.wind_from_rad,
        wind_speed_mps=scenario.environment.wind_speed_mps,
        turbulence=Turbulence[scenario.environment.turbulence.upper()],
        seed=seed,
        battery_initial_soc=scenario.aircraft.battery_soc,
    )
    fdm = JSBSimFDM(config)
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
    return fdm, AutopilotPilot(gains, command, limits)


class _Metrics:
    """What the run measures as it goes (observers only): tracking errors after
    ``TRACKING_SETTLE_S`` at the control rate, truth separations every step, coverage."""

    __slots__ = (
        "coverage_n",
        "coverage_sum",
        "max_alt_m",
        "max_xt_m",
        "min_clearance_m",
        "min_separation_m",
        "n",
        "path_length_m",
        "rejoin_error_m",
        "sum_sq_m2",
    )

    def __init__(self) -> None:
        self.n = 0
        self.sum_sq_m2 = 0.0
        self.max_xt_m = 0.0
        self.max_alt_m = 0.0
        self.min_separation_m = math.inf
        self.min_clearance_m = math.inf
        self.coverage_n = 0
        self.coverage_sum = 0.0
        self.path_length_m = 0.0
        self.rejoin_error_m = math.nan

    def track(self, cross_track_m: float, alt_error_m: float) -> None:
        self.n += 1
        self.sum_sq_m2 += cross_track_m * cross_track_m
        self.max_xt_m = max(self.max_xt_m, abs(cross_track_m))
        self.max_alt_m = max(self.max_alt_m, abs(alt_error_m))

    def truth(self, separation_m: float, clearance_m: float) -> None:
        if separation_m < self.min_separation_m:
            self.min_separation_m = separation_m
        if clearance_m < self.min_clearance_m:
            self.min_clearance_m = clearance_m

    def coverage(self, fraction: float) -> None:
        self.coverage_n += 1
        self.coverage_sum += fraction

    def tracking(self) -> tuple[float | None, float | None, float | None]:
        if self.n == 0:
            return None, None, None
        return math.sqrt(self.sum_sq_m2 / self.n), self.max_xt_m, self.max_alt_m


def _control_divider(loaded: LoadedScenario, gains: AutopilotGains) -> int:
    ratio = loaded.scenario.sim.fdm_rate_hz / gains.control_rate_hz
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ScenarioError(
            f"{loaded.path}: sim.fdm_rate_hz: must be a multiple of the autopilot's control "
            f"rate {gains.control_rate_hz:g} Hz, got {loaded.scenario.sim.fdm_rate_hz:g}"
        )
    return round(ratio)


def _open_log(
    loaded: LoadedScenario, seed: int, log_path: Path, path: BezierPath, world: World, run_id: str
) -> Any:
    origin = loaded.scenario.origin
    sensor = loaded.scenario.sensor
    mount: dict[str, Any] = {}
    if sensor is not None:
        offset, quat = laser_mount_flu(
            sensor.mount_offset_m,
            math.radians(sensor.boresight_azimuth_deg),
            math.radians(sensor.boresight_elevation_deg),
        )
        mount = {
            "laser_offset_flu_m": offset,
            "laser_quat_flu": quat,
            "laser_max_range_m": sensor.max_range_m,
        }
    logger = RunLogger(
        log_path, origin=GeoOrigin(origin.lat_deg, origin.lon_deg, origin.alt_msl_m), **mount
    )
    logger.open(
        seed=seed,
        scenario_name=loaded.scenario.name,
        scenario_text=loaded.text,
        scenario_file_name=loaded.path.name,
        metadata={
            "run_id": run_id,
            **(
                {"scenario_overrides": json.dumps(dict(loaded.overrides), sort_keys=True)}
                if loaded.overrides
                else {}
            ),
        },
    )
    logger.log_path(0.0, "planned", PathKind.PLANNED, _path_points(path, loaded.scenario))
    if world.obstacles:
        logger.log_obstacles(0.0, scene_obstacles(world.obstacles, 0.0))
    return logger


def _path_points(path: BezierPath, scenario: Scenario) -> np.ndarray:
    """The path sampled every 10 m as ENU points at the commanded height."""
    points = path.polyline(10.0)
    up = np.full((len(points), 1), scenario.path.alt_msl_m - scenario.origin.alt_msl_m)
    return np.hstack([points, up])


def _laser(scenario: Scenario, seed: int, world: World) -> tuple[Any, Any] | None:
    """The laser range finder and the coverage tracker, or None without a ``[sensor]``."""
    spec = scenario.sensor
    if spec is None:
        return None
    from sna.sensing.coverage import DEFAULT_NEAR_M, CoverageTracker
    from sna.sensing.laser import LaserConfig, LaserRangeFinder
    from sna.world.raycast import Raycaster

    config = LaserConfig(
        rate_hz=spec.rate_hz,
        max_range_m=spec.max_range_m,
        noise_sigma_m=spec.noise_sigma_m,
        noise_clip_m=spec.noise_clip_m,
        dropout_probability=spec.dropout_probability,
        divergence_rad=spec.divergence_rad,
        mount_offset_body_m=spec.mount_offset_m,
        boresight_azimuth_rad=math.radians(spec.boresight_azimuth_deg),
        boresight_elevation_rad=math.radians(spec.boresight_elevation_deg),
    )
    laser = LaserRangeFinder(config, Raycaster(world), stream(seed, "laser"))
    if spec.max_range_m <= DEFAULT_NEAR_M:
        return laser, None  # the corridor starts beyond the laser's reach: no coverage (null)
    coverage = CoverageTracker(
        window_s=scenario.coverage.window_s,
        width_m=scenario.coverage.width_m,
        far_m=spec.max_range_m,
        max_range_m=spec.max_range_m,
    )
    return laser, coverage


def _map_grid(loaded: LoadedScenario, path: BezierPath, world: World) -> tuple[Any, Any]:
    """The mission grid and the known-obstacle cells for offline planning (the loaded
    obstacle matrix, or the obstacles flagged ``known`` rasterized; None when there are none)."""
    from sna.mapping.occupancy import GridSpec, load_obstacle_matrix

    spec = loaded.scenario.map
    if spec.obstacle_matrix is not None:
        matrix_path = Path(spec.obstacle_matrix)
        if not matrix_path.is_absolute():
            matrix_path = loaded.path.parent / matrix_path
        try:
            prior = load_obstacle_matrix(matrix_path)
        except InputError as error:
            raise ScenarioError(f"{loaded.path}: map.obstacle_matrix: {error}") from None
        ny, nx = prior.shape
        x0, y0 = spec.matrix_origin_en_m
        grid = GridSpec.from_area(x0, y0, x0 + nx * spec.cell_m, y0 + ny * spec.cell_m, spec.cell_m)
        return grid, prior
    from sna.avoidance.map_strategy import known_obstacle_matrix, mission_grid

    grid = mission_grid(path, spec.cell_m, spec.margin_m)
    if not any(o.known for o in world.obstacles):
        return grid, None
    flight_up_m = loaded.scenario.path.alt_msl_m - loaded.scenario.origin.alt_msl_m
    return grid, known_obstacle_matrix(world, grid, flight_up_m)


def adapted_path_config(scenario: Scenario) -> AdaptedPathConfig:
    """Section IV.A's configuration from the scenario's ``[avoidance]`` (Table 2 in degrees,
    converted here)."""
    spec = scenario.avoidance
    table = CategoryTable.from_degrees(
        near_m=spec.near_m,
        far_m=spec.far_m,
        drift_i_deg=spec.drift_i_deg,
        drift_ii_deg=spec.drift_ii_deg,
        drift_iii_deg=spec.drift_iii_deg,
        ra_time_to_go_s=spec.ra_time_to_go_s,
        ta_time_to_go_s=spec.ta_time_to_go_s,
    )
    return AdaptedPathConfig(
        table=table,
        detection=DetectionConfig(ground_ref_up_m=0.0),
        kappa_threshold_1pm=spec.kappa_threshold_1pm,
        default_side=Direction(spec.default_side),
        clearance_m=spec.clearance_m,
        pull_up_time_s=spec.pull_up_time_s,
        climb_rate_mps=spec.climb_rate_mps,
    )


def build_strategy(
    scenario: Scenario, path: BezierPath, loaded: LoadedScenario | None = None,
    world: World | None = None,
) -> Strategy:  # fmt: skip
    """The scenario's avoidance strategy around the planned ``path`` (the map strategies need
    ``loaded`` and ``world`` for their grid and the known obstacles)."""
    spec = scenario.avoidance
    if spec.strategy == "none":
        return NoAvoidance()
    adapted = adapted_path_config(scenario)
    table = adapted.table
    if spec.strategy == "adapted_path":
        return AdaptedPathStrategy(path, adapted)
    from sna.avoidance.map_strategy import (
        CombinedStrategy,
        DistanceTransformStrategy,
        MapStrategyConfig,
    )
    from sna.avoidance.replan import ReplanParams

    if loaded is None or world is None:
        raise ValueError(f"strategy {spec.strategy!r} needs the loaded scenario and the world")
    grid, prior = _map_grid(loaded, path, world)
    map_config = MapStrategyConfig(
        replan=ReplanParams(
            clearance_m=spec.clearance_m,
            saturation_m=scenario.map.saturation_m,
            danger_weight=scenario.map.danger_weight,
            speed_mps=scenario.path.airspeed_mps,
            bank_limit_rad=scenario.autopilot.bank_limit_rad,
        ),
        table=table,
        kappa_threshold_1pm=spec.kappa_threshold_1pm,
        default_side=Direction(spec.default_side),
    )
    if spec.strategy == "distance_transform":
        return DistanceTransformStrategy(path, grid, map_config, prior_occupied=prior)
    return CombinedStrategy(path, grid, adapted, map_config, prior_occupied=prior)


def prepare(
    loaded: LoadedScenario,
    seed: int | None = None,
    dynamics: str | None = None,
    duration_s: float | None = None,
) -> World:
    """Every check a run makes before it flies (bounds, rates, the world's geometry and files,
    a start above the ground, the trim at the initial state), so the command line can refuse
    bad input before it writes anything. Returns the world."""
    check_run(loaded, duration_s)
    gains = _gains(loaded)
    _control_divider(loaded, gains)
    scenario = loaded.scenario
    seed = scenario.seed if seed is None else seed
    dynamics = scenario.dynamics if dynamics is None else dynamics
    if dynamics != "jsbsim":
        _twin(loaded)
    if scenario.avoidance.strategy != "none" and scenario.sensor is None:
        raise ScenarioError(
            f"{loaded.path}: avoidance.strategy: {scenario.avoidance.strategy!r} needs a "
            "[sensor] (the laser is what avoidance sees)"
        )
    world = build_world(loaded, seed)
    if scenario.avoidance.strategy in ("distance_transform", "combined"):
        path = BezierPath.from_points(scenario.path.waypoints_m, scenario.path.construction)
        _map_grid(loaded, path, world)  # the obstacle matrix loads
    _check_start(loaded, seed, dynamics, gains, world)
    return world


def _check_start(
    loaded: LoadedScenario, seed: int, dynamics: str, gains: AutopilotGains, world: World
) -> None:
    """The start is above the ground and terrain (else the run would end in ground_impact at
    its first step: an input error), and JSBSim trims there (about 2 ms; a trim that does not
    exist is an input error with JSBSim's reason, not a crash or a ``diverged`` run)."""
    scenario = loaded.scenario
    init = scenario.initial
    up_m = init.alt_msl_m - scenario.origin.alt_msl_m
    height_m = Separation(world).height_above_ground_m((*init.position_m, up_m))
    if height_m <= GROUND_CONTACT_HEIGHT_M:
        raise ScenarioError(
            f"{loaded.path}: initial.alt_msl_m: the start is {height_m:.2f} m above the ground "
            f"or terrain below it, it must be more than {GROUND_CONTACT_HEIGHT_M} m"
        )
    if dynamics != "jsbsim":
        return
    try:  # also loads the aircraft files (one-line errors naming them)
        backend, _ = build_backend(scenario, seed, dynamics, gains, aircraft_root(loaded))
    except TrimError as error:
        raise ScenarioError(
            f"{loaded.path}: initial: the P 200 does not trim here: {error}"
        ) from None
    backend.close()


def run_id_of(
    loaded: LoadedScenario,
    seed: int | None = None,
    dynamics: str | None = None,
    duration_s: float | None = None,
) -> str:
    """The identity (sna.outputs.run_identity) of the run ``run_scenario`` makes with these
    arguments: what result.json's ``run_id`` and the log's metadata will say."""
    scenario = loaded.scenario
    return run_identity(
        loaded.text,
        loaded.overrides,
        scenario.seed if seed is None else seed,
        scenario.dynamics if dynamics is None else dynamics,
        scenario.sim.duration_s if duration_s is None else duration_s,
        versions(),
    )


def run_scenario(
    loaded: LoadedScenario,
    *,
    seed: int | None = None,
    duration_s: float | None = None,
    dynamics: str | None = None,
    log_path: Path | None = None,
) -> RunResult:
    """Fly ``loaded`` headless and return its result.

    ``seed``, ``duration_s`` and ``dynamics`` override the scenario's values. With ``log_path``
    the run is logged to that MCAP file (written as ``.part`` and renamed when finished); the
    log only observes, the flight is the same without it. A diverging model ends the run with
    outcome ``diverged``; what happens in flight never raises.

    Per dynamics step (``sim.fdm_rate_hz`` for JSBSim, ``sim.kinematic_rate_hz`` for the twin):
    step the backend; every ``divider``-th step run guidance (with the scan weave's course
    offset) and the pilot (the autopilot's 60 Hz for JSBSim, every step for the twin);
    take the laser samples due since the last step (exact sensor times, interpolated poses);
    check contact with the truth world (obstacles within ``AIRCRAFT_RADIUS_M``: collision;
    ground or terrain within ``GROUND_CONTACT_HEIGHT_M``: ground impact) and the goal.
    """
    scenario = loaded.scenario
    check_run(loaded, duration_s)
    seed = scenario.seed if seed is None else seed
    duration_s = scenario.sim.duration_s if duration_s is None else duration_s
    dynamics = scenario.dynamics if dynamics is None else dynamics
    run_id = run_id_of(loaded, seed, dynamics, duration_s)
    gains = _gains(loaded)
    if dynamics == "kinematic":  # guidance and the twin's pilot at the twin's own step
        divider, control_dt_s = 1, 1.0 / scenario.sim.kinematic_rate_hz
    else:
        divider, control_dt_s = _control_divider(loaded, gains), 1.0 / gains.control_rate_hz
    world = build_world(loaded, seed)
    weave = ScanWeave(
        ScanParams(
            math.radians(scenario.scan.amplitude_deg),
            scenario.scan.period_s,
            scenario.scan.enabled,
        )
    )
    goal_e, goal_n = scenario.path.waypoints_m[-1]
    goal_radius_m = scenario.path.goal_radius_m

    path = BezierPath.from_points(scenario.path.waypoints_m, scenario.path.construction)
    follower = PathFollower(
        path,
        FollowerParams(bank_limit_rad=math.radians(scenario.autopilot.bank_limit_deg)),
        alt_cmd_msl_m=scenario.path.alt_msl_m,
        airspeed_cmd_mps=scenario.path.airspeed_mps,
    )
    metrics = _Metrics()
    strategy = build_strategy(scenario, path, loaded, world)
    initial_path = getattr(strategy, "initial_path", path)  # the offline plan, if any
    if initial_path is not path:
        follower.swap(initial_path)
    events: list[Any] = []
    return_ids: dict[float, int | None] = {}  # truth, for evaluation: sample time -> obstacle id
    alt_offset_m = 0.0
    try:
        backend, pilot = build_backend(
            scenario,
            seed,
            dynamics,
            gains,
            aircraft_root(loaded),
            _twin(loaded) if dynamics == "kinematic" else None,
        )
    except SimulationDiverged as error:
        return _result(loaded, seed, dynamics, Outcome.DIVERGED, None, metrics, str(error))
    except TrimError as error:  # an input error (prepare() refuses it before a run)
        raise ScenarioError(
            f"{loaded.path}: initial: the P 200 does not trim here: {error}"
        ) from None

    separation = Separation(world)
    min_separation = separation.min_separation if world.obstacles else None
    clearance = separation.height_above_ground_m
    sensing = _laser(scenario, seed, world)
    laser, coverage = sensing if sensing is not None else (None, None)
    next_coverage_s = scenario.coverage.window_s if coverage is not None else math.inf
    scan_coverage = math.nan

    logger = _open_log(loaded, seed, log_path, path, world, run_id) if log_path else None
    moving = any(o.motion is not STATIC for o in world.obstacles)
    danger_map = getattr(strategy, "danger_map", None)
    logged_map_version = -1
    state = backend.state()
    guidance = follower.step(state, control_dt_s, course_offset_rad=weave.offset_rad(0.0))
    pilot.engage(state, guidance)
    command = pilot.command(state, guidance)
    n_steps = round(duration_s / backend.dt_s)
    outcome = Outcome.TIMEOUT
    message = ""
    try:
        for k in range(1, n_steps + 1):
            previous = state
            state = backend.step(command)
            t_s = state.t_s
            position = (state.east_m, state.north_m, state.up_m)
            metrics.path_length_m += math.dist(
                (previous.east_m, previous.north_m, previous.up_m), position
            )
            if k % divider == 0:
                decision = strategy.update(state)
                if decision.path is not None:
                    follower.swap(decision.path)
                    if logger is not None:
                        logger.log_path(
                            t_s, "adapted", PathKind.ADAPTED, _path_points(decision.path, scenario)
                        )
                alt_offset_m = decision.altitude_offset_m
                if decision.events:
                    _take_events(decision.events, events, metrics, path, state, logger)
                guidance = follower.step(
                    state, control_dt_s, course_offset_rad=weave.offset_rad(t_s)
                )
                command = pilot.command(state, guidance, alt_offset_m)
                if t_s >= TRACKING_SETTLE_S - 1e-9:
                    metrics.track(guidance.cross_track_m, guidance.alt_cmd_msl_m - state.alt_msl_m)
            if laser is not None:
                for sample, pose in laser.samples_with_poses_between(previous, state):
                    if coverage is not None:
                        coverage.add(sample)
                    if sample.range_m is not None:
                        return_ids[sample.t_s] = sample.truth_obstacle_id
                    strategy.on_sample(sample.perceived, pose)
                    if logger is not None:
                        logger.log_laser(
                            sample.t_s,
                            sample.range_m if sample.range_m is not None else math.nan,
                            sample.range_m is not None,
                            sample.point_enu_m,
                        )
                if t_s >= next_coverage_s:
                    next_coverage_s += 1.0 / COVERAGE_SAMPLE_HZ
                    scan_coverage = coverage.coverage(
                        t_s, (state.east_m, state.north_m), guidance.path_course_rad
                    )
                    metrics.coverage(scan_coverage)
            if (
                logger is not None
                and danger_map is not None
                and strategy.map_updates != logged_map_version  # type: ignore[attr-defined]
                and logger.due("grid", t_s)
            ):  # the danger map at its log rate, and only when the map changed
                logged_map_version = strategy.map_updates  # type: ignore[attr-defined]
                grid_now = danger_map()
                if grid_now is not None:
                    logger.log_danger_map(t_s, grid_now[0], grid_now[1], grid_now[2])
            if logger is not None:
                _log_step(
                    logger,
                    state,
                    guidance,
                    pilot,
                    weave.offset_rad(t_s),
                    alt_offset_m,
                    scan_coverage,
                )
                if moving and logger.due("moving", t_s):
                    logger.log_obstacles(t_s, scene_obstacles(world.obstacles, t_s))
            separation_m = min_separation(position, t_s)[0] if min_separation else math.inf
            clearance_m = clearance(position)
            metrics.truth(separation_m, clearance_m)
            if separation_m <= AIRCRAFT_RADIUS_M:
                outcome = Outcome.COLLISION
                break
            if clearance_m <= GROUND_CONTACT_HEIGHT_M:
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
    except BaseException:  # a bug or an interrupt: the .part stays as written (recoverable)
        if logger is not None:
            logger.abandon()
        raise
    _take_events(strategy.finish(state.t_s), events, metrics, path, state, logger)
    result = _result(loaded, seed, dynamics, outcome, state, metrics, message)
    result = _with_avoidance(result, events, return_ids, path, state, run_id)
    if logger is not None:
        logger.log_outcome(
            result.sim_time_s,
            outcome.value,
            {
                k: v
                for k, v in result.to_json().items()
                # the events are in the log already, one by one
                if k not in ("versions", "scenario", "detections", "advisories", "manoeuvres")
            },
            level=EventLevel.INFO if outcome is Outcome.REACHED_GOAL else EventLevel.WARNING,
        )
        logger.close()
    return result


def _take_events(
    new: tuple[Any, ...],
    events: list[Any],
    metrics: _Metrics,
    original: BezierPath,
    state: AircraftState,
    logger: Any,
) -> None:
    """Collect avoidance events; log them; a finished manoeuvre records how far from the
    original path the aircraft is at that moment (``rejoin_error_m``)."""
    for event in new:
        events.append(event)
        if isinstance(event, Manoeuvre):
            metrics.rejoin_error_m = original.closest_point(
                (state.east_m, state.north_m)
            ).distance_m
        if logger is None:
            continue
        if isinstance(event, Detection):
            logger.log_detection(
                event.t_s,
                event.category.value,
                event.range_m,
                direction=event.direction.value,
                obstacle=f"track {event.track_id}",
            )
        elif isinstance(event, Advisory):
            logger.log_advisory(event.t_s, f"{event.level.value}, range {event.range_m:.1f} m")
        elif isinstance(event, Manoeuvre):
            category = "" if event.category is None else f" category {event.category.value}"
            logger.log_manoeuvre(
                state.t_s,
                "end",
                f"{event.kind.value}{category} {event.direction.value} "
                f"{event.drift_deg:.1f} deg, {event.t_start_s:.2f}-{event.t_end_s:.2f} s",
            )


def _with_avoidance(
    result: RunResult,
    events: list[Any],
    return_ids: dict[float, int | None],
    original: BezierPath,
    state: AircraftState,
    run_id: str = "",
) -> RunResult:
    """The result with the avoidance events (detections carry the truth obstacle id of their
    sample, for evaluation) and the path figures against the original path."""
    grouped = events_to_json(events)
    detection_events = [e for e in events if isinstance(e, Detection)]
    for detection, event in zip(grouped["detections"], detection_events, strict=True):
        detection["obstacle_id"] = return_ids.get(event.t_s)
    # the part of the original path the flight covered: up to the final position's closest
    # point (a run ends within the goal radius, short of the path's end)
    flown_on_original_m = original.closest_point((state.east_m, state.north_m)).s_m
    return dataclasses.replace(
        result,
        detections=tuple(grouped["detections"]),
        advisories=tuple(grouped["advisories"]),
        manoeuvres=tuple(grouped["manoeuvres"]),
        extra_path_m=result.path_length_m - flown_on_original_m,
        run_id=run_id,
    )


def _log_step(
    logger: Any,
    state: AircraftState,
    guidance: Any,
    pilot: Pilot,
    course_offset_rad: float,
    alt_offset_m: float,
    scan_coverage: float,
) -> None:
    logger.log_state(
        state,
        cmd_roll_rad=pilot.bank_cmd_rad,
        cmd_pitch_rad=pilot.pitch_cmd_rad,
        cmd_course_rad=guidance.course_cmd_rad,
        cmd_alt_msl_m=guidance.alt_cmd_msl_m,
        cmd_airspeed_mps=guidance.airspeed_cmd_mps,
        cross_track_m=guidance.cross_track_m,
        alt_error_m=state.alt_msl_m - guidance.alt_cmd_msl_m,
        airspeed_error_mps=state.airspeed_mps - guidance.airspeed_cmd_mps,
        along_track_m=guidance.along_track_m,
        course_offset_rad=course_offset_rad,
        alt_offset_m=alt_offset_m,
        scan_coverage=scan_coverage,
    )


def _result(
    loaded: LoadedScenario,
    seed: int,
    dynamics: str,
    outcome: Outcome,
    state: AircraftState | None,
    metrics: _Metrics,
    message: str,
) -> RunResult:
    rms, max_xt, max_alt = metrics.tracking()
    finite = state is not None and state.is_finite()
    return RunResult(
        scenario=loaded.scenario.name,
        seed=seed,
        outcome=outcome,
        sim_time_s=state.t_s if state is not None else 0.0,
        path_length_m=metrics.path_length_m,
        energy_used_wh=state.energy_used_wh if finite else math.nan,
        min_separation_m=(
            metrics.min_separation_m if math.isfinite(metrics.min_separation_m) else None
        ),
        min_terrain_clearance_m=metrics.min_clearance_m,
        mean_scan_coverage=(
            metrics.coverage_sum / metrics.coverage_n if metrics.coverage_n else None
        ),
        rms_cross_track_m=rms,
        max_cross_track_m=max_xt,
        max_altitude_error_m=max_alt,
        dynamics=dynamics,
        rejoin_error_m=metrics.rejoin_error_m,
        final_state=state,
        message=message,
    )
