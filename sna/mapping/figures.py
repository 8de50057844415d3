"""The paper's Fig. 9: normalized occupancy maps for the chessboard and the Euclidean metric.

Drawn with matplotlib's Agg canvas directly (no pyplot, no global state). Black (0) is an
obstacle, white (1) is at least the saturation distance away; the chessboard map (eq. (4), the
Fig. 8 mask with D1 = D2 = 1) is darker along the diagonals than the exact Euclidean one
(eq. (6)), the "overvaluation in the diagonal direction" the paper describes.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sna.mapping.distance import chessboard_transform, euclidean_transform, normalized_map
from sna.outputs import write_atomic

__all__ = ["fig9_maps", "fig9_obstacle_matrix", "plot_fig9"]


def fig9_maps(
    obstacles: np.ndarray, cell_m: float, saturation_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """The two normalized maps of Fig. 9 ``(chessboard, euclidean)``, each in [0, 1]."""
    chess = normalized_map(chessboard_transform(obstacles), cell_m, saturation_m)
    eucl = normalized_map(euclidean_transform(obstacles), cell_m, saturation_m)
    return chess, eucl


def fig9_obstacle_matrix() -> np.ndarray:
    """An illustrative obstacle matrix for Fig. 9: 100 × 100 cells ``[iy, ix]`` (row 0 south)
    with a few black blocks: a square, a long wall, an L-shaped building and two small posts.
    At 5 m cells it covers 500 m × 500 m; a saturation of 100 m shows the diagonal difference well.
    """
    m = np.zeros((100, 100), dtype=bool)
    m[15:30, 15:30] = True  # square block, south-west
    m[60:64, 10:45] = True  # east-west wall
    m[55:85, 65:71] = True  # L-shaped building: north-south leg
    m[55:61, 65:90] = True  # ... and its east-west leg
    m[25:28, 70:73] = True  # small post
    m[35:37, 50:52] = True  # smaller post
    return m


def plot_fig9(obstacles: np.ndarray, cell_m: float, saturation_m: float, out_png: Path) -> None:
    """Write Fig. 9 to ``out_png``: the chessboard map beside the Euclidean map of the same
    obstacle matrix (``[iy, ix]``, row 0 south, True = obstacle), axes in metres (cell ``cell_m``,
    origin at the south-west corner), grey scale 0 (black) to 1 (white) with saturation at
    ``saturation_m``."""
    chess, eucl = fig9_maps(obstacles, cell_m, saturation_m)
    ny, nx = chess.shape
    extent = (0.0, nx * cell_m, 0.0, ny * cell_m)
    fig = Figure(figsize=(10.0, 4.6), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharey=True)
    image = None
    for ax, data, title in (
        (axes[0], chess, "Chessboard (D1 = D2 = 1)"),
        (axes[1], eucl, "Euclidean (exact)"),
    ):
        image = ax.imshow(
            data,
            cmap="gray",
            vmin=0.0,
            vmax=1.0,
            origin="lower",
            extent=extent,
            interpolation="nearest",
        )
        ax.set_title(title)
        ax.set_xlabel("x east [m]")
    axes[0].set_ylabel("y north [m]")
    assert image is not None
    fig.colorbar(image, ax=list(axes), label=f"normalized distance (1 at {saturation_m:g} m)")
    fig.suptitle("Occupancy maps for chessboard and Euclidean metric (Fig. 9)")
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    write_atomic(out_png, buffer.getvalue())  # exclusive, never through a link
