"""Pictures: the scenario drawn from above (the paper's Fig. 3 and Fig. 4 style).

Drawn with matplotlib's object API on the Agg canvas (no pyplot, no global state). PNGs are
deterministic: fixed size and dpi, and no ``Software`` or time stamps in the metadata, so the
same inputs give the same bytes.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from sna.paths.bezier import BezierPath

__all__ = ["obstacle_outline", "plot_path"]

_PNG_METADATA: dict[str, Any] = {"Software": None}


def obstacle_outline(obstacle: Any) -> tuple[str, np.ndarray | tuple[float, float, float]]:
    """Top-view outline of an obstacle, duck-typed.

    Returns ``("circle", (east_m, north_m, radius_m))`` for a ``(east, north, radius)`` tuple
    or an object with ``radius_m`` and ``centre_en_m``/``centre_enu_m`` (cylinder, sphere), and
    ``("polygon", corners (4, 2))`` for an object with ``centre_enu_m``, ``size_m`` and
    ``yaw_rad`` (box, yaw counter-clockwise from east). Anything else with
    ``xy_bounds_m()`` becomes its bounding rectangle.
    """
    if isinstance(obstacle, Sequence) and len(obstacle) == 3:
        east, north, radius = (float(v) for v in obstacle)
        return "circle", (east, north, radius)
    centre = getattr(obstacle, "centre_en_m", None) or getattr(obstacle, "centre_enu_m", None)
    if centre is not None and hasattr(obstacle, "radius_m"):
        return "circle", (float(centre[0]), float(centre[1]), float(obstacle.radius_m))
    if centre is not None and hasattr(obstacle, "size_m"):
        half_x, half_y = 0.5 * float(obstacle.size_m[0]), 0.5 * float(obstacle.size_m[1])
        yaw = float(getattr(obstacle, "yaw_rad", 0.0))
        c, s = math.cos(yaw), math.sin(yaw)
        local = np.array(
            ((-half_x, -half_y), (half_x, -half_y), (half_x, half_y), (-half_x, half_y))
        )
        rot = np.array(((c, -s), (s, c)))
        return "polygon", local @ rot.T + np.array((float(centre[0]), float(centre[1])))
    if hasattr(obstacle, "xy_bounds_m"):
        x0, y0, x1, y1 = (float(v) for v in obstacle.xy_bounds_m(0.0))
        return "polygon", np.array(((x0, y0), (x1, y0), (x1, y1), (x0, y1)))
    raise TypeError(f"cannot draw obstacle {obstacle!r}")


def plot_path(
    path: BezierPath,
    waypoints: Iterable[Sequence[float]],
    out_png: str | Path,
    *,
    obstacles: Iterable[Any] = (),
    title: str | None = None,
    flown_enu_m: np.ndarray | None = None,
    size_in: tuple[float, float] = (8.0, 6.0),
    dpi: int = 120,
) -> Path:
    """Draw a path from above into ``out_png`` and return its path.

    Waypoints (the user's points d_k) as open circles, the Bézier control points b_i (eq. (2))
    as filled markers joined by a thin control polygon, the path as a solid line, obstacles as
    grey shapes (see :func:`obstacle_outline`), optionally a flown track ``flown_enu_m``
    (n, >= 2: east, north) dashed. Axes in metres (east, north), equal scale.
    """
    out = Path(out_png)
    points = np.asarray(list(waypoints), dtype=float).reshape(-1, 2)
    fig = Figure(figsize=size_in, dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for obstacle in obstacles:
        kind, shape = obstacle_outline(obstacle)
        if kind == "circle":
            east, north, radius = shape  # type: ignore[misc]
            patch = Circle((east, north), radius, facecolor="0.6", edgecolor="0.3", zorder=1)
        else:
            patch = Polygon(np.asarray(shape), closed=True, facecolor="0.6", edgecolor="0.3")
            patch.set_zorder(1)
        ax.add_patch(patch)
    b = path.control_points
    ax.plot(b[:, 0], b[:, 1], color="0.55", linewidth=0.6, zorder=2)
    ax.plot(b[:, 0], b[:, 1], "s", color="black", markersize=4, label="control points b", zorder=4)
    track = path.polyline(step_m=max(path.length_m / 2000.0, 0.05))
    ax.plot(track[:, 0], track[:, 1], "-", color="tab:blue", linewidth=1.8, label="path", zorder=3)
    if flown_enu_m is not None:
        flown = np.asarray(flown_enu_m, dtype=float)
        ax.plot(flown[:, 0], flown[:, 1], "--", color="tab:red", linewidth=1.2, label="flown")
    if points.size:
        ax.plot(
            points[:, 0],
            points[:, 1],
            "o",
            markerfacecolor="none",
            markeredgecolor="tab:orange",
            markersize=9,
            markeredgewidth=1.5,
            label="waypoints d",
            zorder=5,
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east x [m]")
    ax.set_ylabel("north y [m]")
    ax.grid(True, linewidth=0.3)
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, format="png", metadata=_PNG_METADATA)
    return out
