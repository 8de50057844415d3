"""Oracle and property tests of the Fig. 8 mask transforms, the exact EDT and the Fig. 9 map."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.ndimage
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sna.mapping.distance import (
    CHAMFER_MAX_RATIO,
    Metric,
    chamfer_transform,
    chessboard_transform,
    city_block_transform,
    distance_transform,
    euclidean_transform,
    mask_transform,
    node_distance,
    normalized_map,
)

SHAPES = st.tuples(st.integers(1, 24), st.integers(1, 24))


@st.composite
def obstacle_grids(draw: st.DrawFn) -> np.ndarray:
    """Random boolean grids with at least one obstacle, sparse to dense."""
    shape = draw(SHAPES)
    density = draw(st.sampled_from([0.01, 0.05, 0.2, 0.6]))
    seed = draw(st.integers(0, 2**32 - 1))
    grid = np.random.default_rng(seed).random(shape) < density
    extra = draw(arrays(np.bool_, shape))
    grid |= extra & draw(st.booleans())
    iy = draw(st.integers(0, shape[0] - 1))
    ix = draw(st.integers(0, shape[1] - 1))
    grid[iy, ix] = True
    return grid


def brute_force(grid: np.ndarray, metric: Metric) -> np.ndarray:
    """Min over all obstacle cells of the (corrected) eq. (4)–(6) distance, for every cell at
    once (cells x obstacles broadcast)."""
    oy, ox = np.nonzero(grid)
    iy, ix = np.indices(grid.shape)
    dy = np.abs(iy[..., None] - oy).astype(np.float64)
    dx = np.abs(ix[..., None] - ox).astype(np.float64)
    if metric is Metric.CHESSBOARD:
        d = np.maximum(dx, dy)
    elif metric is Metric.CITY_BLOCK:
        d = dx + dy
    elif metric is Metric.CHAMFER:
        d = np.maximum(dx, dy) + (math.sqrt(2.0) - 1.0) * np.minimum(dx, dy)
    else:
        d = np.sqrt(dx * dx + dy * dy)
    return d.min(axis=-1)


def test_brute_force_oracle_agrees_with_node_distance() -> None:
    grid = np.zeros((4, 5), dtype=bool)
    grid[1, 3] = grid[3, 0] = True
    for metric in Metric:
        ref = [
            [
                min(node_distance((x, y), (3, 1), metric), node_distance((x, y), (0, 3), metric))
                for x in range(5)
            ]
            for y in range(4)
        ]
        assert np.allclose(brute_force(grid, metric), ref, rtol=1e-15)


@settings(max_examples=150, deadline=None)
@given(obstacle_grids())
def test_chessboard_mask_equals_scipy_cdt_exactly(grid: np.ndarray) -> None:
    ours = chessboard_transform(grid)
    ref = scipy.ndimage.distance_transform_cdt(~grid, metric="chessboard")
    assert np.array_equal(ours, ref.astype(np.float64))


@settings(max_examples=150, deadline=None)
@given(obstacle_grids())
def test_city_block_mask_equals_scipy_cdt_exactly(grid: np.ndarray) -> None:
    ours = city_block_transform(grid)
    ref = scipy.ndimage.distance_transform_cdt(~grid, metric="taxicab")
    assert np.array_equal(ours, ref.astype(np.float64))


@settings(max_examples=150, deadline=None)
@given(obstacle_grids())
def test_chamfer_mask_lies_within_its_bound_of_the_exact_edt(grid: np.ndarray) -> None:
    """For every cell with nonzero distance: 1 <= chamfer / EDT <= sqrt(4 - 2 sqrt 2) = 1.08239,
    with a relative slack of 1e-12 for the rounding of summed sqrt(2) steps; zero exactly where
    the EDT is zero."""
    chamfer = chamfer_transform(grid)
    edt = scipy.ndimage.distance_transform_edt(~grid)
    assert np.array_equal(chamfer == 0.0, edt == 0.0)
    nz = edt > 0.0
    ratio = chamfer[nz] / edt[nz]
    assert np.all(ratio >= 1.0 - 1e-12)
    assert np.all(ratio <= CHAMFER_MAX_RATIO + 1e-12)


@settings(max_examples=150, deadline=None)
@given(obstacle_grids())
def test_chamfer_mask_is_the_exact_shortest_1_sqrt2_path(grid: np.ndarray) -> None:
    """Two passes suffice for the 3 x 3 mask: the result is the min over obstacles of
    max + (sqrt 2 - 1) min of the axis differences."""
    assert np.allclose(chamfer_transform(grid), brute_force(grid, Metric.CHAMFER), rtol=1e-12)


def test_chamfer_bound_is_reached_in_the_worst_direction() -> None:
    """One obstacle on a big grid: the largest ratio approaches 1.0824 (direction 1 : sqrt 2 - 1),
    and the axes and the diagonal are exact."""
    grid = np.zeros((120, 120), dtype=bool)
    grid[0, 0] = True
    ratio = chamfer_transform(grid)[1:, 1:] / euclidean_transform(grid)[1:, 1:]
    assert ratio.max() > 1.082
    assert ratio.max() <= CHAMFER_MAX_RATIO + 1e-12
    assert math.isclose(CHAMFER_MAX_RATIO, 1.0823922002923938, rel_tol=1e-15)
    diag = chamfer_transform(grid)[np.arange(120), np.arange(120)]
    assert np.allclose(diag, np.arange(120) * math.sqrt(2.0), rtol=1e-12)
    assert np.array_equal(chamfer_transform(grid)[0], np.arange(120.0))


@settings(max_examples=150, deadline=None)
@given(obstacle_grids())
def test_exact_edt_matches_brute_force(grid: np.ndarray) -> None:
    ours = euclidean_transform(grid)
    ref = brute_force(grid, Metric.EUCLIDEAN)
    assert np.allclose(ours, ref, rtol=1e-13, atol=0.0)
    assert np.array_equal(np.rint(ours**2), np.rint(ref**2))


@settings(max_examples=150, deadline=None)
@given(obstacle_grids())
def test_masks_match_brute_force_of_corrected_equations(grid: np.ndarray) -> None:
    assert np.array_equal(chessboard_transform(grid), brute_force(grid, Metric.CHESSBOARD))
    assert np.array_equal(city_block_transform(grid), brute_force(grid, Metric.CITY_BLOCK))


def test_metric_order_chessboard_le_euclidean_le_chamfer_le_city_block() -> None:
    grid = np.random.default_rng(7).random((40, 50)) < 0.03
    chess, city, cham, eucl = (distance_transform(grid, m) for m in Metric)
    assert np.all(chess <= eucl + 1e-12)
    assert np.all(eucl <= cham + 1e-12)
    assert np.all(cham <= city + 1e-12)
    assert (chess < eucl).any() and (cham < city).any()


def test_node_distance_uses_the_corrected_differences() -> None:
    """Eq. (4)-(6) as printed would use |x1 - y1| and |x2 - y2|: (2 - 1, 6 - 4) gives 1, 2, not
    the true axis differences 3 and 4."""
    a, b = (1.0, 2.0), (4.0, 6.0)
    assert node_distance(a, b, Metric.CHESSBOARD) == 4.0
    assert node_distance(a, b, Metric.CITY_BLOCK) == 7.0
    assert node_distance(a, b, Metric.EUCLIDEAN) == 5.0
    assert math.isclose(node_distance(a, b, Metric.CHAMFER), 4.0 + 3.0 * (math.sqrt(2) - 1))


def test_grid_without_obstacles_is_infinitely_far() -> None:
    empty = np.zeros((5, 7), dtype=bool)
    for metric in Metric:
        assert np.all(np.isinf(distance_transform(empty, metric)))
    assert np.all(normalized_map(euclidean_transform(empty), 1.0, 10.0) == 1.0)


def test_mask_transform_rejects_bad_input() -> None:
    with pytest.raises(TypeError):
        chessboard_transform(np.zeros((3, 3), dtype=np.int64))
    with pytest.raises(ValueError):
        chessboard_transform(np.zeros((0, 3), dtype=bool))
    with pytest.raises(ValueError):
        mask_transform(np.ones((3, 3), dtype=bool), 1.0, 0.0)
    with pytest.raises(ValueError):
        normalized_map(np.zeros((2, 2)), 1.0, 0.0)


def test_normalized_map_is_zero_on_obstacles_linear_then_saturated() -> None:
    grid = np.zeros((1, 60), dtype=bool)
    grid[0, 0] = True
    norm = normalized_map(euclidean_transform(grid), cell_m=2.0, saturation_m=50.0)
    assert norm[0, 0] == 0.0
    assert norm[0, 10] == pytest.approx(20.0 / 50.0)
    assert norm[0, 25] == 1.0 and np.all(norm[0, 25:] == 1.0)
    assert np.all(np.diff(norm[0]) >= 0.0)
    assert norm.min() >= 0.0 and norm.max() <= 1.0


def test_compile_kernels_compiles_the_scan() -> None:
    from sna.mapping import distance

    distance.compile_kernels()
    assert distance._two_pass_scan.signatures
