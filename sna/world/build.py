"""Build the world's truth geometry from a validated scenario (``[[obstacles]]``, ``[terrain]``,
``ground``). Problems only the build can find (a terrain file that is missing or holds NaN, an
obstacle outside the terrain grid) become :class:`~sna.errors.ScenarioError` lines naming the
file and the field, like the schema's own."""

from __future__ import annotations

import math
from pathlib import Path

from sna.errors import InputError, ScenarioError
from sna.randomness import stream
from sna.scenario import (
    BoxObstacle,
    CylinderObstacle,
    LoadedScenario,
    SphereObstacle,
    TerrainSection,
)
from sna.world.shapes import (
    STATIC,
    Box,
    ConstantVelocity,
    GroundPlane,
    Motion,
    Sphere,
    Terrain,
    VerticalCylinder,
    WaypointTrack,
    World,
)

__all__ = ["build_world"]


def _motion(spec: CylinderObstacle | BoxObstacle | SphereObstacle, reference: tuple) -> Motion:
    if spec.velocity_enu_mps is not None:
        return ConstantVelocity(spec.velocity_enu_mps)
    if spec.track_times_s is not None and spec.track_positions_enu_m is not None:
        return WaypointTrack.from_positions(
            spec.track_times_s, spec.track_positions_enu_m, reference
        )
    return STATIC


def _obstacle(
    spec: CylinderObstacle | BoxObstacle | SphereObstacle,
) -> VerticalCylinder | Box | Sphere:
    if isinstance(spec, CylinderObstacle):
        reference = (*spec.centre_en_m, spec.base_up_m)
        return VerticalCylinder(
            spec.id,
            spec.centre_en_m,
            spec.radius_m,
            spec.height_m,
            spec.base_up_m,
            spec.known,
            _motion(spec, reference),
        )
    if isinstance(spec, BoxObstacle):
        return Box(
            spec.id,
            spec.centre_enu_m,
            spec.size_m,
            spec.yaw_rad,
            spec.known,
            _motion(spec, spec.centre_enu_m),
        )
    return Sphere(
        spec.id, spec.centre_enu_m, spec.radius_m, spec.known, _motion(spec, spec.centre_enu_m)
    )


def _terrain(spec: TerrainSection, scenario_dir: Path, seed: int) -> Terrain:
    if spec.source == "file":
        assert spec.file is not None
        path = Path(spec.file)
        path = path if path.is_absolute() else scenario_dir / path
        return Terrain.from_npy(path, spec.cell_m, spec.origin_en_m)
    assert spec.nodes is not None
    if spec.source == "flat":
        return Terrain.flat(spec.nodes, spec.cell_m, spec.origin_en_m, spec.height_m)
    if spec.source == "ridge":
        assert spec.crest_point_en_m is not None
        return Terrain.ridge(
            spec.nodes,
            spec.cell_m,
            spec.origin_en_m,
            crest_point_en_m=spec.crest_point_en_m,
            crest_heading_rad=math.radians(spec.crest_heading_deg),
            crest_height_m=spec.crest_height_m,
            half_width_m=spec.half_width_m,
            base_height_m=spec.height_m,
        )
    return Terrain.hills(
        spec.nodes,
        spec.cell_m,
        stream(seed, "terrain"),
        spec.origin_en_m,
        n_hills=spec.n_hills,
        max_height_m=spec.max_height_m,
        min_radius_m=spec.min_radius_m,
        max_radius_m=spec.max_radius_m,
        base_height_m=spec.height_m,
    )


def build_world(loaded: LoadedScenario, seed: int | None = None) -> World:
    """The truth :class:`World` of ``loaded`` (heights relative to the ENU origin's ground).

    ``seed`` (default: the scenario's) seeds generated terrain through the named stream
    ``"terrain"``. Raises :class:`ScenarioError` naming the file and field.
    """
    scenario = loaded.scenario
    seed = scenario.seed if seed is None else seed
    source = loaded.path
    obstacles = []
    for k, spec in enumerate(scenario.obstacles):
        try:
            obstacles.append(_obstacle(spec))
        except InputError as error:
            raise ScenarioError(f"{source}: obstacles[{k}].{error}") from None
    terrain = None
    if scenario.terrain is not None:
        try:
            terrain = _terrain(scenario.terrain, source.parent, seed)
        except InputError as error:
            field = "file" if scenario.terrain.source == "file" else "source"
            raise ScenarioError(f"{source}: terrain.{field}: {error}") from None
    try:
        return World(tuple(obstacles), terrain, GroundPlane() if scenario.ground else None)
    except InputError as error:
        raise ScenarioError(f"{source}: {error}") from None
