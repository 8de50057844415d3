"""The world: obstacle shapes and their motion, beam casting, and separation (issue 4).

Everything in here is ground truth. The laser model (:mod:`sna.sensing.laser`) and the metrics
read it; the aircraft's side (mapping, avoidance) must only see laser samples.
"""

from sna.world.raycast import NO_HIT_ID, BeamHit, BruteForceCaster, Raycaster, brute_force_cast
from sna.world.shapes import (
    STATIC,
    Box,
    ConstantVelocity,
    GroundPlane,
    Obstacle,
    ObstacleError,
    Sphere,
    Static,
    Terrain,
    TerrainFileError,
    VerticalCylinder,
    WaypointTrack,
    World,
)

__all__ = [
    "NO_HIT_ID",
    "STATIC",
    "BeamHit",
    "Box",
    "BruteForceCaster",
    "ConstantVelocity",
    "GroundPlane",
    "Obstacle",
    "ObstacleError",
    "Raycaster",
    "Sphere",
    "Static",
    "Terrain",
    "TerrainFileError",
    "VerticalCylinder",
    "WaypointTrack",
    "World",
    "brute_force_cast",
]
