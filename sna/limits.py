"""The bounds of what sna accepts: every size is checked before it is allocated or read.

One field alone is bounded by the schema (:mod:`sna.scenario` takes the numbers below for its
coordinates, waypoint count and duration); what only several fields together decide (the cells
of the map grid, the nodes of a generated terrain, the obstacles of a forest plus the listed
ones, the length of the path) is checked here, from the scenario alone, before the run
builds anything. The same bounds hold for a value given on the command line (``--duration``)
and for a value a campaign samples. Messages name the file, the field and the bound.

Memory figures (measured with ``sna run``, peak RSS): a map strategy holds about 45-55 bytes
per grid cell (occupancy, distances, danger, planner): ``scenarios/forest.toml`` peaks at 336 MB
with 0.9 M cells and at 477 MB with 4.17 M cells, just under ``MAX_MAP_CELLS``. A generated
terrain of 4096 x 4096 hills peaked at 1 GB (60 bytes a node with its ray-casting tables), hence
``MAX_TERRAIN_NODES`` = 2048 x 2048; the hills cost one Gaussian per hill per node.
"""

from __future__ import annotations

import math
import re
from typing import TYPE_CHECKING

from sna.errors import InputError, ScenarioError

if TYPE_CHECKING:
    from sna.scenario import LoadedScenario

__all__ = [
    "MAX_COORD_M",
    "MAX_DURATION_S",
    "MAX_GAINS_BYTES",
    "MAX_HILL_EVALUATIONS",
    "MAX_LOG_BYTES",
    "MAX_MAP_CELLS",
    "MAX_OBSTACLES",
    "MAX_PATH_LENGTH_M",
    "MAX_SCENARIO_BYTES",
    "MAX_TERRAIN_NODES",
    "MAX_TOML_DEPTH",
    "MAX_TRACK_POINTS",
    "MAX_WAYPOINTS",
    "check_duration",
    "check_run",
    "check_toml_text",
]

MAX_COORD_M = 1.0e6
"""Every ENU coordinate of a scenario (positions, waypoints, areas, obstacle centres, sizes)
lies within ±1000 km of the origin: a mission of a small UAV, far inside float precision."""

MAX_WAYPOINTS = 1000
"""Points of ``path.waypoints_m`` (the paper's paths have 2 to 6)."""

MAX_TRACK_POINTS = 10000
"""Points of a moving obstacle's timed track."""

MAX_PATH_LENGTH_M = 2.0e6
"""Length of the planned path: twice what the P 200 can fly in ``MAX_DURATION_S`` at its
28 m/s (1008 km); the path is sampled every 5-10 m for the map and the log."""

MAX_DURATION_S = 36000.0
"""Simulated seconds of one run (10 h), in the file (``sim.duration_s``) or as ``--duration``."""

MAX_OBSTACLES = 100000
"""Listed ``[[obstacles]]`` plus ``forest.count`` trees."""

MAX_MAP_CELLS = 2**22
"""Cells of the occupancy grid (4 194 304, e.g. 2048 x 2048: 4 km square at 2 m cells), from
``map.cell_m`` over the path's box grown by ``map.margin_m``, or the obstacle matrix's shape."""

MAX_TERRAIN_NODES = 2**22
"""Nodes of a terrain heightfield, generated or read from a ``.npy`` file."""

MAX_HILL_EVALUATIONS = 2**28
"""``terrain.n_hills`` times the nodes (each hill is evaluated on every node)."""

MAX_SCENARIO_BYTES = 16 * 2**20
"""Size of a scenario file (16 MiB: 100 000 listed obstacles fit)."""

MAX_GAINS_BYTES = 2**20
"""Size of an autopilot gains file (1 MiB)."""

MAX_LOG_BYTES = 2**40
"""Size of a run log that ``sna inspect`` / ``sna plot`` / ``--recover`` will read (1 TiB: a
bound against special files and nonsense sizes, not a memory bound; logs are streamed)."""

MAX_TOML_DEPTH = 32
"""Nesting of a scenario file's arrays and inline tables, and parts of one dotted key (the
scenario format needs 4): deeper text is refused before the TOML parser recurses into it."""

_STRINGS_AND_COMMENTS = re.compile(
    r'"""(?:[^\\]|\\.)*?"""|\'\'\'.*?\'\'\'|"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|#[^\n]*', re.S
)
_DOTS = re.compile(r"[ \t]*\.[ \t]*")
_TOKEN = re.compile(r"[^\s,=\[\]{}]+")


def check_toml_text(text: str, source: str) -> None:
    """Refuse TOML ``text`` nested deeper than ``MAX_TOML_DEPTH`` (brackets and braces, or the
    parts of a dotted key) before parsing it: the stdlib parser recurses per level (a
    ``RecursionError`` at about 500) and keeps every prefix of a dotted key (quadratic memory)."""
    bare = _STRINGS_AND_COMMENTS.sub("s", text)
    depth = deepest = 0
    for match in re.finditer(r"[\[\]{}]", bare):
        depth += 1 if match.group() in "[{" else -1
        deepest = max(deepest, depth)
        if deepest > MAX_TOML_DEPTH:
            raise ScenarioError(
                f"{source}: invalid TOML: arrays and tables nested deeper than "
                f"{MAX_TOML_DEPTH} levels (the bound)"
            )
    parts = max((token.count(".") + 1 for token in _TOKEN.findall(_DOTS.sub(".", bare))), default=0)
    if parts > MAX_TOML_DEPTH:
        raise ScenarioError(
            f"{source}: invalid TOML: a dotted key of {parts} parts, the bound is {MAX_TOML_DEPTH}"
        )


def check_duration(duration_s: float, what: str = "--duration") -> float:
    """``duration_s`` if it is a finite number in (0, ``MAX_DURATION_S``], else InputError."""
    if not (isinstance(duration_s, int | float) and 0.0 < duration_s <= MAX_DURATION_S):
        raise InputError(
            f"{what}: must be a number > 0 and <= {MAX_DURATION_S:g} s (the bound of "
            f"sim.duration_s), got {duration_s}"
        )
    return float(duration_s)


def check_run(loaded: LoadedScenario, duration_s: float | None = None) -> None:
    """Every bound that several fields decide together; ScenarioError naming file, field and
    bound. Cheap (no grid, terrain or forest is built): called before any run."""
    scenario = loaded.scenario
    where = str(loaded.path)
    if duration_s is not None:
        check_duration(duration_s)
    count = len(scenario.obstacles) + (scenario.forest.count if scenario.forest else 0)
    if count > MAX_OBSTACLES:
        raise ScenarioError(
            f"{where}: forest.count: {len(scenario.obstacles)} obstacles plus "
            f"{count - len(scenario.obstacles)} trees is {count}, the bound is {MAX_OBSTACLES}"
        )
    _check_terrain(loaded)
    points = scenario.path.waypoints_m
    polygon_m = sum(math.dist(points[i - 1], points[i]) for i in range(1, len(points)))
    if polygon_m > MAX_PATH_LENGTH_M:
        raise ScenarioError(
            f"{where}: path.waypoints_m: the path is {polygon_m:.0f} m long, the bound is "
            f"{MAX_PATH_LENGTH_M:.0f} m"
        )
    if scenario.avoidance.strategy in ("distance_transform", "combined"):
        _check_map(loaded)


def _check_terrain(loaded: LoadedScenario) -> None:
    terrain = loaded.scenario.terrain
    if terrain is None or terrain.nodes is None:
        return  # a terrain file is bounded when it is read (its header)
    ny, nx = terrain.nodes
    if ny * nx > MAX_TERRAIN_NODES:
        raise ScenarioError(
            f"{loaded.path}: terrain.nodes: {ny} x {nx} = {ny * nx} nodes, the bound is "
            f"{MAX_TERRAIN_NODES}"
        )
    if terrain.source == "hills" and terrain.n_hills * ny * nx > MAX_HILL_EVALUATIONS:
        raise ScenarioError(
            f"{loaded.path}: terrain.n_hills: {terrain.n_hills} hills on {ny * nx} nodes is "
            f"{terrain.n_hills * ny * nx} evaluations, the bound is {MAX_HILL_EVALUATIONS}"
        )


def _check_map(loaded: LoadedScenario) -> None:
    """The mission grid of the map strategies (an obstacle matrix is bounded when read)."""
    spec = loaded.scenario.map
    if spec.obstacle_matrix is not None:
        return
    from sna.avoidance.map_strategy import mission_grid
    from sna.paths.bezier import BezierPath

    path = BezierPath.from_points(
        loaded.scenario.path.waypoints_m, loaded.scenario.path.construction
    )
    if path.length_m > MAX_PATH_LENGTH_M:
        raise ScenarioError(
            f"{loaded.path}: path.waypoints_m: the path is {path.length_m:.0f} m long, the "
            f"bound is {MAX_PATH_LENGTH_M:.0f} m"
        )
    ny, nx = mission_grid(path, spec.cell_m, spec.margin_m).shape
    if ny * nx > MAX_MAP_CELLS:
        raise ScenarioError(
            f"{loaded.path}: map.cell_m: {spec.cell_m:g} m cells over the path's box grown by "
            f"map.margin_m {spec.margin_m:g} m make {ny} x {nx} = {ny * nx} cells, the bound "
            f"is {MAX_MAP_CELLS} (larger cells or a smaller margin)"
        )
