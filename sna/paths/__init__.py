"""Flight paths: piecewise cubic Bézier curves built by the paper's eq. (1)–(3)."""

from sna.paths.bezier import (
    BezierPath,
    ClosestPoint,
    PathConstruction,
    bspline_control_points,
    interpolating_control_points,
)

__all__ = [
    "BezierPath",
    "ClosestPoint",
    "PathConstruction",
    "bspline_control_points",
    "interpolating_control_points",
]
