"""Run logs for Foxglove: the MCAP writer (:mod:`.mcap_log`, the only ``import mcap``), the
topics and their messages (:mod:`.topics`), frames (:mod:`.frames`), ``sna inspect``
(:mod:`.inspect`) and the live stream over the Foxglove WebSocket protocol (:mod:`.live`)."""

from sna.telemetry.mcap_log import RunLogger
from sna.telemetry.topics import (
    TOPICS,
    EventLevel,
    GeoOrigin,
    ObstacleKind,
    PathKind,
    SceneObstacle,
    scene_obstacles,
)

__all__ = [
    "TOPICS",
    "EventLevel",
    "GeoOrigin",
    "ObstacleKind",
    "PathKind",
    "RunLogger",
    "SceneObstacle",
    "scene_obstacles",
]
