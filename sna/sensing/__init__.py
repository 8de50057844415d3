"""Sensing: the RS 400 laser range finder model (Table 1) and the scan coverage metric."""

from sna.sensing.coverage import CoverageTracker, corridor_coverage, segments_from_samples
from sna.sensing.laser import (
    LaserConfig,
    LaserRangeFinder,
    LaserSample,
    PerceivedSample,
    SensorConfigError,
    interpolate_pose,
)

__all__ = [
    "CoverageTracker",
    "LaserConfig",
    "LaserRangeFinder",
    "LaserSample",
    "PerceivedSample",
    "SensorConfigError",
    "corridor_coverage",
    "interpolate_pose",
    "segments_from_samples",
]
