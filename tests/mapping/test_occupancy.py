"""Occupancy grid: geometry, exact beam traversal, log-odds updates, the 3-D rule, loading."""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from sna.errors import InputError
from sna.mapping.incremental import IncrementalEDT
from sna.mapping.occupancy import (
    GridSpec,
    ObstacleMatrixError,
    OccupancyGrid,
    OccupancyParams,
    load_obstacle_matrix,
    traverse_cells,
)

SPEC = GridSpec((-50.0, 20.0), 2.0, (40, 60))  # x in [-50, 70), y in [20, 100)


def touch_interval(
    spec: GridSpec, a: np.ndarray, b: np.ndarray, cell: np.ndarray, eps: float
) -> tuple[float, float]:
    """Slab test: the parameter interval [lo, hi] of the segment a-b inside the closed cell
    square grown by ``eps`` metres (empty when lo > hi)."""
    x0 = spec.origin_enu_m[0] + cell[1] * spec.cell_m
    y0 = spec.origin_enu_m[1] + cell[0] * spec.cell_m
    lo, hi = 0.0, 1.0
    for p, d, c0 in ((a[0], b[0] - a[0], x0), (a[1], b[1] - a[1], y0)):
        c1 = c0 + spec.cell_m
        if abs(d) < 1e-15:
            if p < c0 - eps or p > c1 + eps:
                return 1.0, 0.0
            continue
        t0, t1 = sorted(((c0 - eps - p) / d, (c1 + eps - p) / d))
        lo, hi = max(lo, t0), min(hi, t1)
    return lo, hi


points = st.tuples(st.floats(-60.0, 80.0), st.floats(10.0, 110.0))


@settings(max_examples=300, deadline=None)
@given(points, points)
@example((-18.0, 10.0), (0.0, 10.0))  # ends exactly on a cell boundary
@example((-10.0, 30.0), (10.0, 50.0))  # through cell corners
def test_traversal_is_exactly_the_cells_the_segment_crosses(
    a: tuple[float, float], b: tuple[float, float]
) -> None:
    a_, b_ = np.array(a), np.array(b)
    cells = traverse_cells(SPEC, a_, b_)
    assert np.array_equal(cells[0], SPEC.cells_of(a_)[0])
    assert np.array_equal(cells[-1], SPEC.cells_of(b_)[0])
    assert np.abs(np.diff(cells, axis=0)).max(initial=1) == 1  # 8-connected steps
    assert len({tuple(c) for c in cells.tolist()}) == cells.shape[0]  # each cell once
    for c in cells:  # every visited cell meets the segment
        lo, hi = touch_interval(SPEC, a_, b_, c, eps=1e-9)
        assert lo <= hi
    # Dense sampling finds no crossed cell the traversal missed, except cells the segment only
    # touches in one point (a corner), which the traversal skips by stepping diagonally.
    t = np.linspace(0.0, 1.0, 4001)[:, None]
    sampled = {tuple(c) for c in SPEC.cells_of(a_ + t * (b_ - a_)).tolist()}
    visited = {tuple(c) for c in cells.tolist()}
    length = float(np.linalg.norm(b_ - a_))
    for c in sampled - visited:
        lo, hi = touch_interval(SPEC, a_, b_, np.array(c), eps=0.0)
        assert (hi - lo) * length < 1e-9


def test_grid_spec_geometry() -> None:
    spec = GridSpec.from_area(0.0, 0.0, 1000.0, 500.0, 2.5)
    assert spec.shape == (200, 400)
    assert spec.extent_enu_m == (0.0, 1000.0, 0.0, 500.0)
    cells = spec.cells_of(np.array([[0.0, 0.0], [999.99, 499.99], [1.3, 2.6], [-0.1, 3.0]]))
    assert cells.tolist() == [[0, 0], [199, 399], [1, 0], [1, -1]]
    assert spec.inside(cells).tolist() == [True, True, True, False]
    assert np.allclose(spec.centers_enu_m(np.array([[1, 0]])), [[1.25, 3.75]])
    with pytest.raises(ValueError):
        GridSpec((0.0, 0.0), 0.0, (3, 3))
    with pytest.raises(ValueError):
        GridSpec((0.0, 0.0), 1.0, (0, 3))


def test_hit_cell_occupied_and_crossed_cells_free() -> None:
    grid = OccupancyGrid(SPEC)
    p = grid.params
    origin = np.array([-41.0, 31.0, 60.0])
    direction = np.array([3.0, 1.0, 0.0])
    range_m = 80.0
    end = origin + direction / np.linalg.norm(direction) * range_m
    changes = grid.integrate_beam(origin, direction, range_m)
    crossed = traverse_cells(SPEC, origin, end)
    hit = tuple(crossed[-1].tolist())
    assert changes.hit_cell == hit
    assert changes.occupied.tolist() == [list(hit)]
    assert grid.occupied[hit] and grid.occupied.sum() == 1
    assert grid.log_odds[hit] == pytest.approx(p.hit_log_odds)
    for c in crossed[:-1]:
        assert grid.log_odds[tuple(c)] == pytest.approx(p.miss_log_odds)
    touched = np.zeros(SPEC.shape, dtype=bool)
    touched[crossed[:, 0], crossed[:, 1]] = True
    assert np.all(grid.log_odds[~touched] == 0.0)  # nothing else touched


def test_three_misses_free_a_cell_hit_once_and_clamping() -> None:
    grid = OccupancyGrid(SPEC)
    p = grid.params
    origin = np.array([-49.0, 21.0, 50.0])
    east = np.array([1.0, 0.0, 0.0])
    grid.integrate_beam(origin, east, 20.0)  # hits cell (0, 10)
    assert grid.occupied[0, 10]
    for _ in range(2):  # 0.847 - 2 * 0.405 = 0.037 > 0: still occupied
        passing = grid.integrate_beam(origin, east, 40.0)
        assert grid.occupied[0, 10] and not passing.freed.size
    third = grid.integrate_beam(origin, east, 40.0)
    assert third.freed.tolist() == [[0, 10]] and not grid.occupied[0, 10]
    for _ in range(20):
        grid.integrate_beam(origin, east, 40.0)
    assert grid.log_odds[0, 20] == p.max_log_odds
    assert grid.log_odds[0, 5] == p.min_log_odds


def test_ground_returns_mark_nothing_occupied_but_clear_the_way() -> None:
    grid = OccupancyGrid(SPEC, OccupancyParams(min_hit_height_m=2.0))
    origin = np.array([-40.0, 60.0, 30.0])
    down = np.array([1.0, 0.0, -0.5])  # reaches z = 0 after 30 / 0.5 * |d| ...
    range_m = 30.0 / 0.5 * math.sqrt(1.25)  # ... exactly at the ground
    changes = grid.integrate_beam(origin, down, range_m)
    assert changes.hit_cell is None and changes.occupied.size == 0
    assert not grid.occupied.any()
    assert (grid.log_odds < 0.0).sum() == traverse_cells(SPEC, origin, [20.0, 60.0]).shape[0] - 1
    # the same beam ending on something 5 m tall counts ...
    short_m = range_m - 5.0 / 0.5 * math.sqrt(1.25)
    on_hill = OccupancyGrid(SPEC, OccupancyParams(min_hit_height_m=2.0))
    changes = grid.integrate_beam(origin, down, short_m)
    assert changes.hit_cell is not None and grid.occupied[changes.hit_cell]
    # ... unless the terrain there is 4 m high (only 1 m above the ground: a ground return)
    changes = on_hill.integrate_beam(origin, down, short_m, ground_z_m=4.0)
    assert changes.hit_cell is None and not on_hill.occupied.any()


def test_no_return_clears_to_max_range_or_nothing() -> None:
    params = OccupancyParams(max_range_m=30.0, clear_on_no_return=True)
    grid = OccupancyGrid(SPEC, params)
    origin = np.array([-45.0, 25.0, 50.0])
    changes = grid.integrate_beam(origin, np.array([0.0, 1.0, 0.0]), None)
    assert changes.empty and changes.hit_cell is None
    assert (grid.log_odds < 0).sum() == 16  # cells 2..17 of column 2: y = 25 .. 55 m
    off = OccupancyGrid(SPEC, OccupancyParams(max_range_m=30.0))  # the default: no change
    off.integrate_beam(origin, np.array([0.0, 1.0, 0.0]), None)
    assert not off.log_odds.any()


def test_beams_leaving_the_grid_update_only_cells_inside() -> None:
    grid = OccupancyGrid(SPEC)
    origin = np.array([60.0, 90.0, 40.0])
    changes = grid.integrate_beam(origin, np.array([1.0, 1.0, 0.0]), 50.0)  # hit far outside
    assert changes.hit_cell is None and not grid.occupied.any()
    assert (grid.log_odds < 0).sum() >= 4
    outside = OccupancyGrid(SPEC)
    outside.integrate_beam(np.array([-200.0, -200.0, 40.0]), np.array([1.0, 0.0, 0.0]), 5.0)
    assert not outside.log_odds.any()
    with pytest.raises(ValueError):
        grid.integrate_beam(origin, np.zeros(3), 10.0)
    with pytest.raises(ValueError):
        grid.integrate_beam(origin, np.array([1.0, 0.0, 0.0]), float("nan"))


def test_changes_drive_the_incremental_edt_exactly() -> None:
    """Random beams in a little forest; the EDT fed with the reported flips equals the EDT of
    the grid's occupancy after every sample."""
    rng = np.random.default_rng(11)
    spec = GridSpec((0.0, 0.0), 1.0, (80, 80))
    grid = OccupancyGrid(spec, OccupancyParams(max_range_m=60.0, clear_on_no_return=True))
    edt = IncrementalEDT(spec.shape, 8)
    trees = rng.uniform(10, 70, (6, 2))
    for _ in range(300):
        origin = np.array([*rng.uniform(0, 80, 2), 30.0])
        target = trees[rng.integers(6)] + rng.normal(0, 1.5, 2)
        vec = np.array([*(target - origin[:2]), 0.0])
        rng_m = float(np.linalg.norm(vec)) if rng.random() < 0.8 else None
        changes = grid.integrate_beam(origin, vec, rng_m)
        edt.update(insert=changes.occupied, remove=changes.freed)
        assert np.array_equal(edt.occupied, grid.occupied)
    ref = IncrementalEDT(spec.shape, 8, grid.occupied)
    assert np.array_equal(edt.sq_cells, ref.sq_cells)
    assert grid.occupied.sum() > 5


def test_obstacle_matrix_preload(tmp_path: Path) -> None:
    m = np.zeros((10, 12), dtype=np.int8)
    m[2:4, 5] = 1
    path = tmp_path / "known.npy"
    np.save(path, m)
    loaded = load_obstacle_matrix(path)
    assert loaded.dtype == np.bool_ and np.array_equal(loaded, m == 1)
    grid = OccupancyGrid.from_obstacle_matrix(loaded, (100.0, 200.0), 5.0)
    assert grid.spec.shape == (10, 12) and np.array_equal(grid.occupied, loaded)
    assert grid.log_odds[2, 5] == grid.params.max_log_odds and grid.log_odds[0, 0] == 0.0
    # a new return in an unknown cell counts at once
    changes = grid.integrate_beam(np.array([102.5, 202.5, 20.0]), np.array([0, 1.0, 0]), 40.0)
    assert changes.hit_cell == (8, 0) and grid.occupied[8, 0]


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "not found"),
        (b"not a numpy file", "not a readable"),
        (np.zeros(5), "2-D"),
        (np.zeros((2, 2, 2)), "2-D"),
        (np.zeros((0, 3)), "2-D"),
        (np.array([[0, 2]]), "0 or 1"),
        (np.array([[0.0, np.nan]]), "0 or 1"),
        (np.array([["a", "b"]]), "dtype"),
        (np.array([[None, 1]], dtype=object), "not a readable"),
    ],
)
def test_obstacle_matrix_validation(tmp_path: Path, content: object, message: str) -> None:
    path = tmp_path / "bad.npy"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        np.save(path, content, allow_pickle=True)
    with pytest.raises(ObstacleMatrixError, match=message) as info:
        load_obstacle_matrix(path)
    assert isinstance(info.value, InputError)
    assert str(path) in str(info.value)


def test_compile_kernels_compiles_the_beam_kernels() -> None:
    from sna.mapping import occupancy

    occupancy.compile_kernels()
    assert occupancy._walk.signatures and occupancy._integrate.signatures


class Sample(NamedTuple):
    t_s: float
    origin_enu_m: tuple[float, float, float]
    direction_enu: tuple[float, float, float]
    range_m: float | None


def test_integrate_reads_a_perceived_sample_like_integrate_beam() -> None:
    a, b = OccupancyGrid(SPEC), OccupancyGrid(SPEC)
    samples = [
        Sample(0.0, (-40.0, 30.0, 50.0), (0.8, 0.6, 0.0), 55.0),
        Sample(0.1, (-40.0, 30.0, 50.0), (0.6, 0.8, 0.0), None),
        Sample(0.2, (-40.0, 30.0, 50.0), (1.0, 0.0, -0.5), 90.0),
    ]
    for s in samples:
        ca = a.integrate(s)
        cb = b.integrate_beam(np.array(s.origin_enu_m), np.array(s.direction_enu), s.range_m)
        assert ca.hit_cell == cb.hit_cell
        assert np.array_equal(ca.occupied, cb.occupied)
    assert np.array_equal(a.log_odds, b.log_odds) and a.occupied.any()
