"""Scenario files: the schema, strict loading, and the JSON Schema export.

A scenario is a TOML file (read with the stdlib ``tomllib``) with a ``schema_version``. The schema
is defined here, in one module, as frozen pydantic models in strict mode: unknown keys, missing
required keys, wrong types, NaN/inf and out-of-range values are errors. Every problem becomes one
line naming the file and the dotted path of the field::

    scenarios/x.toml: aircraft.payload_kg: must be between 0 and 1, got 1.5

Units live in the key names (``_m``, ``_mps``, ``_deg``, ``_s``, ``_hz``, ``_kg``). Degrees appear
only here, where people type them; every ``*_deg`` field has a ``*_rad`` property, and the rest of
sna reads only the radian values.

Frames: positions are in the scenario's local ENU frame (x east, y north, metres) about the
``[origin]``; headings and wind directions are compass angles (clockwise from north).
"""

from __future__ import annotations

import itertools
import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import pydantic
from pydantic import BaseModel, Field, TypeAdapter

from sna.avoidance.baseline_sections import BandsSection, MvpSection, VfhSection
from sna.config import ConfigModel, Vec2, Vec3, as_tuple
from sna.errors import ScenarioError
from sna.limits import (
    MAX_DURATION_S,
    MAX_SCENARIO_BYTES,
    MAX_TRACK_POINTS,
    MAX_WAYPOINTS,
    check_toml_text,
)
from sna.navigation.estimation import EstimationSection
from sna.registry import DYNAMICS, SENSORS, STRATEGIES, Registry
from sna.sensing.laser import LaserSpec

__all__ = [
    "SCHEMA_VERSION",
    "AircraftSection",
    "AutopilotSection",
    "AvoidanceSection",
    "BoxObstacle",
    "CoverageSection",
    "CylinderObstacle",
    "EnvironmentSection",
    "ForestSection",
    "InitialSection",
    "LoadedScenario",
    "MapSection",
    "OriginSection",
    "PathSection",
    "ScanSection",
    "Scenario",
    "SensorSection",
    "SimSection",
    "SphereObstacle",
    "TerrainSection",
    "json_schema",
    "load_scenario",
    "parse_scenario",
    "upgrade_hint",
]

SCHEMA_VERSION = 2
"""The current format: sensors in a ``[[sensors]]`` array. Files of schema_version 1 (one
``[sensor]`` table, the laser) still load unchanged and mean the same run."""


_Section = ConfigModel


def _one_of(kinds: Sequence[str]) -> str:
    """``'a', 'b' or 'c'``, as pydantic words a literal's choices."""
    quoted = [repr(k) for k in kinds]
    return quoted[0] if len(quoted) == 1 else f"{', '.join(quoted[:-1])} or {quoted[-1]}"


def _registered(registry: Registry[Any], value: str) -> str:
    """A name that must be a kind of ``registry`` (the schema's enum comes from it)."""
    if value not in registry:
        raise ValueError(f"must be one of {_one_of(registry.kinds())}, got {value!r}")
    return value


class OriginSection(_Section):
    """Where the local ENU frame sits on the Earth (used for the Map panel and JSBSim's ICs).

    The default is Braunschweig-Wolfsburg airport (EDVE), home of the P 200.
    """

    lat_deg: float = Field(52.3192, ge=-85.0, le=85.0, description="geodetic latitude")
    lon_deg: float = Field(10.5562, ge=-180.0, le=180.0, description="longitude")
    alt_msl_m: float = Field(
        0.0, ge=-400.0, le=6000.0, description="height of the ENU origin (the ground) above MSL"
    )

    @property
    def lat_rad(self) -> float:
        return math.radians(self.lat_deg)

    @property
    def lon_rad(self) -> float:
        return math.radians(self.lon_deg)


class SimSection(_Section):
    """Simulation timing."""

    duration_s: float = Field(600.0, gt=0.0, le=MAX_DURATION_S, description="simulated time limit")
    fdm_rate_hz: float = Field(
        120.0, ge=60.0, le=1000.0, description="JSBSim integration rate (a multiple of 60 Hz)"
    )
    kinematic_rate_hz: float = Field(
        20.0,
        ge=10.0,
        le=240.0,
        description="the kinematic twin's step and guidance rate (its turns are exact arcs)",
    )


class AutopilotSection(_Section):
    """Limits of the autopilot (the gains come from aircraft/p200/autopilot_gains.json)."""

    bank_limit_deg: float = Field(35.0, ge=10.0, le=60.0, description="largest commanded bank")

    @property
    def bank_limit_rad(self) -> float:
        return math.radians(self.bank_limit_deg)


class AircraftSection(_Section):
    """The airframe and its loading."""

    model: str = Field(
        "p200",
        pattern=r"^[A-Za-z][A-Za-z0-9_-]*$",
        description="an aircraft folder under the aircraft root (with its manifest.toml)",
    )
    root: str | None = Field(
        None,
        description="folder holding the aircraft model folders (relative to the scenario "
        "file); default: the repository's aircraft/",
    )
    payload_kg: float = Field(0.5, ge=0.0, le=1.0, description="payload point mass (P 200: 0-1 kg)")
    battery_soc: float = Field(1.0, gt=0.0, le=1.0, description="initial battery state of charge")


class InitialSection(_Section):
    """The aircraft's state at t = 0: trimmed in level flight at this point, for the wind."""

    position_m: Vec2 = Field(description="ENU (east, north) position")
    alt_msl_m: float = Field(ge=-400.0, le=6000.0, description="altitude above MSL")
    heading_deg: float = Field(
        ge=-360.0, le=360.0, description="course over ground (the nose crabs into the wind)"
    )
    airspeed_mps: float = Field(20.0, ge=13.0, le=28.0, description="true airspeed")

    @property
    def heading_rad(self) -> float:
        return math.radians(self.heading_deg)


class PathSection(_Section):
    """The planned flight path: the paper's predefined points d_0 ... d_m (section IV.A)."""

    waypoints_m: list[Vec2] = Field(
        min_length=2,
        max_length=MAX_WAYPOINTS,
        description="ENU (east, north) points d_0 (start) ... d_m (end)",
    )
    construction: Literal["bspline", "interpolate"] = Field(
        "bspline",
        description="bspline: the paper's eq. (2), pulled toward the interior points; "
        "interpolate: passes through every point",
    )
    alt_msl_m: float = Field(ge=-400.0, le=6000.0, description="commanded altitude above MSL")
    airspeed_mps: float = Field(20.0, ge=13.0, le=28.0, description="commanded true airspeed")
    goal_radius_m: float = Field(
        30.0, gt=0.0, le=1000.0, description="reached_goal within this distance of the end"
    )

    @pydantic.field_validator("waypoints_m")
    @classmethod
    def _distinct_neighbours(cls, points: list[tuple[float, float]]) -> list[tuple[float, float]]:
        for i in range(1, len(points)):
            if math.dist(points[i - 1], points[i]) < 1.0:
                raise ValueError(f"points {i - 1} and {i} are less than 1 m apart")
        return points


class EnvironmentSection(_Section):
    """Wind and turbulence, through JSBSim's own atmosphere models."""

    wind_speed_mps: float = Field(0.0, ge=0.0, le=15.0, description="steady wind speed")
    wind_from_deg: float = Field(
        0.0, ge=0.0, le=360.0, description="compass direction the wind blows FROM"
    )
    turbulence: Literal["none", "light", "moderate", "severe"] = Field(
        "none", description="MIL-F-8785C / Tustin turbulence severity"
    )

    @property
    def wind_from_rad(self) -> float:
        return math.radians(self.wind_from_deg)


class _Motion(_Section):
    """How an obstacle moves (the paper's dynamic obstacles; another aircraft is one of them).
    Give at most one of: a constant ENU velocity, or a timed track of positions."""

    velocity_enu_mps: Vec3 | None = Field(
        None, description="constant velocity of the reference point (the position is at t = 0)"
    )
    track_times_s: list[float] | None = Field(
        None,
        min_length=2,
        max_length=MAX_TRACK_POINTS,
        description="times of the track points, strictly increasing",
    )
    track_positions_enu_m: list[Vec3] | None = Field(
        None,
        max_length=MAX_TRACK_POINTS,
        description="reference point at each track time (held before and after)",
    )

    @pydantic.model_validator(mode="after")
    def _one_motion(self) -> _Motion:
        track = (self.track_times_s is None, self.track_positions_enu_m is None)
        if track[0] != track[1]:
            raise ValueError("track_times_s and track_positions_enu_m go together")
        if self.velocity_enu_mps is not None and not track[0]:
            raise ValueError("give velocity_enu_mps or a track, not both")
        if self.track_times_s is not None:
            times = self.track_times_s
            if any(b <= a for a, b in itertools.pairwise(times)):
                raise ValueError("track_times_s must be strictly increasing")
            if len(times) != len(self.track_positions_enu_m or ()):
                raise ValueError("track_times_s and track_positions_enu_m differ in length")
        return self


class CylinderObstacle(_Motion):
    """A vertical cylinder: a tower, a tree."""

    kind: Literal["cylinder"]
    id: int = Field(ge=0, description="ground truth for evaluation only")
    known: bool = Field(False, description="known before take-off (offline planning)")
    adsb: bool = Field(False, description="broadcasts its position by ADS-B (adsb sensors)")
    centre_en_m: Vec2 = Field(description="ENU (east, north) of the axis")
    radius_m: float = Field(gt=0.0, le=1000.0)
    height_m: float = Field(gt=0.0, le=2000.0)
    base_up_m: float = Field(0.0, ge=-500.0, le=2000.0, description="base height above the datum")


class BoxObstacle(_Motion):
    """A box (a building), rotated about the vertical."""

    kind: Literal["box"]
    id: int = Field(ge=0)
    known: bool = False
    adsb: bool = Field(False, description="broadcasts its position by ADS-B")
    centre_enu_m: Vec3 = Field(description="ENU centre of the box")
    size_m: Vec3 = Field(description="lengths along its own x (east at yaw 0), y, z")
    yaw_deg: float = Field(0.0, ge=-360.0, le=360.0, description="counter-clockwise from east")

    @pydantic.field_validator("size_m")
    @classmethod
    def _positive_size(cls, size: tuple[float, float, float]) -> tuple[float, float, float]:
        if min(size) <= 0.0:
            raise ValueError(f"every size must be > 0, got {list(size)}")
        return size

    @property
    def yaw_rad(self) -> float:
        return math.radians(self.yaw_deg)


class SphereObstacle(_Motion):
    """A sphere (a balloon; a small aircraft as a moving obstacle)."""

    kind: Literal["sphere"]
    id: int = Field(ge=0)
    known: bool = False
    adsb: bool = Field(False, description="broadcasts its position by ADS-B")
    centre_enu_m: Vec3 = Field(description="ENU centre")
    radius_m: float = Field(gt=0.0, le=1000.0)


Obstacle = Annotated[
    Union[CylinderObstacle, BoxObstacle, SphereObstacle],  # noqa: UP007
    Field(discriminator="kind"),
]


class ForestSection(_Section):
    """Trees (vertical cylinders) scattered over an area at random from the seed (the named
    stream ``"forest"``), in addition to ``[[obstacles]]``: what campaigns vary."""

    count: int = Field(ge=0, le=100000, description="how many trees")
    area_min_en_m: Vec2 = Field(description="ENU (east, north) corner of the area")
    area_max_en_m: Vec2 = Field(description="opposite corner")
    radius_min_m: float = Field(2.0, gt=0.0, le=100.0)
    radius_max_m: float = Field(6.0, gt=0.0, le=100.0)
    height_m: float = Field(150.0, gt=0.0, le=2000.0, description="taller than the flight")
    keep_clear_m: float = Field(
        100.0, ge=0.0, le=10000.0, description="no tree this close to the initial position"
    )
    first_id: int = Field(1000, ge=0, description="ids first_id, first_id + 1, ...")
    known: bool = Field(False, description="known before take-off")

    @pydantic.model_validator(mode="after")
    def _ordered(self) -> ForestSection:
        (x0, y0), (x1, y1) = self.area_min_en_m, self.area_max_en_m
        if not (x0 < x1 and y0 < y1):
            raise ValueError("area_min_en_m must be south-west of area_max_en_m")
        if self.radius_max_m < self.radius_min_m:
            raise ValueError("radius_max_m must be >= radius_min_m")
        return self


class TerrainSection(_Section):
    """A terrain heightfield over the mission area (node heights in metres above the datum)."""

    source: Literal["flat", "ridge", "hills", "file"]
    cell_m: float = Field(ge=0.1, le=1000.0, description="node spacing")
    origin_en_m: Vec2 = Field((0.0, 0.0), description="ENU position of node [0, 0]")
    nodes: tuple[int, int] | None = Field(
        None, description="(rows north, columns east); not with source = 'file'"
    )
    height_m: float = Field(0.0, ge=-500.0, le=5000.0, description="flat: level; others: base")
    file: str | None = Field(None, description="source = 'file': a .npy of node heights")
    crest_point_en_m: Vec2 | None = Field(None, description="ridge: a point on the crest")
    crest_heading_deg: float = Field(0.0, ge=-360.0, le=360.0, description="ridge: crest line")
    crest_height_m: float = Field(50.0, gt=0.0, le=5000.0, description="ridge: crest height")
    half_width_m: float = Field(100.0, gt=0.0, le=10000.0, description="ridge: half width")
    n_hills: int = Field(8, ge=0, le=1000, description="hills: how many (seeded)")
    max_height_m: float = Field(60.0, gt=0.0, le=5000.0, description="hills: tallest")
    min_radius_m: float = Field(30.0, gt=0.0, le=10000.0)
    max_radius_m: float = Field(150.0, gt=0.0, le=10000.0)

    @pydantic.field_validator("nodes", mode="before")
    @classmethod
    def _nodes_tuple(cls, value: Any) -> Any:
        return as_tuple(value)

    @pydantic.model_validator(mode="after")
    def _fields_for_source(self) -> TerrainSection:
        if self.source == "file":
            if self.file is None:
                raise ValueError("source = 'file' needs file")
        elif self.nodes is None:
            raise ValueError(f"source = '{self.source}' needs nodes = [rows, columns]")
        elif min(self.nodes) < 2 or max(self.nodes) > 8192:
            raise ValueError(f"nodes must be between 2 and 8192 each, got {list(self.nodes)}")
        if self.source == "ridge" and self.crest_point_en_m is None:
            raise ValueError("source = 'ridge' needs crest_point_en_m")
        if self.max_radius_m < self.min_radius_m:
            raise ValueError("max_radius_m must be >= min_radius_m")
        return self


SensorSection = LaserSpec
"""Schema 1's ``[sensor]`` table: the laser (``kind`` and ``id`` may be left out)."""


class ScanSection(_Section):
    """The steady-drift scan (section III): a periodic heading weave about the path that
    sweeps the beam across the corridor ahead (defaults justified in sna/guidance/scan.py)."""

    enabled: bool = Field(False, description="off in the paper_fig scenarios")
    amplitude_deg: float = Field(8.0, ge=0.0, le=30.0, description="course offset amplitude")
    period_s: float = Field(7.5, gt=0.0, le=120.0, description="weave period")


class CoverageSection(_Section):
    """The corridor whose scan coverage is reported (150 m to the laser's range ahead)."""

    width_m: float = Field(60.0, gt=0.0, le=1000.0)
    window_s: float = Field(10.0, gt=0.0, le=600.0)


class AvoidanceSection(_Section):
    """How the aircraft avoids what its laser sees (section IV): the strategy and Table 2."""

    strategy: Annotated[str, pydantic.AfterValidator(lambda v: _registered(STRATEGIES, v))] = Field(
        "none", description="a registered strategy (sna.registry.STRATEGIES)"
    )
    near_m: float = Field(150.0, gt=0.0, le=360.0, description="Table 2: D < near is category I")
    far_m: float = Field(300.0, gt=0.0, le=360.0, description="Table 2: D >= far is category III")
    drift_i_deg: float = Field(15.0, gt=0.0, le=60.0, description="Table 2 dθ of category I")
    drift_ii_deg: float = Field(10.0, gt=0.0, le=60.0, description="Table 2 dθ of category II")
    drift_iii_deg: float = Field(5.0, gt=0.0, le=60.0, description="Table 2 dθ of category III")
    ta_time_to_go_s: float = Field(20.0, gt=0.0, le=120.0, description="moving: TA below this")
    ra_time_to_go_s: float = Field(10.0, gt=0.0, le=120.0, description="moving: RA below this")
    default_side: Literal["left", "right"] = Field(
        "right", description="side when the planned path is straight (|kappa| below threshold)"
    )
    kappa_threshold_1pm: float = Field(1e-5, gt=0.0, le=1.0, description="|kappa| deadband")
    clearance_m: float = Field(20.0, gt=0.0, le=200.0, description="rejoin/replan clearance")
    pull_up_time_s: float = Field(
        15.0, gt=0.0, le=60.0, description="terrain ahead: PULL_UP below this time to impact"
    )
    climb_rate_mps: float = Field(3.0, gt=0.0, le=10.0, description="climb of a pull-up")
    max_deviation_deg: float = Field(
        30.0, gt=0.0, lt=75.0, description="bound of a drift's deviation from the original course"
    )
    terrain_database: bool = Field(
        False,
        description="the terrain and ground are known on board (TAWS-like, "
        "sna/avoidance/terrain.py): terrain returns never drift, the climb follows the terrain",
    )
    terrain_from_returns: Literal["auto", "on", "off"] = Field(
        "auto",
        description="without the database, terrain told from obstacles by the returns' geometry "
        "(sna/avoidance/terrain_returns.py: an undecided surface is probed by a climb); auto: on "
        "when the scenario has a [terrain] heightfield (the operator knows the area is not flat)",
    )

    @pydantic.model_validator(mode="after")
    def _ordered(self) -> AvoidanceSection:
        if not self.near_m < self.far_m:
            raise ValueError(f"near_m ({self.near_m}) must be < far_m ({self.far_m})")
        if not self.ra_time_to_go_s < self.ta_time_to_go_s:
            raise ValueError("ra_time_to_go_s must be < ta_time_to_go_s")
        return self


class MapSection(_Section):
    """The occupancy map and distance transform of section IV.B (strategies
    ``distance_transform`` and ``combined``), and the known map for offline planning."""

    cell_m: float = Field(
        2.0, ge=0.1, le=50.0, description="grid cell size (below 0.1 m: finer than any sensor)"
    )
    margin_m: float = Field(
        400.0, ge=0.0, le=5000.0, description="the grid: the planned path's box grown by this"
    )
    saturation_m: float = Field(
        40.0, gt=0.0, le=1000.0, description="danger map: 1 at and beyond this distance"
    )
    danger_weight: float = Field(1.0, ge=0.0, le=100.0, description="A* cost: length x (1+w d)")
    obstacle_matrix: str | None = Field(
        None,
        description="a .npy bool/0-1 matrix [row=north, col=east] of known obstacle cells "
        "(the paper's Fig. 2 offline map), relative to the scenario file; it defines the grid",
    )
    matrix_origin_en_m: Vec2 = Field(
        (0.0, 0.0), description="ENU of the matrix's south-west corner"
    )


class Scenario(_Section):
    """One scenario file: the whole description of a run (the seed included)."""

    schema_version: Literal[1, 2] = Field(
        description="format version of this file (2: [[sensors]]; 1: one [sensor] table)"
    )
    name: str = Field(min_length=1, max_length=200, description="a short human name")
    seed: int = Field(ge=0, description="root of every random stream of the run")
    dynamics: Annotated[str, pydantic.AfterValidator(lambda v: _registered(DYNAMICS, v))] = Field(
        "jsbsim", description="a registered backend: the 6-DOF JSBSim model or kinematic"
    )
    origin: OriginSection = OriginSection()
    sim: SimSection = SimSection()
    aircraft: AircraftSection = AircraftSection()
    autopilot: AutopilotSection = AutopilotSection()
    initial: InitialSection
    path: PathSection
    environment: EnvironmentSection = EnvironmentSection()
    obstacles: list[Obstacle] = Field(default_factory=list, max_length=100000)
    forest: ForestSection | None = None
    terrain: TerrainSection | None = None
    ground: bool = Field(True, description="a ground plane at the origin's height")
    sensor: SensorSection | None = Field(
        None, description="schema_version 1 only: the one laser (schema 2: [[sensors]])"
    )
    sensors: tuple[Any, ...] = Field(
        (),
        description="the aircraft's sensors, each a table with kind and id (see sna schema); "
        "validated by each kind's own config model",
    )
    scan: ScanSection = ScanSection()
    coverage: CoverageSection = CoverageSection()
    avoidance: AvoidanceSection = AvoidanceSection()
    map: MapSection = MapSection()
    mvp: MvpSection = MvpSection()
    bands: BandsSection = BandsSection()
    vfh: VfhSection = VfhSection()
    estimation: EstimationSection = EstimationSection()
    encounters: dict[str, Any] | None = Field(
        None,
        description="parametric encounter model: intruders from the CPA geometry "
        "(time_of_cpa_s, horizontal_miss_m, vertical_miss_m, speed_mps, relative_heading_deg, "
        "vertical_rate_mps, radius_m: distributions), [encounters.proposal] for importance "
        "sampling, and the DAA volumes (sna/encounters/model.py)",
    )
    campaign: dict[str, Any] | None = Field(
        None,
        description="Monte Carlo campaign: seed, runs, strategies and [campaign.vary] "
        "(dotted scenario path = {dist = uniform|normal|choice|int_range|constant, ...})",
    )

    @pydantic.field_validator("obstacles")
    @classmethod
    def _unique_ids(cls, obstacles: list[Any]) -> list[Any]:
        seen: dict[int, int] = {}
        for k, obstacle in enumerate(obstacles):
            if obstacle.id in seen:
                raise ValueError(
                    f"obstacles[{k}].id {obstacle.id} is already obstacles[{seen[obstacle.id]}]"
                )
            seen[obstacle.id] = k
        return obstacles


@dataclass(frozen=True, slots=True)
class LoadedScenario:
    """A validated scenario together with where it came from (the text is logged verbatim).

    ``overrides``: dotted paths applied to the text before validation (a campaign run's sampled
    values), so that ``text`` plus ``overrides`` always gives back ``scenario``."""

    scenario: Scenario
    path: Path
    text: str
    overrides: tuple[tuple[str, Any], ...] = ()

    @property
    def stem(self) -> str:
        return self.path.stem


# ---------------------------------------------------------------------------------------------
# Loading and error messages


def load_scenario(path: str | Path, overrides: dict[str, Any] | None = None) -> LoadedScenario:
    """Read and validate a scenario file.

    ``overrides`` maps dotted paths (``"aircraft.payload_kg"``) to values applied to the raw
    TOML data before validation (campaigns and command-line options use it), so an override is
    validated like a typed value. Raises :class:`ScenarioError` listing every problem.
    """
    from sna.files import read_text

    path = Path(path)
    text = read_text(path, max_bytes=MAX_SCENARIO_BYTES, error=ScenarioError, what="scenario")
    return LoadedScenario(parse_scenario(text, source=str(path), overrides=overrides), path, text)


def parse_scenario(
    text: str, source: str = "<scenario>", overrides: dict[str, Any] | None = None
) -> Scenario:
    """Validate scenario TOML ``text``; ``source`` names it in error messages."""
    check_toml_text(text, source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{source}: invalid TOML: {error}") from None
    except RecursionError:  # check_toml_text bounds the nesting; this stays a clean refusal
        raise ScenarioError(f"{source}: invalid TOML: nested too deep") from None
    for dotted, value in sorted((overrides or {}).items()):
        _apply_override(data, dotted, value)
    raw_sensors = data.pop("sensors", None) if isinstance(data, dict) else None
    problems: list[str] = []
    scenario: Scenario | None = None
    try:
        scenario = Scenario.model_validate(data)
    except pydantic.ValidationError as error:
        problems = [f"{source}: {_describe(item)}" for item in error.errors()]
    sensors, sensor_problems = _sensors(data, raw_sensors)
    problems += [f"{source}: {line}" for line in sensor_problems]
    if problems or scenario is None:
        raise ScenarioError(problems)
    scenario = scenario.model_copy(update={"sensors": sensors})
    if scenario.encounters is not None:
        from sna.encounters.model import encounter_model
        from sna.errors import CampaignError

        try:
            encounter_model(scenario.encounters)
        except CampaignError as error:
            raise ScenarioError(f"{source}: {error}") from None
    if scenario.campaign is not None:
        from sna.campaign.distributions import campaign_from_table
        from sna.errors import CampaignError

        try:
            campaign_from_table(scenario.campaign)
        except CampaignError as error:
            raise ScenarioError(f"{source}: {error}") from None
    return scenario


def _sensors(data: Any, raw: Any) -> tuple[tuple[Any, ...], list[str]]:
    """The scenario's sensors, each validated by its kind's config model: schema 2's
    ``[[sensors]]``, or schema 1's ``[sensor]`` (one laser). Returns (specs, problems)."""
    version = data.get("schema_version") if isinstance(data, dict) else None
    if version == 1:
        if raw is not None:
            return (), ["sensors: [[sensors]] needs schema_version = 2 (schema 1 has [sensor])"]
        table = data.get("sensor")
        try:
            return ((LaserSpec.model_validate(table),) if table is not None else ()), []
        except pydantic.ValidationError:
            return (), []  # reported by the scenario model (its field `sensor`)
    if isinstance(data, dict) and "sensor" in data:
        return (), ['sensor: schema_version 2 takes [[sensors]] tables (kind = "laser", id = ...)']
    if raw is None:
        return (), []
    if not isinstance(raw, list):
        return (), [f"sensors: must be an array of tables, got {_toml_type(raw)}"]
    specs: list[Any] = []
    problems: list[str] = []
    for i, table in enumerate(raw):
        spec, found = _sensor(i, table)
        problems += found
        if spec is not None:
            specs.append(spec)
    ids = [spec.id for spec in specs]
    for i, sensor_id in enumerate(ids):
        if sensor_id in ids[:i]:
            problems.append(
                f"sensors[{i}].id: {sensor_id!r} is already sensors[{ids.index(sensor_id)}]"
            )
    return tuple(specs), problems


def _sensor(i: int, table: Any) -> tuple[Any, list[str]]:
    """One ``[[sensors]]`` table validated by the config model of its ``kind``."""
    where = f"sensors[{i}]"
    if not isinstance(table, dict):
        return None, [f"{where}: must be a table, got {_toml_type(table)}"]
    kind = table.get("kind")
    if not isinstance(kind, str) or kind not in SENSORS:
        return None, [f"{where}.kind: must be one of {_one_of(SENSORS.kinds())}, got {kind!r}"]
    model = SENSORS.get(kind).config
    try:
        return model.model_validate(table), []
    except pydantic.ValidationError as error:
        return None, [f"{where}.{_describe(item, model)}" for item in error.errors()]


def upgrade_hint(loaded: LoadedScenario) -> str | None:
    """How to write a schema-1 file in the current form (``sna validate`` prints it)."""
    if loaded.scenario.schema_version != 1:
        return None
    hint = f"{loaded.path}: schema_version 1 still loads; in schema_version = 2"
    if loaded.scenario.sensor is None:
        return f"{hint} the file is the same (sensors go in [[sensors]] tables)"
    return f'{hint} write [sensor] as [[sensors]] with kind = "laser" and id = "laser"'


def _apply_override(data: dict[str, Any], dotted: str, value: Any) -> None:
    node: Any = data
    parts = _split_dotted(dotted)
    for part in parts[:-1]:
        if isinstance(part, int):
            node = node[part]
        else:
            node = node.setdefault(part, {})
    node[parts[-1]] = value


def _split_dotted(dotted: str) -> list[str | int]:
    """``"obstacles[2].radius_m"`` -> ``["obstacles", 2, "radius_m"]``."""
    parts: list[str | int] = []
    for piece in dotted.split("."):
        name, _, rest = piece.partition("[")
        if name:
            parts.append(name)
        while rest:
            index, _, rest = rest.partition("]")
            parts.append(int(index))
            rest = rest.removeprefix("[")
    return parts


_UNION_TAGS = ("cylinder", "box", "sphere")


def dotted_path(loc: Sequence[str | int]) -> str:
    """``("obstacles", 2, "radius_m")`` -> ``"obstacles[2].radius_m"`` (pydantic's union tags,
    as in ``("obstacles", 2, "cylinder", "radius_m")``, are dropped)."""
    text = ""
    previous: str | int | None = None
    for part in loc:
        if isinstance(previous, int) and part in _UNION_TAGS:
            previous = part
            continue
        previous = part
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += f".{part}" if text else str(part)
    return text or "(top level)"


def _field_bounds(
    loc: Sequence[str | int], root: Any = None
) -> tuple[float | None, float | None, bool, bool]:
    """The numeric bounds declared on the field at ``loc`` of ``root`` (default: the scenario
    model): (low, high, low_open, high_open)."""
    model: Any = Scenario if root is None else root
    info = None
    for part in loc:
        if isinstance(part, int):
            continue
        if part in _UNION_TAGS:
            model = {"cylinder": CylinderObstacle, "box": BoxObstacle, "sphere": SphereObstacle}[
                str(part)
            ]
            continue
        fields = getattr(model, "model_fields", None)
        if not fields or part not in fields:
            return None, None, False, False
        info = fields[part]
        annotation = info.annotation
        inner = getattr(annotation, "__args__", (annotation,))
        model = next((a for a in inner if isinstance(a, type) and issubclass(a, BaseModel)), None)
    low = high = None
    low_open = high_open = False
    for meta in info.metadata if info else ():
        if getattr(meta, "ge", None) is not None:
            low = meta.ge
        if getattr(meta, "gt", None) is not None:
            low, low_open = meta.gt, True
        if getattr(meta, "le", None) is not None:
            high = meta.le
        if getattr(meta, "lt", None) is not None:
            high, high_open = meta.lt, True
    return low, high, low_open, high_open


def _number(value: Any) -> str:
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return repr(value) if isinstance(value, str) else str(value)


_TYPE_WORDS = {
    "float_type": "a number",
    "float_parsing": "a number",
    "int_type": "an integer",
    "int_from_float": "an integer",
    "string_type": "a string",
    "bool_type": "true or false",
    "list_type": "an array",
    "tuple_type": "an array",
    "dict_type": "a table",
    "model_type": "a table",
    "model_attributes_type": "a table",
}


def _describe(item: Any, root: Any = None) -> str:
    """One pydantic error as ``dotted.path: message`` (``loc`` relative to ``root``, the
    scenario model by default)."""
    loc = tuple(item["loc"])
    kind = item["type"]
    given = item.get("input")
    where = dotted_path(loc)
    if kind == "extra_forbidden":
        return f"{where}: unknown key"
    if kind == "missing":
        return f"{where}: missing required key"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        low, high, low_open, high_open = _field_bounds(loc, root)
        if low is not None and high is not None and not (low_open or high_open):
            bounds = f"between {_number(low)} and {_number(high)}"
            return f"{where}: must be {bounds}, got {_number(given)}"
        ctx = item.get("ctx", {})
        sign = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<"}.get(kind, "<=")
        bound = next(iter(ctx.values())) if ctx else "?"
        return f"{where}: must be {sign} {_number(bound)}, got {_number(given)}"
    if kind == "finite_number":
        return f"{where}: must be a finite number, got {given}"
    if kind in _TYPE_WORDS:
        return f"{where}: must be {_TYPE_WORDS[kind]}, got {_toml_type(given)} {given!r}"
    if kind == "literal_error":
        expected = item.get("ctx", {}).get("expected", "")
        return f"{where}: must be one of {expected}, got {given!r}"
    if kind in ("too_short", "too_long"):
        ctx = item.get("ctx", {})
        if isinstance(given, tuple):
            return f"{where}: must be an array of {_tuple_size(loc)} numbers, got {len(given)}"
        limit = "at least" if kind == "too_short" else "at most"
        size = ctx.get("min_length") if kind == "too_short" else ctx.get("max_length")
        return f"{where}: must have {limit} {size} items, got {ctx.get('actual_length')}"
    if kind == "string_too_short":
        return f"{where}: must not be empty"
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        ctx = item.get("ctx", {})
        expected = str(ctx.get("expected_tags", "")).replace("'sphere'", "or 'sphere'")
        got = ctx.get("tag", "nothing")
        return f"{where}.kind: must be one of {expected}, got {got!r}"
    if kind == "value_error":
        message = str(item.get("ctx", {}).get("error", item["msg"]))
        return f"{where}: {message}"
    return f"{where}: {item['msg'][:1].lower()}{item['msg'][1:]}"


def _tuple_size(loc: Sequence[str | int]) -> int:
    """Vectors in the schema are (east, north) pairs or (east, north, up) triples."""
    return 3 if str(loc[-1]).endswith("3d_m") else 2


def _toml_type(value: Any) -> str:
    return {
        bool: "boolean",
        int: "integer",
        float: "float",
        str: "string",
        list: "array",
        dict: "table",
    }.get(type(value), type(value).__name__)


def json_schema() -> dict[str, Any]:
    """The JSON Schema of the scenario format (editors use it to check TOML files)."""
    schema = Scenario.model_json_schema()
    models = tuple(entry.config for entry in SENSORS)
    union: Any = models[0] if len(models) == 1 else Union[models]  # noqa: UP007
    item = Annotated[union, Field(discriminator="kind")]
    sensors = TypeAdapter(list[item]).json_schema(ref_template="#/$defs/{model}")
    schema.setdefault("$defs", {}).update(sensors.pop("$defs", {}))
    schema["properties"]["sensors"] = {**sensors, "description": "the aircraft's sensors"}
    strategy = schema["$defs"]["AvoidanceSection"]["properties"]["strategy"]
    strategy["enum"] = list(STRATEGIES.kinds())
    schema["properties"]["dynamics"]["enum"] = list(DYNAMICS.kinds())
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "sna scenario"
    return schema
