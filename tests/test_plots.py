"""sna.plots: the scenario drawn from above."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from sna.paths import BezierPath
from sna.plots import obstacle_outline, plot_path
from sna.world.shapes import Box, VerticalCylinder

FIG3_POINTS = ((100.0, 100.0), (300.0, 400.0), (600.0, 200.0))
FIG4_POINTS = ((100.0, 100.0), (400.0, 100.0), (850.0, 102.0), (1000.0, 400.0), (1000.0, 700.0))


def test_fig4_png_is_written_non_trivial_and_deterministic(tmp_path: Path) -> None:
    path = BezierPath.from_points(FIG4_POINTS)
    obstacles = [
        (700.0, 100.0, 20.0),
        VerticalCylinder(id=1, centre_en_m=(700.0, 50.0), radius_m=10.0, height_m=50.0),
    ]
    first = plot_path(
        path, FIG4_POINTS, tmp_path / "a" / "fig4.png", obstacles=obstacles, title="Fig. 4"
    )
    second = plot_path(
        path, FIG4_POINTS, tmp_path / "fig4_again.png", obstacles=obstacles, title="Fig. 4"
    )
    data = first.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert data == second.read_bytes()  # no time stamps, no version strings
    assert b"matplotlib" not in data
    image = imread(first)
    assert image.shape[:2] == (720, 960)
    rgb = image[..., :3]
    not_white = np.any(rgb < 0.95, axis=-1)
    assert 0.01 < not_white.mean() < 0.6  # something drawn, not a blank or a filled canvas
    blue = (rgb[..., 2] > 0.6) & (rgb[..., 0] < 0.3)  # tab:blue path line
    assert blue.sum() > 500
    grey = np.all(np.abs(rgb - 0.6) < 0.02, axis=-1)  # obstacle fill
    assert grey.sum() > 20


def test_fig3_and_the_control_polygon_change_the_picture(tmp_path: Path) -> None:
    a = plot_path(BezierPath.from_points(FIG3_POINTS), FIG3_POINTS, tmp_path / "fig3.png")
    b = plot_path(
        BezierPath.from_points(FIG3_POINTS, "interpolate"), FIG3_POINTS, tmp_path / "fig3i.png"
    )
    assert a.read_bytes() != b.read_bytes()


def test_obstacle_outlines() -> None:
    assert obstacle_outline((1.0, 2.0, 3.0)) == ("circle", (1.0, 2.0, 3.0))
    cyl = VerticalCylinder(id=3, centre_en_m=(5.0, 6.0), radius_m=2.0, height_m=10.0)
    assert obstacle_outline(cyl) == ("circle", (5.0, 6.0, 2.0))
    box = Box(id=4, centre_enu_m=(10.0, 0.0, 5.0), size_m=(4.0, 2.0, 10.0), yaw_rad=np.pi / 2)
    kind, corners = obstacle_outline(box)
    assert kind == "polygon"
    np.testing.assert_allclose(np.ptp(corners, axis=0), (2.0, 4.0), atol=1e-12)  # rotated 90°
    np.testing.assert_allclose(corners.mean(axis=0), (10.0, 0.0), atol=1e-12)
    with pytest.raises(TypeError):
        obstacle_outline(object())


def test_plots_draw_the_generated_forest_as_the_run_saw_it() -> None:
    from pathlib import Path as _Path

    from sna.plots import world_obstacles
    from sna.scenario import load_scenario

    repo = _Path(__file__).resolve().parents[1]
    loaded = load_scenario(repo / "scenarios" / "forest.toml")
    trees = world_obstacles(loaded)
    assert len(trees) == 50  # [forest] count, none given as [[obstacles]]
    assert world_obstacles(loaded, seed=loaded.scenario.seed + 1) != trees  # placement is seeded
