"""Exactness of the incremental EDT: after EVERY update it equals a full recompute bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.ndimage
from hypothesis import given, settings
from hypothesis import strategies as st

from sna.mapping.incremental import IncrementalEDT, truncated_squared_edt
from sna.mapping.occupancy import GridSpec


def oracle(occupied: np.ndarray, d_max: int) -> np.ndarray:
    """Independent reference: exact integer squared distances from scipy's FEATURE transform
    (the index of the nearest obstacle), truncated at d_max**2; d_max**2 without obstacles."""
    cap = d_max * d_max
    if not occupied.any():
        return np.full(occupied.shape, cap, dtype=np.int64)
    _, (fy, fx) = scipy.ndimage.distance_transform_edt(~occupied, return_indices=True)
    iy, ix = np.indices(occupied.shape)
    return np.minimum((fy - iy) ** 2 + (fx - ix) ** 2, cap)


def assert_exact(edt: IncrementalEDT) -> None:
    ref = oracle(edt.occupied, edt.d_max_cells)
    assert edt.sq_cells.dtype == np.int64
    assert np.array_equal(edt.sq_cells, ref)
    # The contract in terms of the float EDT as the brief states it (rint removes sqrt noise).
    if edt.occupied.any():
        flt = scipy.ndimage.distance_transform_edt(~edt.occupied)
        assert np.array_equal(
            edt.sq_cells, np.minimum(np.rint(flt**2), edt.d_max_cells**2).astype(np.int64)
        )


@st.composite
def cell_sets(draw: st.DrawFn, shape: tuple[int, int], occupied: np.ndarray | None) -> np.ndarray:
    """Up to 12 cells, biased to edges and corners, or a subset of the occupied cells."""
    ny, nx = shape
    if occupied is not None:
        present = np.argwhere(occupied)
        if present.shape[0] == 0 or draw(st.integers(0, 9)) == 0:
            # removing free cells must be a harmless no-op
            pass
        else:
            idx = draw(st.lists(st.integers(0, present.shape[0] - 1), min_size=1, max_size=12))
            return present[idx]
    coord_y = st.one_of(st.sampled_from([0, ny - 1]), st.integers(0, ny - 1))
    coord_x = st.one_of(st.sampled_from([0, nx - 1]), st.integers(0, nx - 1))
    cells = draw(st.lists(st.tuples(coord_y, coord_x), min_size=0, max_size=12))
    return np.array(cells, dtype=np.int64).reshape(-1, 2)


@settings(max_examples=250, deadline=None)
@given(st.data())
def test_random_insert_remove_sequences_stay_exact_after_every_update(data: st.DataObject) -> None:
    ny = data.draw(st.integers(1, 45), label="ny")
    nx = data.draw(st.integers(1, 45), label="nx")
    d_max = data.draw(st.integers(1, 14), label="d_max")
    start_dense = data.draw(st.sampled_from([0.0, 0.0, 0.02, 0.15]), label="density")
    seed = data.draw(st.integers(0, 2**32 - 1), label="seed")
    initial = np.random.default_rng(seed).random((ny, nx)) < start_dense
    edt = IncrementalEDT((ny, nx), d_max, initial)
    assert_exact(edt)
    history: list[np.ndarray] = []
    for _ in range(data.draw(st.integers(1, 14), label="steps")):
        kind = data.draw(st.sampled_from(["insert", "remove", "reinsert", "both"]))
        if kind == "insert":
            edt.insert(data.draw(cell_sets((ny, nx), None)))
        elif kind == "remove":
            cells = data.draw(cell_sets((ny, nx), edt.occupied))
            edt.remove(cells)
            history.append(cells)
        elif kind == "reinsert" and history:
            edt.insert(history.pop())
        else:
            edt.update(
                insert=data.draw(cell_sets((ny, nx), None)),
                remove=data.draw(cell_sets((ny, nx), edt.occupied)),
            )
        assert_exact(edt)


def test_every_update_path_is_exercised_and_exact() -> None:
    """Scripted so each internal method (stamp, brute, window, full) runs at least once."""
    rng = np.random.default_rng(0)
    occ = rng.random((300, 300)) < 0.1
    edt = IncrementalEDT(occ.shape, 16, occ)
    assert_exact(edt)
    present = np.argwhere(edt.occupied)
    blob = present[(np.abs(present - 150) < 20).all(axis=1)]
    seen = set()
    for action, cells in (
        ("remove", blob),  # many overlapping removals in dense obstacles: windowed EDT
        ("insert", blob),  # a few dozen inserts: stamps
        ("remove", present[:3]),  # three removals near the south edge: brute force
        ("insert", np.argwhere(rng.random((300, 300)) < 0.1)),  # thousands: full recompute
        ("remove", np.argwhere(edt.occupied)[::2]),  # half of everything: full recompute
        ("remove", np.argwhere(edt.occupied)),  # everything: empty grid
        ("insert", np.array([[0, 0], [299, 299], [0, 299], [299, 0]])),  # corners
    ):
        stats = getattr(edt, action)(cells)
        seen.add(stats.method)
        assert_exact(edt)
    assert seen == {"window", "stamp", "brute", "full"}


def test_single_cell_grid_and_saturation_of_one_cell() -> None:
    edt = IncrementalEDT((1, 1), 1)
    assert edt.sq_cells.tolist() == [[1]]
    edt.insert(np.array([[0, 0]]))
    assert edt.sq_cells.tolist() == [[0]]
    edt.remove(np.array([[0, 0]]))
    assert edt.sq_cells.tolist() == [[1]]


def test_isolated_obstacle_removed_leaves_a_flat_map() -> None:
    edt = IncrementalEDT((70, 80), 32)
    edt.insert(np.array([[35, 40]]))
    assert edt.sq_cells[35, 40 + 5] == 25
    assert edt.sq_cells[35, 79] == 32 * 32
    edt.remove(np.array([[35, 40]]))
    assert np.all(edt.sq_cells == 32 * 32)
    assert edt.normalized().max() == 1.0


def test_noop_updates_and_views_stay_valid() -> None:
    edt = IncrementalEDT((20, 20), 5)
    view = edt.sq_cells
    assert edt.remove(np.array([[3, 3]])).method == "none"
    edt.insert(np.array([[3, 3], [3, 3]]))  # duplicates count once
    assert edt.last.changed_cells == 1
    assert edt.insert(np.array([[3, 3]])).method == "none"
    edt.insert(np.argwhere(np.ones((20, 20), dtype=bool)))  # forces a full recompute
    assert view is edt.sq_cells and np.all(view == 0)
    assert_exact(edt)


def test_update_removes_then_inserts() -> None:
    edt = IncrementalEDT((10, 10), 4)
    edt.insert(np.array([[5, 5]]))
    edt.update(insert=np.array([[5, 5], [1, 1]]), remove=np.array([[5, 5]]))
    assert edt.occupied[5, 5] and edt.occupied[1, 1]
    assert_exact(edt)


def test_distance_and_normalized_views() -> None:
    edt = IncrementalEDT((9, 9), 4)
    edt.insert(np.array([[4, 4]]))
    assert edt.distance_cells()[4, 7] == 3.0
    assert edt.normalized()[4, 7] == 0.75
    assert edt.normalized()[0, 0] == 1.0  # sqrt(32) > 4: saturated


def test_bad_arguments() -> None:
    with pytest.raises(ValueError):
        IncrementalEDT((0, 5), 3)
    with pytest.raises(ValueError):
        IncrementalEDT((5, 5), 0)
    with pytest.raises(ValueError):
        IncrementalEDT((5, 5), 2.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        IncrementalEDT((5, 5), 2, np.zeros((4, 5), dtype=bool))
    edt = IncrementalEDT((5, 5), 2)
    with pytest.raises(IndexError):
        edt.insert(np.array([[5, 0]]))
    with pytest.raises(IndexError):
        edt.remove(np.array([[0, -1]]))


def test_full_recompute_helper_matches_oracle() -> None:
    occ = np.random.default_rng(4).random((64, 48)) < 0.01
    assert np.array_equal(truncated_squared_edt(occ, 9), oracle(occ, 9))
    assert np.all(truncated_squared_edt(np.zeros((3, 3), dtype=bool), 9) == 81)


def test_scattered_batches_on_a_larger_grid_stay_exact() -> None:
    """The benchmark's setting scaled down: 1 % occupied, saturation 32 cells, batches of
    scattered removals (several independent groups) and inserts."""
    rng = np.random.default_rng(21)
    occ = rng.random((260, 300)) < 0.01
    edt = IncrementalEDT(occ.shape, 32, occ)
    for k in (1, 10, 40):
        present = np.argwhere(edt.occupied)
        gone = present[rng.choice(present.shape[0], k, replace=False)]
        edt.remove(gone)
        assert_exact(edt)
        free = np.argwhere(~edt.occupied)
        edt.insert(free[rng.choice(free.shape[0], k, replace=False)])
        assert_exact(edt)
        edt.insert(gone)
        assert_exact(edt)


def test_for_grid_covers_the_saturation_distance() -> None:
    spec = GridSpec((0.0, 0.0), 2.5, (30, 40))
    assert IncrementalEDT.for_grid(spec, 40.0).d_max_cells == 16
    assert IncrementalEDT.for_grid(spec, 41.0).d_max_cells == 17
    assert IncrementalEDT.for_grid(spec, 1.0).shape == (30, 40)
    with pytest.raises(ValueError):
        IncrementalEDT.for_grid(spec, 0.0)


def test_compile_kernels_compiles_the_removal_kernel() -> None:
    from sna.mapping import incremental

    incremental.compile_kernels()
    assert incremental._brute_min.signatures
