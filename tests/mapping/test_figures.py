"""Fig. 9: the two maps and the PNG."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image
import numpy as np

from sna.mapping.figures import fig9_maps, fig9_obstacle_matrix, plot_fig9


def test_fig9_maps_chessboard_overvalues_the_diagonal() -> None:
    """Chessboard distance <= Euclidean: the chessboard map is never lighter, and strictly darker
    off the axes (the paper's "overvaluation in the diagonal direction")."""
    obstacles = fig9_obstacle_matrix()
    chess, eucl = fig9_maps(obstacles, cell_m=5.0, saturation_m=60.0)
    assert np.all(chess[obstacles] == 0.0) and np.all(eucl[obstacles] == 0.0)
    assert np.all(chess <= eucl + 1e-12)
    assert (chess < eucl - 0.05).sum() > 500
    assert chess.max() == 1.0 and eucl.max() == 1.0


def test_plot_fig9_writes_a_two_panel_png(tmp_path: Path) -> None:
    out = tmp_path / "deep" / "fig9.png"
    plot_fig9(fig9_obstacle_matrix(), 5.0, 60.0, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = matplotlib.image.imread(out)
    assert image.shape[0] == 460 and image.shape[1] == 1000
    grey = image[..., :3].mean(axis=2)
    assert (grey < 0.05).sum() > 5000  # black obstacles
    assert (grey > 0.95).sum() > 5000  # white far field and margins
