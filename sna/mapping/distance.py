"""Distance transforms of an obstacle grid (paper section IV.B, Fig. 8, eq. (4)–(6)).

Every function here is pure: a boolean obstacle grid in (``True`` = occupied), distances out.
Grids are indexed ``grid[iy, ix]`` (row = north index, column = east index, see
:mod:`sna.mapping.occupancy`); distances are in CELLS (one cell = ``cell_m`` metres), measured
between cell centres. Multiply by ``cell_m`` for metres.

The paper's eq. (4)–(6) are misprinted: they subtract the coordinates of ONE node from each other
(``|x1 - y1|``). The intended metrics between nodes ``(x1, y1)`` and ``(x2, y2)`` are

* chessboard (eq. (4)):  ``max(|x1 - x2|, |y1 - y2|)``
* city block (eq. (5)):  ``|x1 - x2| + |y1 - y2|``
* Euclidean  (eq. (6)):  ``sqrt((x1 - x2)**2 + (y1 - y2)**2)``

and that is what :func:`node_distance` computes.

The two-pass mask scan of Fig. 8 (:func:`mask_transform`) propagates distances with a 3 × 3 mask:
``D1`` to the horizontal/vertical neighbours, ``D2`` to the diagonal ones; a forward scan visits
the grid row by row from the first cell to the last using the half-mask already visited, a
backward scan does the same in the opposite order. With ``(D1, D2) = (1, 1)`` it is exactly the
chessboard distance, with ``(1, 2)`` exactly the city-block distance, and with ``(1, sqrt 2)`` the
chamfer distance the paper uses as its "Euclidean" mask, which overestimates the true Euclidean
distance by a factor between 1 and ``sqrt(4 - 2 sqrt 2) = 1.0824`` (largest at the direction
``tan(theta) = sqrt 2 - 1``). :func:`euclidean_transform` is the exact Euclidean transform (scipy).

:func:`normalized_map` turns distances into the paper's Fig. 9 map in [0, 1]: 0 on obstacles,
growing linearly with the distance, 1 at and beyond a saturation distance in metres. The danger of
a cell is ``1 - normalized``.
"""

from __future__ import annotations

import math
from enum import Enum

import numpy as np
import scipy.ndimage

from sna.kernel_cache import njit

__all__ = [
    "CHAMFER_MAX_RATIO",
    "Metric",
    "chamfer_transform",
    "chessboard_transform",
    "city_block_transform",
    "compile_kernels",
    "distance_transform",
    "euclidean_transform",
    "mask_transform",
    "node_distance",
    "normalized_map",
]

CHAMFER_MAX_RATIO: float = math.sqrt(4.0 - 2.0 * math.sqrt(2.0))
"""Largest ratio of the (1, sqrt 2) chamfer distance to the Euclidean distance, 1.08239..."""


class Metric(Enum):
    """The metrics of eq. (4)–(6), plus the (1, sqrt 2) chamfer approximation of eq. (6)."""

    CHESSBOARD = "chessboard"
    CITY_BLOCK = "city_block"
    CHAMFER = "chamfer"
    EUCLIDEAN = "euclidean"


def node_distance(node1: tuple[float, float], node2: tuple[float, float], metric: Metric) -> float:
    """Distance between two nodes ``(x1, y1)`` and ``(x2, y2)`` by eq. (4)–(6), corrected.

    Units are those of the coordinates. ``Metric.CHAMFER`` gives the length of the shortest
    8-connected path with steps 1 and sqrt 2, ``max + (sqrt 2 - 1) min`` of the axis differences.
    """
    dx = abs(node1[0] - node2[0])
    dy = abs(node1[1] - node2[1])
    if metric is Metric.CHESSBOARD:
        return float(max(dx, dy))
    if metric is Metric.CITY_BLOCK:
        return float(dx + dy)
    if metric is Metric.CHAMFER:
        return float(max(dx, dy) + (math.sqrt(2.0) - 1.0) * min(dx, dy))
    return math.hypot(dx, dy)


@njit(nogil=True)
def _two_pass_scan(obstacles: np.ndarray, d1: float, d2: float) -> np.ndarray:  # pragma: no cover
    ny, nx = obstacles.shape
    out = np.empty((ny, nx), dtype=np.float64)
    for i in range(ny):
        for j in range(nx):
            out[i, j] = 0.0 if obstacles[i, j] else np.inf
    # Forward scan (Fig. 8, left mask): neighbours already visited in row-major order.
    for i in range(ny):
        for j in range(nx):
            v = out[i, j]
            if v == 0.0:
                continue
            if i > 0:
                if j > 0:
                    v = min(v, out[i - 1, j - 1] + d2)
                v = min(v, out[i - 1, j] + d1)
                if j < nx - 1:
                    v = min(v, out[i - 1, j + 1] + d2)
            if j > 0:
                v = min(v, out[i, j - 1] + d1)
            out[i, j] = v
    # Backward scan (Fig. 8, right mask): the mirrored half-mask, in reverse order.
    for i in range(ny - 1, -1, -1):
        for j in range(nx - 1, -1, -1):
            v = out[i, j]
            if v == 0.0:
                continue
            if i < ny - 1:
                if j < nx - 1:
                    v = min(v, out[i + 1, j + 1] + d2)
                v = min(v, out[i + 1, j] + d1)
                if j > 0:
                    v = min(v, out[i + 1, j - 1] + d2)
            if j < nx - 1:
                v = min(v, out[i, j + 1] + d1)
            out[i, j] = v
    return out


def _check_grid(obstacles: np.ndarray) -> np.ndarray:
    grid = np.asarray(obstacles)
    if grid.ndim != 2 or grid.size == 0:
        raise ValueError(f"obstacle grid must be a non-empty 2-D array, got shape {grid.shape}")
    if grid.dtype != np.bool_:
        raise TypeError(f"obstacle grid must be boolean (True = occupied), got {grid.dtype}")
    return np.ascontiguousarray(grid)


def mask_transform(obstacles: np.ndarray, d1: float, d2: float) -> np.ndarray:
    """The two-pass forward/backward mask scan of Fig. 8.

    ``obstacles``: boolean grid, ``True`` = occupied. ``d1``: mask weight to the horizontal and
    vertical neighbours, ``d2``: to the diagonal ones (both > 0, in cells). Returns float64
    distances in the units of ``d1``/``d2``: 0 on obstacles, ``inf`` everywhere if the grid holds
    no obstacle.
    """
    grid = _check_grid(obstacles)
    if not (d1 > 0.0 and d2 > 0.0 and math.isfinite(d1) and math.isfinite(d2)):
        raise ValueError(f"mask weights must be finite and > 0, got D1={d1}, D2={d2}")
    return _two_pass_scan(grid, float(d1), float(d2))


def chessboard_transform(obstacles: np.ndarray) -> np.ndarray:
    """Chessboard distance (eq. (4)) in cells by the Fig. 8 mask with D1 = D2 = 1."""
    return mask_transform(obstacles, 1.0, 1.0)


def city_block_transform(obstacles: np.ndarray) -> np.ndarray:
    """City-block distance (eq. (5)) in cells by the Fig. 8 mask with D1 = 1, D2 = 2."""
    return mask_transform(obstacles, 1.0, 2.0)


def chamfer_transform(obstacles: np.ndarray) -> np.ndarray:
    """The paper's Euclidean mask: the Fig. 8 scan with D1 = 1, D2 = sqrt 2, in cells.

    Between 1 and :data:`CHAMFER_MAX_RATIO` times the exact Euclidean distance (eq. (6)).
    """
    return mask_transform(obstacles, 1.0, math.sqrt(2.0))


def euclidean_transform(obstacles: np.ndarray) -> np.ndarray:
    """Exact Euclidean distance (eq. (6)) in cells from each cell centre to the nearest obstacle
    cell centre (``scipy.ndimage.distance_transform_edt``). ``inf`` everywhere without obstacles.
    """
    grid = _check_grid(obstacles)
    if not grid.any():
        return np.full(grid.shape, np.inf)
    return scipy.ndimage.distance_transform_edt(~grid)


def distance_transform(obstacles: np.ndarray, metric: Metric) -> np.ndarray:
    """Distance in cells to the nearest obstacle by ``metric`` (see the module docstring)."""
    if metric is Metric.CHESSBOARD:
        return chessboard_transform(obstacles)
    if metric is Metric.CITY_BLOCK:
        return city_block_transform(obstacles)
    if metric is Metric.CHAMFER:
        return chamfer_transform(obstacles)
    return euclidean_transform(obstacles)


def normalized_map(distance_cells: np.ndarray, cell_m: float, saturation_m: float) -> np.ndarray:
    """The normalized occupancy map of Fig. 9: ``min(distance_m / saturation_m, 1)``.

    ``distance_cells``: distances in cells (any of the transforms above; ``inf`` allowed);
    ``cell_m``: cell size in metres; ``saturation_m``: distance in metres at and beyond which a cell
    counts as safe. Returns float64 in [0, 1]: 0 on obstacles (black in Fig. 9), 1 far away
    (white). The danger of a cell is ``1 - normalized_map(...)``.
    """
    if not (cell_m > 0.0 and math.isfinite(cell_m)):
        raise ValueError(f"cell_m must be finite and > 0, got {cell_m}")
    if not (saturation_m > 0.0 and math.isfinite(saturation_m)):
        raise ValueError(f"saturation_m must be finite and > 0, got {saturation_m}")
    d = np.asarray(distance_cells, dtype=np.float64)
    out = d * (cell_m / saturation_m)
    return np.minimum(out, 1.0, out=out)  # in place: one map-sized array, not two


def compile_kernels() -> None:
    """Compile the Fig. 8 scan now (about 1 s) instead of at the first transform.

    Kernels are cached on disk (:mod:`sna.kernel_cache`), so a warm cache only loads them; a
    parent process that calls this before forking its workers hands them compiled code.
    """
    chessboard_transform(np.eye(2, dtype=bool))
