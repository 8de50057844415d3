"""Terrain told from obstacles by the returns' geometry (sna/avoidance/terrain_returns.py) and
the terrain guard's reversal path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sna.avoidance.categories import Direction
from sna.avoidance.terrain import turn_away_path
from sna.avoidance.terrain_returns import (
    ReturnsTerrainConfig,
    SurfaceKind,
    TerrainMemory,
    surface_kind,
)

CFG = ReturnsTerrainConfig()
RNG = np.random.default_rng(14)


def hits_on(slope_deg: float, span_up_m: float, n: int = 40, across_m: float = 0.0) -> np.ndarray:
    """Hit points 360 m north of the origin climbing a surface inclined ``slope_deg`` (90: a
    wall) by ``span_up_m``, with the laser's +-1 m range noise along the line of sight."""
    up = 100.0 + np.linspace(0.0, span_up_m, n)
    run = 0.0 if slope_deg >= 90.0 else (up - 100.0) / math.tan(math.radians(slope_deg))
    north = 360.0 + run + RNG.uniform(-1.0, 1.0, n)
    east = np.linspace(0.0, across_m, n)
    return np.column_stack((east, north, up))


@pytest.mark.parametrize("slope_deg", [10.0, 15.0, 30.0, 45.0])
def test_hits_running_up_a_slope_are_terrain(slope_deg: float) -> None:
    assert surface_kind(hits_on(slope_deg, 6.0), (0.0, 1.0), CFG) is SurfaceKind.TERRAIN


@pytest.mark.parametrize("slope_deg", [75.0, 90.0])
def test_hits_climbing_a_wall_or_mast_are_an_obstacle(slope_deg: float) -> None:
    assert surface_kind(hits_on(slope_deg, 6.0), (0.0, 1.0), CFG) is SurfaceKind.OBSTACLE


def test_a_surface_is_undecided_until_its_hits_span_the_probe_height() -> None:
    assert surface_kind(hits_on(30.0, 2.0), (0.0, 1.0), CFG) is SurfaceKind.PENDING
    assert surface_kind(hits_on(30.0, 6.0, n=3), (0.0, 1.0), CFG) is SurfaceKind.PENDING


def test_hits_spread_wide_across_the_line_of_sight_are_terrain() -> None:
    wide = hits_on(90.0, 0.0, across_m=40.0)  # a weave sweeping a level contour
    assert surface_kind(wide, (0.0, 1.0), CFG) is SurfaceKind.TERRAIN


def test_the_memory_keeps_the_highest_hit_per_cell_and_its_neighbours() -> None:
    memory = TerrainMemory(10.0)
    assert memory.empty and memory.height_m(5.0, 5.0) == -math.inf
    memory.add(5.0, 5.0, 100.0)
    memory.add(6.0, 4.0, 90.0)
    assert memory.height_m(5.0, 5.0) == 100.0
    assert memory.height_m(14.0, -4.0) == 100.0  # a neighbouring cell
    assert memory.height_m(25.0, 5.0) == -math.inf
    memory.add(30.0, 5.0, 120.0, overlay=True)
    heights = memory.heights_m(np.array([[5.0, 30.0]]), np.array([[5.0, 5.0]]))
    assert heights.shape == (1, 2) and heights.tolist() == [[100.0, 120.0]]
    memory.forget_behind(0.0, 100.0, 0.0, 50.0)  # north-bound at y = 100: all 50 m behind
    assert memory.height_m(5.0, 5.0) == -math.inf


@pytest.mark.parametrize("side", [Direction.RIGHT, Direction.LEFT])
@pytest.mark.parametrize("course_deg", [0.0, 75.0, -120.0])
def test_the_reversal_is_a_semicircle_then_the_reciprocal_course(
    side: Direction, course_deg: float
) -> None:
    course = math.radians(course_deg)
    radius = 60.0
    path = turn_away_path((10.0, -20.0), course, radius, side, back_m=500.0)
    t = np.array((math.sin(course), math.cos(course)))
    right = np.array((t[1], -t[0])) * (1.0 if side is Direction.RIGHT else -1.0)
    centre = np.array((10.0, -20.0)) + radius * right
    arc = path.position(np.linspace(0.0, math.pi * radius, 50))
    assert np.allclose(np.hypot(*(arc - centre).T), radius, rtol=5e-4)
    ahead = (path.position(np.linspace(0.0, path.length_m, 400)) - (10.0, -20.0)) @ t
    assert ahead.max() == pytest.approx(radius, rel=1e-3)  # reaches one radius ahead, no loop
    end_tangent = path.tangent(path.length_m)
    assert np.allclose(end_tangent, -t, atol=1e-9)
    assert path.length_m == pytest.approx(math.pi * radius + 500.0, rel=1e-3)
