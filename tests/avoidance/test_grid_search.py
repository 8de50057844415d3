"""A* on the danger map: optimal against a Dijkstra oracle, clearance kept, clear failures."""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sna.avoidance.grid_search import (
    GridSearchParams,
    SearchStatus,
    blocked_cells,
    danger_map,
    path_cost_m,
    plan_path,
)
from sna.mapping.distance import euclidean_transform
from sna.mapping.occupancy import GridSpec


def dijkstra_cost(
    blocked: np.ndarray, danger: np.ndarray, cell_m: float, weight: float, s: tuple, g: tuple
) -> float:
    """Slow obvious oracle: Dijkstra on dicts over the same graph (8 neighbours, no corner
    cutting, edge cost step * (1 + w * mean danger))."""
    ny, nx = blocked.shape
    best = {s: 0.0}
    heap = [(0.0, s)]
    done = set()
    while heap:
        c, u = heapq.heappop(heap)
        if u in done:
            continue
        done.add(u)
        if u == g:
            return c
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if dy == dx == 0:
                    continue
                v = (u[0] + dy, u[1] + dx)
                if not (0 <= v[0] < ny and 0 <= v[1] < nx) or blocked[v]:
                    continue
                if dy and dx and (blocked[u[0], v[1]] or blocked[v[0], u[1]]):
                    continue
                step = cell_m * (math.sqrt(2.0) if dy and dx else 1.0)
                nc = c + step * (1.0 + weight * 0.5 * (danger[u] + danger[v]))
                if nc < best.get(v, math.inf):
                    best[v] = nc
                    heapq.heappush(heap, (nc, v))
    return math.inf


def check_path_shape(path, spec: GridSpec, blocked: np.ndarray, start, goal) -> None:
    cells = path.cells
    assert tuple(cells[0]) == tuple(spec.cells_of(np.array(start))[0])
    assert tuple(cells[-1]) == tuple(spec.cells_of(np.array(goal))[0])
    steps = np.diff(cells, axis=0)
    assert np.all(np.abs(steps).max(axis=1) == 1)
    assert not blocked[cells[:, 0], cells[:, 1]].any()
    for (uy, ux), (vy, vx) in itertools.pairwise(cells):
        if uy != vy and ux != vx:
            assert not blocked[uy, vx] and not blocked[vy, ux]  # no corner cutting
    assert np.allclose(path.waypoints_enu_m[0], start[:2])
    assert np.allclose(path.waypoints_enu_m[-1], goal[:2])


@st.composite
def small_worlds(draw: st.DrawFn):
    ny = draw(st.integers(3, 16))
    nx = draw(st.integers(3, 16))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    occ = rng.random((ny, nx)) < draw(st.sampled_from([0.0, 0.05, 0.15, 0.3]))
    cell_m = draw(st.sampled_from([1.0, 2.5]))
    clearance_cells = draw(st.sampled_from([0.0, 1.0, 1.5]))
    weight = draw(st.sampled_from([0.0, 0.5, 4.0]))
    params = GridSearchParams(clearance_cells * cell_m, 4.0 * cell_m, weight)
    spec = GridSpec((10.0, -5.0), cell_m, (ny, nx))
    s_cell = (int(rng.integers(ny)), int(rng.integers(nx)))
    g_cell = (int(rng.integers(ny)), int(rng.integers(nx)))
    occ[s_cell] = occ[g_cell] = False
    start = spec.centers_enu_m(np.array([s_cell]))[0] + rng.uniform(-0.49, 0.49, 2) * cell_m
    goal = spec.centers_enu_m(np.array([g_cell]))[0] + rng.uniform(-0.49, 0.49, 2) * cell_m
    return spec, occ, params, start, goal


@settings(max_examples=200, deadline=None)
@given(small_worlds())
def test_astar_is_optimal_against_dijkstra_oracle(world) -> None:
    spec, occ, params, start, goal = world
    dist = euclidean_transform(occ) if occ.any() else np.full(spec.shape, 1e9)
    blocked = blocked_cells(dist, spec.cell_m, params.clearance_m)
    danger = danger_map(dist, spec.cell_m, params.saturation_m)
    path = plan_path(dist, spec, start, goal, params)
    s = tuple(spec.cells_of(start)[0])
    g = tuple(spec.cells_of(goal)[0])
    if blocked[s]:
        assert path.status is SearchStatus.START_BLOCKED
        return
    if blocked[g]:
        assert path.status is SearchStatus.GOAL_BLOCKED
        return
    ref = dijkstra_cost(blocked, danger, spec.cell_m, params.danger_weight, s, g)
    if math.isinf(ref):
        assert path.status is SearchStatus.NO_PATH and not path.found
        assert path.cells.shape == (0, 2) and math.isinf(path.cost_m)
        return
    assert path.found
    # optimal up to the ordering quantum (1e-9 of h(start) per step, <= 45 steps here)
    assert path.cost_m == pytest.approx(ref, rel=1e-7)
    assert path_cost_m(path.cells, danger, spec.cell_m, params.danger_weight) == pytest.approx(
        path.cost_m, rel=1e-12
    )
    check_path_shape(path, spec, blocked, start, goal)


def forest(seed: int, shape=(150, 200), trees=12, radius_cells=3.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]]
    occ = np.zeros(shape, dtype=bool)
    for cy, cx in rng.uniform((20, 40), (shape[0] - 20, shape[1] - 40), (trees, 2)):
        occ |= (yy - cy) ** 2 + (xx - cx) ** 2 <= radius_cells**2
    return occ


def segment_point_distance(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((p - a) @ ab) / max(ab @ ab, 1e-300), 0.0, 1.0)
    return np.linalg.norm(a + t[:, None] * ab - p, axis=1)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_path_keeps_the_clearance_from_every_mapped_obstacle(seed: int) -> None:
    """Cell path: every cell centre >= clearance from every obstacle-cell centre (brute force).
    Waypoint polyline: >= clearance - cell / sqrt 2 (the documented bound)."""
    occ = forest(seed)
    spec = GridSpec((0.0, 0.0), 2.0, occ.shape)
    params = GridSearchParams(clearance_m=20.0, saturation_m=40.0, danger_weight=1.0)
    start, goal = np.array([4.0, 150.0]), np.array([396.0, 150.0])
    path = plan_path(euclidean_transform(occ), spec, start, goal, params)
    assert path.found
    obstacles = spec.centers_enu_m(np.argwhere(occ))
    centres = spec.centers_enu_m(path.cells)
    gaps = np.linalg.norm(centres[:, None, :] - obstacles[None, :, :], axis=2)
    assert gaps.min() >= params.clearance_m - 1e-9
    way = path.waypoints_enu_m
    assert 2 <= way.shape[0] < path.cells.shape[0] // 4  # pruning did real work
    for a, b in itertools.pairwise(way):
        assert segment_point_distance(a, b, obstacles).min() >= 20.0 - 2.0 / math.sqrt(2) - 1e-9
    blocked = blocked_cells(euclidean_transform(occ), spec.cell_m, params.clearance_m)
    check_path_shape(path, spec, blocked, start, goal)
    # a straight line would have hit the forest, so the test is not vacuous
    straight = segment_point_distance(start, goal, obstacles).min()
    assert straight < params.clearance_m


def test_danger_weight_pushes_the_path_away_from_obstacles() -> None:
    occ = np.zeros((60, 120), dtype=bool)
    occ[28:32, 58:62] = True
    spec = GridSpec((0.0, 0.0), 1.0, occ.shape)
    dist = euclidean_transform(occ)
    gaps = []
    for weight in (0.0, 8.0):
        p = GridSearchParams(clearance_m=5.0, saturation_m=25.0, danger_weight=weight)
        path = plan_path(dist, spec, np.array([5.5, 30.5]), np.array([114.5, 30.5]), p)
        assert path.found
        gaps.append(dist[path.cells[:, 0], path.cells[:, 1]].min())
    assert gaps[0] < 6.5 and gaps[1] > gaps[0] + 5.0


def test_free_grid_gives_a_straight_two_point_path() -> None:
    spec = GridSpec((0.0, 0.0), 1.0, (50, 80))
    dist = np.full(spec.shape, 1e9)
    path = plan_path(dist, spec, np.array([1.2, 2.7]), np.array([77.1, 41.9, 100.0]))
    assert path.found and path.waypoints_enu_m.shape == (2, 2)
    assert path.length_m == pytest.approx(math.sqrt(2) * 39 + (76 - 39))
    same = plan_path(dist, spec, np.array([1.2, 2.7]), np.array([1.7, 2.1]))
    assert same.found and same.cells.shape == (1, 2) and same.cost_m == 0.0
    assert np.allclose(same.waypoints_enu_m, [[1.2, 2.7], [1.7, 2.1]])


def test_impossible_searches_report_a_status_not_an_exception() -> None:
    occ = np.zeros((40, 40), dtype=bool)
    occ[:, 20] = True  # a wall across the whole grid
    spec = GridSpec((0.0, 0.0), 1.0, occ.shape)
    dist = euclidean_transform(occ)
    p = GridSearchParams(clearance_m=2.0, saturation_m=5.0)
    a, b = np.array([5.5, 20.5]), np.array([35.5, 20.5])
    wall = plan_path(dist, spec, a, b, p)
    assert wall.status is SearchStatus.NO_PATH and not wall.found and wall.expanded > 300
    assert plan_path(dist, spec, np.array([19.5, 5.0]), b, p).status is SearchStatus.START_BLOCKED
    assert plan_path(dist, spec, a, np.array([21.5, 5.0]), p).status is SearchStatus.GOAL_BLOCKED
    assert plan_path(dist, spec, a, np.array([45.0, 5.0]), p).status is SearchStatus.OUTSIDE_GRID
    assert plan_path(dist, spec, np.array([-0.1, 5.0]), b, p).status is SearchStatus.OUTSIDE_GRID
    occ[10, 20] = False  # a gap of one cell is too narrow for a clearance of 2 cells
    assert plan_path(euclidean_transform(occ), spec, a, b, p).status is SearchStatus.NO_PATH
    occ[5:16, 20] = False  # a gap of 11 cells is wide enough
    assert plan_path(euclidean_transform(occ), spec, a, b, p).found


def test_bad_parameters_and_shapes() -> None:
    with pytest.raises(ValueError):
        GridSearchParams(clearance_m=30.0, saturation_m=20.0)
    with pytest.raises(ValueError):
        GridSearchParams(clearance_m=-1.0)
    with pytest.raises(ValueError):
        GridSearchParams(danger_weight=float("nan"))
    spec = GridSpec((0.0, 0.0), 1.0, (5, 5))
    with pytest.raises(ValueError):
        plan_path(np.zeros((4, 5)), spec, np.zeros(2), np.ones(2))


def test_compile_kernels_compiles_every_kernel() -> None:
    from sna.avoidance import grid_search

    grid_search.compile_kernels()
    for kernel in (grid_search._astar, grid_search._sees, grid_search._prune):
        assert kernel.signatures, kernel
