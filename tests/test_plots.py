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


def _crossing_run(tmp_path: Path, velocities: list[tuple[float, float]]) -> Path:
    """A kinematic flight east along y = 0 with an intruder per velocity crossing the path,
    flown through run_scenario with its log; returns the log's path."""
    from sna.scenario import LoadedScenario, parse_scenario
    from sna.sim import run_scenario

    intruders = "".join(
        f"""
[[obstacles]]
kind = "sphere"
id = {10 + k}
centre_enu_m = [{400.0 + 60.0 * k}, {30.0 - vn * 20.0}, 100.0]
radius_m = 2.0
velocity_enu_mps = [{ve}, {vn}, 0.0]
"""
        for k, (ve, vn) in enumerate(velocities)
    )
    text = f"""schema_version = 1
name = "crossing"
seed = 3
dynamics = "kinematic"
[sim]
duration_s = 40.0
[initial]
position_m = [0.0, 0.0]
alt_msl_m = 100.0
heading_deg = 90.0
airspeed_mps = 20.0
[path]
waypoints_m = [[0.0, 0.0], [1500.0, 0.0]]
alt_msl_m = 100.0
[avoidance]
strategy = "none"
[[obstacles]]
kind = "cylinder"
id = 1
centre_en_m = [300.0, 80.0]
radius_m = 4.0
height_m = 150.0
{intruders}"""
    loaded = LoadedScenario(parse_scenario(text, source="crossing.toml"), tmp_path / "c.toml", text)
    log = tmp_path / "run.mcap"
    run_scenario(loaded, log_path=log)
    return log


@pytest.mark.parametrize("velocities", [[(0.0, 5.0)], [(0.0, -8.0), (-3.0, 12.0)]])
def test_a_run_plot_draws_every_mover_and_its_closest_approach(
    tmp_path: Path, velocities: list[tuple[float, float]]
) -> None:
    """sna plot draws each moving obstacle's trajectory over the run (the static tower none) and
    labels its horizontal closest approach to the flown track, as the motion and the log give."""
    from matplotlib.figure import Figure

    from sna.plots import (
        _draw_movers,
        mover_trajectories,
        plot_run,
        read_run_track,
        world_obstacles,
    )
    from sna.scenario import LoadedScenario, parse_scenario

    log = _crossing_run(tmp_path, velocities)
    track = read_run_track(log)
    scenario = parse_scenario(track.scenario_text, source="crossing.toml")
    obstacles = world_obstacles(LoadedScenario(scenario, log, track.scenario_text), track.seed)
    movers = mover_trajectories(obstacles, track.t_s)
    assert [oid for oid, _ in movers] == [10 + k for k in range(len(velocities))]
    for (oid, xyz), (ve, vn) in zip(movers, velocities, strict=True):
        k = oid - 10
        expected_e = 400.0 + 60.0 * k + ve * track.t_s
        expected_n = 30.0 - vn * 20.0 + vn * track.t_s
        np.testing.assert_allclose(xyz[:, 0], expected_e, atol=1e-9)
        np.testing.assert_allclose(xyz[:, 1], expected_n, atol=1e-9)
    ax = Figure().add_subplot()
    _draw_movers(ax, movers, track)
    texts = [t.get_text() for t in ax.texts]
    for (oid, xyz), text in zip(movers, texts, strict=True):
        d = np.hypot(xyz[:, 0] - track.east_m, xyz[:, 1] - track.north_m)
        i = int(np.argmin(d))
        assert text == f"{oid}: CPA {d[i]:.0f} m at {track.t_s[i]:.0f} s"
    assert len(ax.lines) == 4 * len(velocities)  # trajectory, start, end, CPA link each
    out = plot_run(log, tmp_path / "run.png")
    assert imread(out).shape[0] > 100
