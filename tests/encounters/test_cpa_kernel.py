"""The chunk kernel of the DAA observer against the numpy code it replaced (an oracle test):
bit for bit, over families of ownship tracks (straight, turning, hovering, with repeated points),
obstacles (static near and far, constant velocity, on tracks) and chunk sequences, so that the
skipped blocks are shown to change nothing."""

from __future__ import annotations

import numpy as np
import pytest

from sna.encounters.cpa_kernel import BLOCK, measure_chunk
from sna.encounters.metrics import segment_horizontal_min


def _reference(times, own, motion, tracks, best, mover):  # type: ignore[no-untyped-def]
    """The observer's numpy measurement before the kernel (``_positions`` and ``_measure``)."""
    base, vel, t_ref = motion
    track_pos, slot = tracks
    best_h, t_cpa, dz_cpa = best
    positions = base[None] + vel[None] * (times[:, None] - t_ref[None])[:, :, None]
    for k in np.flatnonzero(slot >= 0):
        positions[:, k] = track_pos[:, slot[k]]
    rel = positions - own[:, None, :]
    r0, d = rel[:-1], rel[1:] - rel[:-1]
    t0, dt = times[:-1, None], (times[1:] - times[:-1])[:, None]
    u, h = segment_horizontal_min(r0, d)
    cols = np.arange(h.shape[1])
    first = np.argmin(h, axis=0)
    h_min = h[first, cols]
    better = h_min < best_h
    if better.any():
        i, k = first[better], cols[better]
        best_h[k] = h_min[better]
        t_cpa[k] = t0[i, 0] + u[i, k] * dt[i, 0]
        dz_cpa[k] = r0[i, k, 2] + u[i, k] * d[i, k, 2]
    return h[:, mover], r0[:, mover], d[:, mover]


def _ownship(rng: np.random.Generator, n: int, kind: str) -> tuple[np.ndarray, np.ndarray]:
    dt = 1.0 / rng.choice([60.0, 120.0, 7.0])
    times = rng.uniform(0.0, 100.0) + dt * np.arange(n)
    speed = rng.uniform(5.0, 40.0)
    heading = rng.uniform(0.0, 2.0 * np.pi) + (rng.uniform(-0.3, 0.3) * np.arange(n) * dt)
    if kind == "straight":
        heading = np.full(n, heading[0])
    step = speed * dt * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    if kind == "hover":  # still steps (shorter than the kernel's epsilon) and repeated points
        step[rng.uniform(size=n) < 0.5] = 0.0
        step[rng.uniform(size=n) < 0.2] *= 1e-8
    own = np.zeros((n, 3))
    own[:, :2] = rng.uniform(-3000.0, 3000.0, 2) + np.cumsum(step, axis=0)
    own[:, 2] = 100.0 + np.cumsum(rng.normal(0.0, 0.3, n))
    return times, own


def _obstacles(rng: np.random.Generator, own: np.ndarray, n: int) -> tuple:  # type: ignore[type-arg]
    """Static ones near the track (some exactly on it) and far, movers and tracked ones."""
    near = own[rng.integers(0, len(own), n), :] + rng.normal(0.0, 30.0, (n, 3))
    far = rng.uniform(-8000.0, 8000.0, (n, 3))
    base = np.where(rng.uniform(size=(n, 1)) < 0.6, near, far)
    base[: n // 10] = own[rng.integers(0, len(own), n // 10)]
    vel = np.zeros((n, 3))
    t_ref = np.zeros(n)
    moving = rng.uniform(size=n) < 0.25
    vel[moving] = rng.normal(0.0, 20.0, (moving.sum(), 3))
    t_ref[moving] = rng.uniform(0.0, 50.0, moving.sum())
    on_track = np.flatnonzero(moving)[: max(1, moving.sum() // 3)]
    slot = np.full(n, -1, np.int64)
    slot[on_track] = np.arange(len(on_track))
    track_pos = base[None, on_track] + rng.normal(0.0, 5.0, (len(own), len(on_track), 3)).cumsum(0)
    return (base, vel, t_ref), (track_pos, slot), ~moving, np.flatnonzero(moving)


def _same(got: np.ndarray, want: np.ndarray) -> bool:
    """Bit for bit (the sign of a zero included), a NaN matching any NaN."""
    nan = np.isnan(want)
    bits = [np.ascontiguousarray(a[~nan], np.float64).view(np.uint64) for a in (got, want)]
    return got.shape == want.shape and np.array_equal(np.isnan(got), nan) and np.array_equal(*bits)


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("kind", ["straight", "turning", "hover"])
def test_the_kernel_measures_every_chunk_bit_for_bit_as_numpy_did(seed: int, kind: str) -> None:
    rng = np.random.default_rng(seed)
    n_steps = int(rng.choice([2, 3, BLOCK, BLOCK + 1, 5 * BLOCK + 7, 1025]))
    times, own = _ownship(rng, 3 * n_steps, kind)
    motion, tracks, static, mover = _obstacles(rng, own, int(rng.integers(1, 60)))
    n = static.size
    kernel_best = (np.full(n, np.inf), np.full(n, np.nan), np.full(n, np.nan))
    numpy_best = tuple(b.copy() for b in kernel_best)
    for c in range(3):  # three chunks in a row, sharing their end points
        sl = slice(c * n_steps, (c + 1) * n_steps + 1)
        chunk_tracks = (np.ascontiguousarray(tracks[0][sl]), tracks[1])
        got = measure_chunk(times[sl], own[sl], motion, chunk_tracks, static, kernel_best, mover)
        want = _reference(times[sl], own[sl], motion, chunk_tracks, numpy_best, mover)
        for g, w in zip((*got, *kernel_best), (*want, *numpy_best), strict=True):
            assert _same(g, w)
    assert np.isfinite(kernel_best[0]).all()


def test_a_nan_position_keeps_the_best_as_numpy_argmin_did() -> None:
    rng = np.random.default_rng(5)
    times, own = _ownship(rng, 200, "turning")
    own[rng.integers(0, 200, 3), rng.integers(0, 2, 3)] = np.nan
    motion, tracks, static, mover = _obstacles(rng, own[:1], 30)
    tracks = (np.zeros((200, tracks[0].shape[1], 3)), tracks[1])
    best = (rng.uniform(0.0, 100.0, 30), np.zeros(30), np.zeros(30))
    kernel_best = tuple(b.copy() for b in best)
    got = measure_chunk(times, own, motion, tracks, static, kernel_best, mover)
    want = _reference(times, own, motion, tracks, best, mover)
    for g, w in zip((*got, *kernel_best), (*want, *best), strict=True):
        assert _same(g, w)
    assert np.isnan(got[0]).any()
