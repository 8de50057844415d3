"""The closest points of approach of one chunk of control steps, in one numba kernel (issue 16).

:class:`sna.encounters.metrics.EncounterObserver` measures every straight control step against
every obstacle. It did so with numpy over arrays of (steps x obstacles x 3) temporaries; this
kernel does the same arithmetic, operation for operation and in the same order, in loops (so
every result is bit-identical: +, -, *, / and the libm ``hypot`` that ``np.hypot`` calls too),
and skips the work that provably cannot change a result:

- A static obstacle's horizontal minimum over a block of steps is at least its distance to the
  bounding box of the ownship's positions in that block (the segments lie inside it). A block
  whose bound exceeds both the obstacle's best so far and the smallest distance computed in
  the chunk's most promising block, by a margin far above the rounding error, cannot hold the
  chunk's first smallest distance, so it is not measured; the others are measured in time
  order and the first smallest one below the best so far is kept, as ``np.argmin`` did.
- Moving obstacles are measured at every step (their volume entries need every step's
  distance); their per-step values are returned for :meth:`EncounterObserver._entries`.

Non-finite inputs turn the bounds off (every step measured, a NaN distance keeps the obstacle's
best as it was, as with ``np.argmin``'s first NaN).
"""

from __future__ import annotations

import math

import numpy as np

from sna.kernel_cache import njit

__all__ = ["BLOCK", "compile_kernels", "measure_chunk"]

_EPS = 1e-12  # sna.encounters.metrics._EPS: a step shorter than this has no direction
BLOCK = 32
"""Steps per bounding box of the ownship's positions."""
_MARGIN = 1e-6
"""The bounds' margin relative to the magnitude of the coordinates (m, plus 1 m): a computed
distance errs by about 1e-15 of it."""

_jit = njit(nogil=True)


@_jit
def _clip01(x):
    """``np.clip(x, 0.0, 1.0)`` exactly (NaN kept, -0.0 to 0.0, as numpy's max then min)."""
    if not math.isnan(x):
        x = x if x > 0.0 else 0.0
    if not math.isnan(x):
        x = x if x < 1.0 else 1.0
    return x


@_jit
def _segment(r0e, r0n, de, dn):
    """:func:`sna.encounters.metrics.segment_horizontal_min` of one segment: (u, distance)."""
    a = de * de + dn * dn
    u = 0.0 if a <= _EPS else _clip01(-(r0e * de + r0n * dn) / a)
    return u, math.hypot(r0e + u * de, r0n + u * dn)


@_jit
def _rel(times, own, motion, track, i, c):
    """The obstacle's position minus the ownship's at step ``i``, axis ``c`` (as
    ``EncounterObserver._positions(times) - own``): on its ``track`` (steps x 3) when that has
    rows, else ``base + vel (t - t_ref)`` from ``motion`` (base and vel: 3 each, t_ref)."""
    if track.shape[0]:
        return track[i, c] - own[i, c]
    return (motion[c] + motion[3 + c] * (times[i] - motion[6])) - own[i, c]


@_jit
def _scan(times, own, motion, track, i0, i1, best):
    """Segments ``i0 <= i < i1`` of one obstacle: the first one whose distance is below
    ``best`` and below every earlier one's, as (index or -1, distance, u, saw a NaN)."""
    found = -1
    found_u = 0.0
    nan = False
    r1e = _rel(times, own, motion, track, i0, 0)
    r1n = _rel(times, own, motion, track, i0, 1)
    for i in range(i0, i1):
        r0e, r0n = r1e, r1n
        r1e = _rel(times, own, motion, track, i + 1, 0)
        r1n = _rel(times, own, motion, track, i + 1, 1)
        u, h = _segment(r0e, r0n, r1e - r0e, r1n - r0n)
        if math.isnan(h):
            nan = True
        elif h < best:
            best, found, found_u = h, i, u
    return found, best, found_u, nan


@_jit
def _boxes(own, n_steps):
    """Per block of ``BLOCK`` segments: the bounding box of the ownship's positions (east,
    north: lo, hi) of its segments' ends."""
    nb = (n_steps + BLOCK - 1) // BLOCK
    box = np.empty((nb, 4))
    for b in range(nb):
        i0 = b * BLOCK
        i1 = min(i0 + BLOCK, n_steps)
        lo_e = hi_e = own[i0, 0]
        lo_n = hi_n = own[i0, 1]
        for i in range(i0 + 1, i1 + 1):
            lo_e = min(lo_e, own[i, 0])
            hi_e = max(hi_e, own[i, 0])
            lo_n = min(lo_n, own[i, 1])
            hi_n = max(hi_n, own[i, 1])
        box[b, 0], box[b, 1], box[b, 2], box[b, 3] = lo_e, hi_e, lo_n, hi_n
    return box


@_jit
def _bounds(box, pe, pn):
    """The distance from (``pe``, ``pn``) to each block's box, and the margin to allow."""
    nb = box.shape[0]
    lb = np.empty(nb)
    scale = 1.0 + abs(pe) + abs(pn)
    for b in range(nb):
        ex = max(max(box[b, 0] - pe, pe - box[b, 1]), 0.0)
        ey = max(max(box[b, 2] - pn, pn - box[b, 3]), 0.0)
        lb[b] = math.sqrt(ex * ex + ey * ey)
        scale = max(scale, 1.0 + max(abs(box[b, 0]), abs(box[b, 1])))
        scale = max(scale, 1.0 + max(abs(box[b, 2]), abs(box[b, 3])))
    return lb, _MARGIN * scale


@_jit
def _pruned(times, own, motion, track, box, best):
    """One static obstacle over the chunk, skipping the blocks that cannot hold its first
    smallest distance: as :func:`_scan` over every segment."""
    n_steps = times.shape[0] - 1
    lb, margin = _bounds(box, motion[0], motion[1])
    first = int(np.argmin(lb))
    if not lb[first] <= best + margin:
        return -1, best, 0.0, False
    _, cap, _, _ = _scan(
        times, own, motion, track, first * BLOCK, min(first * BLOCK + BLOCK, n_steps), best
    )
    found, found_u = -1, 0.0
    for b in range(lb.shape[0]):
        if lb[b] <= cap + margin:
            i0 = b * BLOCK
            i, h, u, _ = _scan(times, own, motion, track, i0, min(i0 + BLOCK, n_steps), best)
            if i >= 0:
                best, found, found_u = h, i, u
    return found, best, found_u, False


@_jit
def _finite(a):
    for x in a.ravel():
        if not math.isfinite(x):
            return False
    return True


@_jit
def _movers(times, own, motions, tracks, slot, mover, h_m, r0_m, d_m):
    """Every step of the moving obstacles: their distances, relative positions and steps."""
    for m in range(mover.shape[0]):
        k = mover[m]
        track = tracks[:, slot[k], :] if slot[k] >= 0 else tracks[:0, 0, :]
        for i in range(times.shape[0] - 1):
            for c in range(3):
                r0 = _rel(times, own, motions[k], track, i, c)
                r0_m[i, m, c] = r0
                d_m[i, m, c] = _rel(times, own, motions[k], track, i + 1, c) - r0
            h_m[i, m] = _segment(r0_m[i, m, 0], r0_m[i, m, 1], d_m[i, m, 0], d_m[i, m, 1])[1]


@_jit
def _measure_kernel(times, own, motions, tracks, slot, static, best_h, t_cpa, dz_cpa):
    n_steps = times.shape[0] - 1
    bound = _finite(times) and _finite(own)
    box = _boxes(own, n_steps)
    for k in range(motions.shape[0]):
        motion = motions[k]
        track = tracks[:, slot[k], :] if slot[k] >= 0 else tracks[:0, 0, :]
        if bound and static[k] and math.isfinite(motion[0]) and math.isfinite(motion[1]):
            i, h, u, nan = _pruned(times, own, motion, track, box, best_h[k])
        else:
            i, h, u, nan = _scan(times, own, motion, track, 0, n_steps, best_h[k])
        if i >= 0 and not nan:
            best_h[k] = h
            t_cpa[k] = times[i] + u * (times[i + 1] - times[i])
            r0 = _rel(times, own, motion, track, i, 2)
            dz_cpa[k] = r0 + u * (_rel(times, own, motion, track, i + 1, 2) - r0)


def measure_chunk(
    times: np.ndarray,
    own: np.ndarray,
    motion: tuple[np.ndarray, np.ndarray, np.ndarray],
    tracks: tuple[np.ndarray, np.ndarray],
    static: np.ndarray,
    best: tuple[np.ndarray, np.ndarray, np.ndarray],
    mover: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One chunk of ``times`` (s, >= 2) and the ownship's ``own`` ENU positions (m, times x 3)
    against every obstacle, moving as ``motion`` = (base, vel, t_ref): ``base + vel (t -
    t_ref)``, or, where ``tracks`` = (positions: times x tracks x 3, slot per obstacle, -1 for
    none) names a slot, at those positions. ``best`` = (best_h, t_cpa, dz_cpa) per obstacle is
    updated in place: a smaller horizontal minimum (the first smallest step of the chunk) and
    its time and vertical separation. ``static`` marks the obstacles whose blocks may be
    skipped. Returns, for the obstacles ``mover`` (indices), every step's distance (steps x
    movers), relative position at the start and change over the step (steps x movers x 3)."""
    base, vel, t_ref = motion
    motions = np.concatenate((base, vel, t_ref[:, None]), axis=1)  # base, vel, t_ref per row
    track_pos, slot = tracks
    best_h, t_cpa, dz_cpa = best
    if track_pos.shape[1] == 0:  # a column to slice the empty tracks from
        track_pos = np.zeros((times.shape[0], 1, 3))
    _measure_kernel(times, own, motions, track_pos, slot, static, best_h, t_cpa, dz_cpa)
    n = times.shape[0] - 1
    h_m = np.empty((n, mover.size))
    r0_m, d_m = np.empty((n, mover.size, 3)), np.empty((n, mover.size, 3))
    if mover.size:
        _movers(times, own, motions, track_pos, slot, mover, h_m, r0_m, d_m)
    return h_m, r0_m, d_m


def compile_kernels() -> None:
    """Compile the chunk kernels now instead of at the first measurement (see
    :func:`sna.world.raycast.compile_kernels`)."""
    times = np.arange(3.0)
    own = np.zeros((3, 3))
    base, vel, t_ref = np.ones((2, 3)), np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), np.zeros(2)
    tracks = (np.zeros((3, 0, 3)), np.full(2, -1, np.int64))
    best = (np.full(2, np.inf), np.full(2, np.nan), np.full(2, np.nan))
    static = np.array([True, False])
    measure_chunk(times, own, (base, vel, t_ref), tracks, static, best, np.array([1], np.int64))
