"""Scan coverage: how much of the corridor ahead the beam has looked at (issue 4, section 4).

Definition (horizontal plane, ENU metres). At evaluation time ``t_s`` the *corridor* is the
rectangle ahead of the aircraft along ``heading_rad`` (the path tangent, clockwise from north):
along-track distance ``s`` in ``[near_m, far_m]`` (default 150-360 m: Table 2's closest
category to the laser's range, Table 1) and cross-track offset ``l`` in ``[-width_m/2,
+width_m/2]``, measured from ``position_en_m``. It is cut into ``n_along x n_across`` equal
cells. Each laser sample taken in the window ``t_s - window_s < t <= t_s`` is a *beam segment*:
from its origin to its return point, or to its full ``max_range_m`` when it had no return (the
beam did look that far and saw nothing), projected onto the horizontal plane. A cell is *swept*
when at least one beam segment crosses it (exact segment-rectangle test). Coverage is the
fraction of swept cells, in [0, 1].

Consequences, on purpose: a beam that ends on an obstacle or on the ground before the corridor
sweeps nothing behind that point (occlusion); a beam that points far up or down still projects
onto the plane (altitude is not part of the corridor); a steady beam along the tangent sweeps one
column of cells, so straight flight gives about ``1 / n_across`` -- the paper's point-sensor
problem that the scan weave answers.

Pure: arrays in, a float out. The caller picks the samples (only perceived fields are used:
time, origin, direction, measured range).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from sna.kernel_cache import njit
from sna.sensing.laser import LaserSample, PerceivedSample

__all__ = [
    "DEFAULT_NEAR_M",
    "DEFAULT_WIDTH_M",
    "DEFAULT_WINDOW_S",
    "CoverageTracker",
    "compile_kernels",
    "corridor_coverage",
    "corridor_coverage_reference",
    "segments_from_samples",
]


DEFAULT_WIDTH_M = 60.0
"""Default corridor width: +-30 m, about the lateral reach of Table 2's mildest drift (5 deg)
at the laser's 360 m (360 tan 5 deg = 31 m), i.e. where an avoidance path could take the
aircraft."""
DEFAULT_NEAR_M = 150.0
"""Where the corridor starts ahead (Table 2's closest category boundary): a laser that reaches
no farther covers no corridor, and the coverage metric does not apply (null)."""

DEFAULT_WINDOW_S = 10.0
"""Default look-back: the time to fly the 150-360 m band's depth (210 m) at 20 m/s."""


class CoverageTracker:
    """Keeps the beam segments of the last ``window_s`` seconds and reports
    :func:`corridor_coverage` of the corridor ahead. Explicit state: a ring buffer of
    ``capacity`` segments (enough for ``window_s`` at 200 Hz by default); reads only the
    perceived fields of a sample."""

    __slots__ = ("_a", "_b", "_n", "_next", "_pending", "_t", "far_m", "max_range_m", "near_m",
                 "width_m", "window_s")  # fmt: skip

    def __init__(
        self,
        *,
        window_s: float = DEFAULT_WINDOW_S,
        width_m: float = DEFAULT_WIDTH_M,
        near_m: float = DEFAULT_NEAR_M,
        far_m: float = 360.0,
        max_range_m: float = 360.0,
        capacity: int | None = None,
    ) -> None:
        _check(window_s, width_m, near_m, far_m, 1, 1)
        cap = capacity if capacity is not None else math.ceil(window_s * 200.0) + 1
        if cap < 1:
            raise ValueError(f"CoverageTracker: capacity must be >= 1, got {cap}")
        self.window_s, self.width_m = float(window_s), float(width_m)
        self.near_m, self.far_m, self.max_range_m = float(near_m), float(far_m), max_range_m
        self._t = np.full(cap, -np.inf)
        self._a = np.zeros((cap, 2))
        self._b = np.zeros((cap, 2))
        self._n = 0
        self._next = 0
        self._pending: list[float] = []  # (t, start east, north, end east, north) per sample

    def add(self, sample: LaserSample | PerceivedSample) -> None:
        """Record one sample's horizontal beam segment (the oldest falls out when full).
        Segments wait in a flat list until the ring buffer is read (one array write per
        evaluation instead of five scalar writes per sample: the same numbers)."""
        o, d = sample.origin_enu_m, sample.direction_enu
        r = self.max_range_m if sample.range_m is None else sample.range_m
        self._pending += (sample.t_s, o[0], o[1], o[0] + r * d[0], o[1] + r * d[1])

    def _flush(self) -> None:
        """Write the waiting segments into the ring buffer, in order (the last ``capacity``
        of them when more wait: the earlier ones would be overwritten anyway)."""
        pending = self._pending
        if not pending:
            return
        cap = self._t.shape[0]
        count = len(pending) // 5
        rows = np.array(pending[-5 * cap :], dtype=float).reshape(-1, 5)
        idx = (self._next + (count - len(rows)) + np.arange(len(rows))) % cap
        self._t[idx] = rows[:, 0]
        self._a[idx] = rows[:, 1:3]
        self._b[idx] = rows[:, 3:5]
        self._next = (self._next + count) % cap
        self._n = min(self._n + count, cap)
        pending.clear()

    def coverage(self, t_s: float, position_en_m: tuple[float, float], heading_rad: float) -> float:
        """Coverage in [0, 1] of the corridor ahead of ``position_en_m`` along
        ``heading_rad`` (the path tangent) at ``t_s``."""
        self._flush()
        return corridor_coverage(
            t_s, position_en_m, heading_rad, self._t, self._a, self._b,
            window_s=self.window_s, width_m=self.width_m, near_m=self.near_m, far_m=self.far_m,
        )  # fmt: skip


def segments_from_samples(
    samples: Iterable[LaserSample | PerceivedSample], max_range_m: float = 360.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t_s (n,), start_en_m (n, 2), end_en_m (n, 2))`` of the samples' horizontal beam
    segments (return point, or full ``max_range_m`` for a no-return)."""
    ts, a, b = [], [], []
    for smp in samples:
        o, d = smp.origin_enu_m, smp.direction_enu
        r = max_range_m if smp.range_m is None else smp.range_m
        ts.append(smp.t_s)
        a.append((o[0], o[1]))
        b.append((o[0] + r * d[0], o[1] + r * d[1]))
    return (
        np.asarray(ts, dtype=np.float64),
        np.asarray(a, dtype=np.float64).reshape(-1, 2),
        np.asarray(b, dtype=np.float64).reshape(-1, 2),
    )


def corridor_coverage_reference(
    t_s: float,
    position_en_m: tuple[float, float],
    heading_rad: float,
    sample_t_s: np.ndarray,
    start_en_m: np.ndarray,
    end_en_m: np.ndarray,
    *,
    window_s: float,
    width_m: float,
    near_m: float = 150.0,
    far_m: float = 360.0,
    n_along: int = 21,
    n_across: int = 20,
) -> float:
    """The obvious reference of :func:`corridor_coverage`: every segment against every cell
    (closed rectangles, Liang-Barsky), vectorized numpy. Slow; for tests."""
    _check(window_s, width_m, near_m, far_m, n_along, n_across)
    ts = np.asarray(sample_t_s, dtype=np.float64).reshape(-1)
    keep = (ts > t_s - window_s) & (ts <= t_s)
    if not keep.any():
        return 0.0
    a = np.asarray(start_en_m, dtype=np.float64).reshape(-1, 2)[keep]
    b = np.asarray(end_en_m, dtype=np.float64).reshape(-1, 2)[keep]
    # corridor frame: s along heading, l to the right of it
    ex, ey = math.sin(heading_rad), math.cos(heading_rad)
    px, py = position_en_m
    s0 = (a[:, 0] - px) * ex + (a[:, 1] - py) * ey
    l0 = (a[:, 0] - px) * ey - (a[:, 1] - py) * ex
    s1 = (b[:, 0] - px) * ex + (b[:, 1] - py) * ey
    l1 = (b[:, 0] - px) * ey - (b[:, 1] - py) * ex
    reach = (
        (np.maximum(s0, s1) >= near_m)
        & (np.minimum(s0, s1) <= far_m)
        & (np.maximum(l0, l1) >= -0.5 * width_m)
        & (np.minimum(l0, l1) <= 0.5 * width_m)
    )
    if not reach.any():
        return 0.0
    s0, l0, s1, l1 = s0[reach], l0[reach], s1[reach], l1[reach]
    ds = (far_m - near_m) / n_along
    dl = width_m / n_across
    cs_lo = near_m + ds * np.arange(n_along)
    cl_lo = -0.5 * width_m + dl * np.arange(n_across)
    # Liang-Barsky clip of every segment (axis 0) against every cell (axes 1, 2)
    S0 = s0[:, None, None]
    L0 = l0[:, None, None]
    DS = (s1 - s0)[:, None, None]
    DL = (l1 - l0)[:, None, None]
    lo = np.zeros((s0.shape[0], n_along, n_across))
    hi = np.ones_like(lo)
    for org, dd, low, size in (
        (S0, DS, cs_lo[None, :, None], ds),
        (L0, DL, cl_lo[None, None, :], dl),
    ):
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (low - org) / dd
            tb = (low + size - org) / dd
        tmin = np.minimum(ta, tb)
        tmax = np.maximum(ta, tb)
        par = np.broadcast_to(dd == 0.0, lo.shape)
        inside = (org >= low) & (org <= low + size)
        tmin = np.where(par, np.where(inside, -np.inf, np.inf), tmin)
        tmax = np.where(par, np.where(inside, np.inf, -np.inf), tmax)
        lo = np.maximum(lo, tmin)
        hi = np.minimum(hi, tmax)
    swept = (lo <= hi).any(axis=0)
    return float(swept.mean())


def _check(
    window_s: float, width_m: float, near_m: float, far_m: float, n_along: int, n_across: int
) -> None:
    if not (window_s > 0.0 and width_m > 0.0 and 0.0 <= near_m < far_m):
        raise ValueError(
            f"corridor_coverage: need window_s > 0, width_m > 0, 0 <= near_m < far_m; got "
            f"{window_s}, {width_m}, {near_m}, {far_m}"
        )
    if n_along < 1 or n_across < 1:
        raise ValueError("corridor_coverage: n_along and n_across must be >= 1")


@njit(nogil=True)
def _sweep(gx0, gy0, gx1, gy1, na, nc, swept):  # grid units: cells are unit squares
    for k in range(gx0.shape[0]):
        x0 = gx0[k]
        y0 = gy0[k]
        dx = gx1[k] - x0
        dy = gy1[k] - y0
        lo = 0.0
        hi = 1.0
        ok = True
        for o, d, top in ((x0, dx, float(na)), (y0, dy, float(nc))):
            if d == 0.0:
                if o < 0.0 or o > top:
                    ok = False
            else:
                a = (0.0 - o) / d
                b = (top - o) / d
                if a > b:
                    a, b = b, a
                lo = max(lo, a)
                hi = min(hi, b)
        if not ok or lo > hi:
            continue
        px = x0 + lo * dx
        py = y0 + lo * dy
        i = min(max(int(px // 1.0), 0), na - 1)
        j = min(max(int(py // 1.0), 0), nc - 1)
        if dx > 0.0:
            si, tx, tdx = 1, (i + 1 - x0) / dx, 1.0 / dx
        elif dx < 0.0:
            si, tx, tdx = -1, (i - x0) / dx, -1.0 / dx
        else:
            si, tx, tdx = 0, math.inf, math.inf
        if dy > 0.0:
            sj, ty, tdy = 1, (j + 1 - y0) / dy, 1.0 / dy
        elif dy < 0.0:
            sj, ty, tdy = -1, (j - y0) / dy, -1.0 / dy
        else:
            sj, ty, tdy = 0, math.inf, math.inf
        while True:
            swept[i, j] = True
            if min(tx, ty) >= hi:
                break
            if tx < ty:
                i += si
                tx += tdx
            else:
                j += sj
                ty += tdy
            if i < 0 or i >= na or j < 0 or j >= nc:
                break


def corridor_coverage(
    t_s: float,
    position_en_m: tuple[float, float],
    heading_rad: float,
    sample_t_s: np.ndarray,
    start_en_m: np.ndarray,
    end_en_m: np.ndarray,
    *,
    window_s: float,
    width_m: float,
    near_m: float = 150.0,
    far_m: float = 360.0,
    n_along: int = 21,
    n_across: int = 20,
) -> float:
    """Fraction in [0, 1] of the corridor's cells swept by beam segments of the last
    ``window_s`` seconds (definition in the module docstring). ``sample_t_s`` (n,),
    ``start_en_m`` / ``end_en_m`` (n, 2) as from :func:`segments_from_samples`. Each segment
    walks the cells it crosses (2-D DDA); equal to :func:`corridor_coverage_reference` except
    for segments running exactly along a cell edge or through a corner."""
    _check(window_s, width_m, near_m, far_m, n_along, n_across)
    ts = np.asarray(sample_t_s, dtype=np.float64).reshape(-1)
    a = np.asarray(start_en_m, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(end_en_m, dtype=np.float64).reshape(-1, 2)
    corridor = (
        float(position_en_m[0]),
        float(position_en_m[1]),
        math.sin(heading_rad),
        math.cos(heading_rad),
        float(near_m),
        (far_m - near_m) / n_along,
        0.5 * width_m,
        width_m / n_across,
    )
    swept = np.zeros((n_along, n_across), dtype=np.bool_)
    _window_sweep(ts, a, b, float(t_s - window_s), float(t_s), corridor, swept)
    return float(swept.mean())


@njit(nogil=True)
def _grid(x, y, corridor):
    """A point in grid units of the corridor: the numpy expressions ``(s - near) / ds`` and
    ``(lat + width / 2) / dl`` of the corridor frame, operation for operation."""
    px, py, ex, ey, near, ds, half_w, dl = corridor
    s = (x - px) * ex + (y - py) * ey
    lat = (x - px) * ey - (y - py) * ex
    return (s - near) / ds, (lat + half_w) / dl


@njit(nogil=True)
def _window_sweep(ts, a, b, t_lo, t_hi, corridor, swept):
    """The segments of ``t_lo < t <= t_hi``, in grid units of the ``corridor`` (position,
    heading's sine and cosine, near edge, cell length, half width, cell width), swept into
    ``swept`` (:func:`_sweep`)."""
    n = 0
    for k in range(ts.shape[0]):
        if ts[k] > t_lo and ts[k] <= t_hi:
            n += 1
    gx0, gy0, gx1, gy1 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    q = 0
    for k in range(ts.shape[0]):
        if ts[k] > t_lo and ts[k] <= t_hi:
            gx0[q], gy0[q] = _grid(a[k, 0], a[k, 1], corridor)
            gx1[q], gy1[q] = _grid(b[k, 0], b[k, 1], corridor)
            q += 1
    _sweep(gx0, gy0, gx1, gy1, swept.shape[0], swept.shape[1], swept)


def compile_kernels() -> None:
    """Compile the cell-walk kernel now instead of at the first call (see
    :func:`sna.world.raycast.compile_kernels`)."""
    one = np.zeros(1)
    corridor_coverage(
        0.0,
        (0.0, 0.0),
        0.0,
        one,
        np.zeros((1, 2)),
        np.array([[0.0, 360.0]]),
        window_s=1.0,
        width_m=10.0,
    )
