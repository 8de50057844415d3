"""Replanning on the danger map (paper section IV.B and its outlook; issue 6, section 5).

:func:`replan` turns the distance map of the mapped obstacles into a new flight path from the
aircraft back onto the ORIGINAL path, in four steps:

1. **Rejoin goal.** The original path ahead of the aircraft (from its closest point ``s_a``, up
   to ``horizon_m``) is sampled every half cell. A sample is *free* when its cell lies in the
   grid and its centre is at least the planning clearance from every obstacle-cell centre. The
   first candidate goal is the first sample at or beyond ``s_a + look_ahead_m`` AND beyond the
   first blocked stretch of the original ahead, from which the original stays free for
   ``rejoin_lead + rejoin_free_m``; further candidates lie ``rejoin_step_m`` farther on (each
   moved on to the next sample that passes the same test), ``rejoin_candidates`` in all.
2. **Search.** A* (:func:`sna.avoidance.grid_search.plan_path`, cost = length plus the danger
   term) from the aircraft to the candidate goal with the planning clearance
   ``clearance_m + sqrt(2) cell_m + margin``: the pruned waypoint polyline then keeps
   ``clearance_m + margin`` from every occupied cell's square, and ``margin`` is what the
   smoothing may cut off a corner. A failed search tries the next candidate.
3. **Smoothing** into eq. (2) B-spline Bézier segments (:meth:`BezierPath.from_state`): the
   de Boor points are the aircraft position ``p``, a lead point ``p + lead · (sin χ, cos χ)``
   along its course χ (the path starts there, tangent to the course, with zero curvature), the
   pruned waypoints, and at the end ``Q = E - ℓ t_E`` and the junction ``E`` = the original
   path's point ``ℓ`` past the search goal, ``t_E`` its unit tangent there: the detour ends ON
   the original path, tangent to it. At every corner of that polyline with turn angle θ two
   "shoulder" points are placed on the adjacent legs at ``L(θ) = 2 sin(θ/2) / (κ_t cos²(θ/2))``
   from the corner: for a symmetric corner that is the uniform B-spline's curvature at the joint,
   ``2 sin(θ/2) / (L cos²(θ/2))``, set to the target ``κ_t``, and it cuts the corner by
   ``L sin(θ/2) / 3`` only (legs shorter than two shoulders are left alone). The final path is
   the detour's control points followed by the original path's remaining control points (split
   exactly at ``E`` by de Casteljau), G1 at the junction.
4. **Checks**, on every candidate: the detour's largest |κ| (eq. (3), dense parameter sampling)
   must not exceed ``curvature_fraction / R_min`` (0.7 / R_min by default) with ``R_min = V² / (g
   tan(bank_limit))`` (20 m/s and 35°: 58.3 m), and every point of a dense polyline of the detour
   (``check_step_m`` apart) plus the original's next ``rejoin_free_m`` past ``E`` must keep
   ``clearance_m`` from every occupied cell's SQUARE (not only its centre). Failing candidates are
   retried with a lower curvature target (longer shoulders and lead), then without the waypoint of
   the shortest leg, then with the next candidate goal, then with the next planning margin
   (``plan_margins_m``): a bounded number of attempts. The first candidate that passes is returned.

An aircraft already closer than the planning clearance to a mapped obstacle (one seen late)
gets an ESCAPE: the same planning with the clearance reduced to what its position allows (not
below ``escape_clearance_m``). When no candidate passes at the configured clearance (an
obstacle seen too late to keep it), the planning is repeated with 3/4 and 1/2 of it and finally
``escape_clearance_m``: less clearance rather than none. The result's ``clearance_m`` says
which clearance was planned and checked.

Never raises for an impossible geometry: :class:`ReplanStatus` says why there is no path.
Occupied cells are the cells where ``distance_cells == 0``. Pure: arrays in, a
:class:`ReplanResult` out; no clock, no randomness.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from enum import StrEnum
from typing import Any

import numpy as np
import scipy.spatial
from numpy.typing import NDArray

from sna.avoidance.grid_search import GridPath, GridSearchParams, SearchStatus, plan_path
from sna.dynamics.interface import AircraftState
from sna.errors import InputError
from sna.mapping.occupancy import GridSpec, traverse_cells
from sna.paths.bezier import BezierPath, tail_control_points

__all__ = [
    "ReplanParams",
    "ReplanResult",
    "ReplanStatus",
    "min_turn_radius_m",
    "occupied_clearance_m",
    "replan",
]

_log = logging.getLogger(__name__)

GRAVITY_MPS2 = 9.80665
_SQRT2 = math.sqrt(2.0)
_KAPPA_SCALES = (0.8, 0.55, 0.4)
"""Curvature targets tried, as fractions of 1 / R_min (asymmetric corners curve more)."""
_KAPPA_GUARD = 0.995
"""Accepted largest |κ| of the sampled detour, as a fraction of 1 / R_min (room for a peak
between the 128 samples per segment)."""


def min_turn_radius_m(speed_mps: float, bank_limit_rad: float) -> float:
    """Coordinated-turn radius ``V² / (g tan(bank))`` (m) at ``speed_mps`` and the bank limit."""
    if not (math.isfinite(speed_mps) and speed_mps > 0.0):
        raise ValueError(f"speed_mps must be finite and > 0, got {speed_mps}")
    if not 0.0 < bank_limit_rad < math.pi / 2.0:
        raise ValueError(f"bank_limit_rad must be in (0, pi/2), got {bank_limit_rad}")
    return speed_mps * speed_mps / (GRAVITY_MPS2 * math.tan(bank_limit_rad))


@dataclass(frozen=True, slots=True)
class ReplanParams:
    """Parameters of :func:`replan` (SI units, radians); see the module docstring.

    ``clearance_m`` (20 m): least distance of the detour from every occupied cell's square;
    ``saturation_m`` (40 m): where the danger reaches 0 (the distance map must be exact up to
    the largest planning clearance); ``danger_weight`` (1): extra A* cost per metre at danger 1;
    ``speed_mps`` (20 m/s) and ``bank_limit_rad`` (35°): the planned speed and the bank limit
    of ``R_min``; ``look_ahead_m`` (60 m): least distance along the original from the aircraft's
    closest point to the rejoin goal; ``horizon_m`` (800 m): how far ahead along the original the
    goal is searched; ``rejoin_lead_m`` (40 m): least length ℓ of the final leg ``Q → E`` along
    the original's tangent (longer when the corner at ``Q`` needs it, at most 3×);
    ``rejoin_free_m`` (60 m): the original must stay free this far past ``E``;
    ``rejoin_step_m`` (60 m) and ``rejoin_candidates`` (4): the further goals tried;
    ``plan_margins_m`` (4, 10, 18 m): extra A* clearance for the smoothing, tried in turn;
    ``min_lead_m`` (20 m): shortest lead along the aircraft's course; ``check_step_m`` (1 m):
    spacing of the dense clearance check; ``escape_clearance_m`` (5 m): the least clearance of an
    escape (see :func:`replan`); ``curvature_fraction`` (0.7): the detour's |κ| is kept below
    this fraction of ``1 / R_min`` (0.7: radius >= 83 m, about 26° of bank at 20 m/s), leaving the
    path follower bank for its corrections and for the blend of a path swap.
    """

    clearance_m: float = 20.0
    saturation_m: float = 40.0
    danger_weight: float = 1.0
    speed_mps: float = 20.0
    bank_limit_rad: float = math.radians(35.0)
    look_ahead_m: float = 60.0
    horizon_m: float = 800.0
    rejoin_lead_m: float = 40.0
    rejoin_free_m: float = 60.0
    rejoin_step_m: float = 60.0
    rejoin_candidates: int = 4
    plan_margins_m: tuple[float, ...] = (4.0, 10.0, 18.0)
    min_lead_m: float = 20.0
    check_step_m: float = 1.0
    escape_clearance_m: float = 5.0
    curvature_fraction: float = 0.7

    def __post_init__(self) -> None:
        for name in (
            "clearance_m",
            "saturation_m",
            "danger_weight",
            "speed_mps",
            "look_ahead_m",
            "horizon_m",
            "rejoin_lead_m",
            "rejoin_free_m",
            "rejoin_step_m",
            "min_lead_m",
            "check_step_m",
            "escape_clearance_m",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not (math.isfinite(value) and value >= 0.0):
                raise InputError(f"{name}: must be finite and >= 0, got {value!r}")
        for name in ("saturation_m", "speed_mps", "rejoin_lead_m", "rejoin_step_m"):
            if getattr(self, name) <= 0.0:
                raise InputError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        if not 0.0 < self.curvature_fraction <= 1.0:
            raise InputError(
                f"curvature_fraction: must be in (0, 1], got {self.curvature_fraction!r}"
            )
        if not 0.0 < self.check_step_m <= 5.0:
            raise InputError(f"check_step_m: must be in (0, 5], got {self.check_step_m!r}")
        if not 0.0 < self.bank_limit_rad < math.radians(80.0):
            raise InputError(f"bank_limit_rad: must be in (0, 80°), got {self.bank_limit_rad!r}")
        if isinstance(self.rejoin_candidates, bool) or self.rejoin_candidates < 1:
            raise InputError(f"rejoin_candidates: must be >= 1, got {self.rejoin_candidates!r}")
        margins = tuple(float(m) for m in self.plan_margins_m)
        if not margins or any(not (math.isfinite(m) and m >= 0.0) for m in margins):
            raise InputError(f"plan_margins_m: need finite margins >= 0, got {margins!r}")
        object.__setattr__(self, "plan_margins_m", margins)

    @property
    def min_turn_radius_m(self) -> float:
        """``R_min = V² / (g tan(bank_limit))`` at the planned speed (m)."""
        return min_turn_radius_m(self.speed_mps, self.bank_limit_rad)


class ReplanStatus(StrEnum):
    """Outcome of :func:`replan`."""

    FOUND = "found"
    START_BLOCKED = "start_blocked"
    """The aircraft is closer than the planning clearance to a mapped obstacle."""
    OUTSIDE_GRID = "outside_grid"
    """The aircraft is outside the map."""
    NO_REJOIN = "no_rejoin"
    """No free point of the original path ahead within the horizon."""
    NO_PATH = "no_path"
    """No candidate goal was reachable."""
    NOT_FLYABLE = "not_flyable"
    """Paths were found but none passed the curvature and clearance checks."""


@dataclass(frozen=True, slots=True, eq=False)
class ReplanResult:
    """Result of :func:`replan`.

    ``path``: the new path (detour + original remainder), None unless found; ``junction_s_m``:
    arc length on ``path`` where the detour meets the original; ``rejoin_s_m``: that point's arc
    length on the original; ``min_clearance_m``: least distance of the checked polyline from
    an occupied cell's square (inf with no obstacle near); ``max_curvature_1pm``: the detour's
    largest |κ|; ``max_offset_m``: its largest signed cross-track from the original (> 0 left);
    ``search``: the accepted A* result (or the last one tried); ``attempts``: candidates built;
    ``clearance_m``: the clearance the path was planned and checked for (the configured one, or
    less for an escape).
    """

    status: ReplanStatus
    path: BezierPath | None = None
    junction_s_m: float = math.nan
    rejoin_s_m: float = math.nan
    min_clearance_m: float = math.nan
    max_curvature_1pm: float = math.nan
    max_offset_m: float = 0.0
    search: GridPath | None = None
    attempts: int = 0
    clearance_m: float = math.nan

    @property
    def found(self) -> bool:
        """True when a flyable path was found."""
        return self.status is ReplanStatus.FOUND


# --------------------------------------------------------------------------------- geometry


def occupied_clearance_m(
    points_enu_m: NDArray[np.float64],
    occupied: NDArray[np.bool_],
    spec: GridSpec,
    reach_m: float,
) -> NDArray[np.float64]:
    """Distance (m) of each point ``(n, 2)`` to the nearest occupied cell's SQUARE, exact up to
    ``reach_m`` (``inf`` beyond it or with no occupied cell in reach)."""
    pts = np.asarray(points_enu_m, dtype=np.float64).reshape(-1, 2)
    out = np.full(pts.shape[0], np.inf)
    if pts.shape[0] == 0:
        return out
    c = spec.cell_m
    x0, y0 = spec.origin_enu_m
    ny, nx = spec.shape
    pad = reach_m + c
    ix0 = max(math.floor((pts[:, 0].min() - pad - x0) / c), 0)
    ix1 = min(math.floor((pts[:, 0].max() + pad - x0) / c) + 1, nx)
    iy0 = max(math.floor((pts[:, 1].min() - pad - y0) / c), 0)
    iy1 = min(math.floor((pts[:, 1].max() + pad - y0) / c) + 1, ny)
    if ix0 >= ix1 or iy0 >= iy1:
        return out
    oy, ox = np.nonzero(occupied[iy0:iy1, ix0:ix1])
    if oy.shape[0] == 0:
        return out
    centres = spec.centers_enu_m(np.stack([oy + iy0, ox + ix0], axis=1))
    tree = scipy.spatial.cKDTree(centres)
    lists = tree.query_ball_point(pts, r=reach_m + c / _SQRT2 + 1e-9, return_sorted=False)
    counts = np.fromiter((len(a) for a in lists), dtype=np.int64, count=len(lists))
    if counts.sum() == 0:
        return out
    idx = np.fromiter((j for a in lists for j in a), dtype=np.int64, count=int(counts.sum()))
    owner = np.repeat(np.arange(pts.shape[0]), counts)
    ddx = np.maximum(np.abs(pts[owner, 0] - centres[idx, 0]) - 0.5 * c, 0.0)
    ddy = np.maximum(np.abs(pts[owner, 1] - centres[idx, 1]) - 0.5 * c, 0.0)
    d = np.hypot(ddx, ddy)
    np.minimum.at(out, owner, d)
    out[out > reach_m] = np.inf
    return out


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    return v / float(np.hypot(v[0], v[1]))


def _turn(a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64]) -> float:
    """Turn angle (rad, in [0, pi]) of the polyline a → b → c at b."""
    u = b - a
    w = c - b
    cos = float(np.dot(u, w)) / (float(np.hypot(*u)) * float(np.hypot(*w)))
    return math.acos(max(-1.0, min(1.0, cos)))


def _shoulder_m(turn_rad: float, kappa_target: float) -> float:
    """``L(θ) = 2 sin(θ/2) / (κ_t cos²(θ/2))``: the de Boor leg that gives a symmetric uniform
    B-spline corner of turn θ the curvature κ_t at its joint."""
    t = min(turn_rad, math.radians(150.0))
    return 2.0 * math.sin(t / 2.0) / (kappa_target * math.cos(t / 2.0) ** 2)


def _smooth(
    p: NDArray[np.float64],
    course_rad: float,
    interior: NDArray[np.float64],
    q: NDArray[np.float64],
    e: NDArray[np.float64],
    kappa_target: float,
    min_lead_m: float,
) -> BezierPath:
    """The detour of step 3: from ``p`` tangent to ``course_rad`` through the shoulder-padded
    polyline ``interior → q`` to ``e`` (ends along ``e - q``). Raises InputError for a
    degenerate polyline (coincident points, a cusp)."""
    heading = np.array((math.sin(course_rad), math.cos(course_rad)))
    rest = np.vstack((interior.reshape(-1, 2), q, e))
    first = rest[0]
    gap = float(np.hypot(*(first - p)))
    if gap < 1e-6:
        raise InputError("first waypoint at the aircraft")
    cos0 = float(np.dot(heading, first - p)) / gap
    theta0 = math.acos(max(-1.0, min(1.0, cos0)))
    lead = max(min_lead_m, min(_shoulder_m(theta0, kappa_target), 0.5 * gap))
    lead_pt = p + lead * heading
    verts = np.vstack((p, lead_pt, rest))
    n = verts.shape[0]
    # shoulder length of each corner (vertices 1 … n-2)
    shoulder = np.zeros(n)
    for i in range(1, n - 1):
        shoulder[i] = _shoulder_m(_turn(verts[i - 1], verts[i], verts[i + 1]), kappa_target)
    out = [verts[0], verts[1]]
    for i in range(1, n - 1):
        a, b = verts[i], verts[i + 1]
        leg = float(np.hypot(*(b - a)))
        if i < n - 2 and leg > 1e-6:  # not the final Q → E leg
            u = (b - a) / leg
            la, lb = shoulder[i], shoulder[i + 1]
            if la + lb < leg - 1.0:
                if la > 0.5:
                    out.append(a + la * u)
                if lb > 0.5:
                    out.append(b - lb * u)
        out.append(b)
    pts = np.array(out)
    return BezierPath.from_state(p, course_rad, pts[2:], lead_m=lead)


def _drop_shortest(interior: NDArray[np.float64], p: NDArray[np.float64], q: NDArray[np.float64]):
    """The interior waypoints without the one that ends the shortest leg (None if empty)."""
    if interior.shape[0] == 0:
        return None
    chain = np.vstack((p, interior, q))
    legs = np.hypot(*np.diff(chain, axis=0).T)
    # the vertex between the shortest pair of legs
    i = int(np.argmin(legs[:-1] + legs[1:]))
    return np.delete(interior, i, axis=0)


# --------------------------------------------------------------------------------- goals


def _free_samples(
    original: BezierPath,
    s: NDArray[np.float64],
    distance_cells: NDArray[np.float64],
    spec: GridSpec,
    clearance_m: float,
) -> NDArray[np.bool_]:
    cells = spec.cells_of(original.position(s))
    inside = spec.inside(cells)
    free = np.zeros(s.shape[0], dtype=bool)
    ci = cells[inside]
    d = distance_cells[ci[:, 0], ci[:, 1]]
    free[inside] = (d * spec.cell_m >= clearance_m) & (d > 0.0)
    return free


def _goal_candidates(
    original: BezierPath,
    s_a: float,
    distance_cells: NDArray[np.float64],
    spec: GridSpec,
    clearance_plan_m: float,
    params: ReplanParams,
) -> tuple[list[tuple[float, float]], float | None]:
    """Candidate ``(s_goal, lead ℓ)`` on the original (step 1 of the module docstring), and the
    arc length of the first blocked sample ahead (None when there is none)."""
    step = 0.5 * spec.cell_m
    s_end = min(s_a + params.horizon_m, original.length_m)
    if s_end <= s_a:
        return [], None
    s = np.arange(s_a, s_end + 0.5 * step, step)
    s = np.minimum(s, original.length_m)
    free = _free_samples(original, s, distance_cells, spec, clearance_plan_m)
    need = params.rejoin_lead_m + params.rejoin_free_m
    span = max(round(need / step), 1)
    # ok[i]: free from s[i] for `need` (or to the path's end)
    blocked_cum = np.concatenate(([0], np.cumsum(~free)))
    hi = np.minimum(np.arange(s.shape[0]) + span + 1, s.shape[0])
    beyond_end = s + need > original.length_m
    ok = (blocked_cum[hi] - blocked_cum[np.arange(s.shape[0])] == 0) & (
        beyond_end | (hi - np.arange(s.shape[0]) > span)
    )
    s_min = s_a + params.look_ahead_m
    blocked_idx = np.flatnonzero(~free)
    s_block = None
    if blocked_idx.shape[0]:
        first = blocked_idx[0]
        s_block = float(s[first])
        after = np.flatnonzero(free[first:])
        if after.shape[0] == 0:
            return [], s_block
        s_min = max(s_min, float(s[first + after[0]]))
    out: list[tuple[float, float]] = []
    target = s_min
    for _ in range(params.rejoin_candidates):
        idx = np.flatnonzero(ok & (s >= target - 1e-9))
        if idx.shape[0] == 0:
            break
        sg = float(s[idx[0]])
        if sg >= original.length_m - 1e-6:
            break
        out.append((sg, params.rejoin_lead_m))
        target = sg + params.rejoin_step_m
    return out, s_block


def _side_wall(
    original: BezierPath,
    s_block: float,
    occupied: NDArray[np.bool_],
    spec: GridSpec,
    reach_m: float,
    side: str,
) -> NDArray[np.int64] | None:
    """Cells of a one-cell "virtual wall" that makes the search pass the first blocked stretch
    on ``side`` ("left"/"right" of the original's direction): from the occupied cell nearest
    to the original's first blocked point, perpendicular to the original, away from ``side``,
    to the grid's edge. None when no occupied cell is within ``reach_m``."""
    p0 = original.position(s_block)
    t = original.tangent(s_block)
    left = np.array((-t[1], t[0]))
    away = -left if side == "left" else left
    c = spec.cell_m
    x0, y0 = spec.origin_enu_m
    ny, nx = spec.shape
    ix0 = max(math.floor((p0[0] - reach_m - x0) / c), 0)
    ix1 = min(math.floor((p0[0] + reach_m - x0) / c) + 1, nx)
    iy0 = max(math.floor((p0[1] - reach_m - y0) / c), 0)
    iy1 = min(math.floor((p0[1] + reach_m - y0) / c) + 1, ny)
    if ix0 >= ix1 or iy0 >= iy1:
        return None
    oy, ox = np.nonzero(occupied[iy0:iy1, ix0:ix1])
    if oy.shape[0] == 0:
        return None
    centres = spec.centers_enu_m(np.stack([oy + iy0, ox + ix0], axis=1))
    o = centres[int(np.argmin(np.hypot(*(centres - p0).T)))]
    length = math.hypot(nx * c, ny * c)
    cells = traverse_cells(spec, o, o + length * away)
    return cells[spec.inside(cells)]


def _course(aircraft: AircraftState) -> float:
    if math.hypot(aircraft.v_east_mps, aircraft.v_north_mps) > 0.5:
        return aircraft.course_rad
    return aircraft.heading_rad


def _max_offset_m(detour: BezierPath, original: BezierPath) -> float:
    pts = detour.polyline(10.0)
    best = 0.0
    hint = None
    for e, n in pts:
        cp = original.closest_point((float(e), float(n)), hint)
        hint = cp
        if abs(cp.cross_track_m) > abs(best):
            best = cp.cross_track_m
    return float(best)


# --------------------------------------------------------------------------------- replan


def replan(
    distance_cells: NDArray[np.float64],
    spec: GridSpec,
    aircraft_state: AircraftState,
    original_path: BezierPath,
    *,
    params: ReplanParams | None = None,
    prefer_side: str | None = None,
) -> ReplanResult:
    """A flyable detour from the aircraft around the mapped obstacles back onto
    ``original_path`` (see the module docstring for the rules and the checks).

    ``distance_cells``: distance of every cell to the nearest occupied cell, in cells, exact up to
    at least the largest planning clearance (e.g. :meth:`IncrementalEDT.distance_cells` with
    ``saturation_m >= clearance_m + sqrt(2) cell_m + max(plan_margins_m)``); occupied cells are
    its zeros. ``aircraft_state``: position (ENU m) and course (from the velocity, the heading
    when slower than 0.5 m/s). ``prefer_side`` ("left"/"right" of the original's direction, None
    for either): the first blocked stretch ahead is passed on that side if any candidate passes
    (a virtual one-cell wall from the obstacle outwards on the other side, seen by the search
    only), else on either side. Returns a :class:`ReplanResult`; never raises for a geometry
    without a path.
    """
    p_ = ReplanParams() if params is None else params
    result = _replan(distance_cells, spec, aircraft_state, original_path, p_, prefer_side)
    if result.status not in (ReplanStatus.NOT_FLYABLE, ReplanStatus.NO_PATH):
        return result
    # graceful degradation: less clearance rather than none
    attempts = result.attempts
    for reduced in _degraded_clearances(p_):
        less = replace(p_, clearance_m=reduced, plan_margins_m=p_.plan_margins_m[:1])
        again = _replan(distance_cells, spec, aircraft_state, original_path, less, prefer_side)
        attempts += again.attempts
        if again.found:
            return replace(again, attempts=attempts)
    return replace(result, attempts=attempts)


def _degraded_clearances(params: ReplanParams) -> list[float]:
    """The clearances tried after a failure at the configured one: 3/4 and 1/2 of it, then
    ``escape_clearance_m`` (only those above ``escape_clearance_m`` and below the configured)."""
    c = params.clearance_m
    lo = params.escape_clearance_m
    out = [v for v in (0.75 * c, 0.5 * c) if lo < v < c]
    if lo < c:
        out.append(lo)
    return out


def _checked_map(
    distance_cells: NDArray[np.float64], spec: GridSpec, prefer_side: str | None
) -> NDArray[np.float64]:
    d = np.asarray(distance_cells, dtype=np.float64)
    if d.shape != spec.shape:
        raise ValueError(f"distance map shape {d.shape} differs from the grid's {spec.shape}")
    if prefer_side not in (None, "left", "right"):
        raise ValueError(f"prefer_side must be None, 'left' or 'right', got {prefer_side!r}")
    return d


def _found(
    found: tuple[Any, ...],
    search: GridPath,
    attempts: int,
    original_path: BezierPath,
    p_: ReplanParams,
) -> ReplanResult:
    """The result of a flyable replanned path (path, detour, clearance, max |kappa|, rejoin)."""
    path, detour, clearance, kmax, s_e = found
    return ReplanResult(
        ReplanStatus.FOUND,
        path,
        detour.length_m,
        s_e,
        clearance,
        kmax,
        _max_offset_m(detour, original_path),
        search,
        attempts,
        p_.clearance_m,
    )


def _replan(
    distance_cells: NDArray[np.float64],
    spec: GridSpec,
    aircraft_state: AircraftState,
    original_path: BezierPath,
    p_: ReplanParams,
    prefer_side: str | None,
) -> ReplanResult:
    """:func:`replan` at one clearance (with the escape for a blocked start)."""
    d = _checked_map(distance_cells, spec, prefer_side)
    occupied = d <= 0.0
    p = np.array((aircraft_state.east_m, aircraft_state.north_m), dtype=np.float64)
    if not spec.inside(spec.cells_of(p)).all():
        return ReplanResult(ReplanStatus.OUTSIDE_GRID)
    course = _course(aircraft_state)
    kappa_max = p_.curvature_fraction / p_.min_turn_radius_m
    s_a = original_path.closest_point((float(p[0]), float(p[1]))).s_m
    c = spec.cell_m
    attempts = 0
    last_search: GridPath | None = None
    status = ReplanStatus.NO_REJOIN
    sides = (prefer_side, None) if prefer_side is not None else (None,)
    for side in sides:
        for k, margin in enumerate(p_.plan_margins_m):
            start_blocked = False
            clear_plan = p_.clearance_m + _SQRT2 * c + margin
            search_params = GridSearchParams(
                clearance_m=clear_plan,
                saturation_m=max(p_.saturation_m, clear_plan),
                danger_weight=p_.danger_weight,
            )
            goals, s_block = _goal_candidates(original_path, s_a, d, spec, clear_plan, p_)
            if not goals:
                continue
            d_search = d
            if side is not None:
                if s_block is None:
                    break  # nothing to pass: no side to prefer
                wall = _side_wall(original_path, s_block, occupied, spec, clear_plan + 2 * c, side)
                if wall is None:
                    break
                d_search = d.copy()
                d_search[wall[:, 0], wall[:, 1]] = 0.0
            if status is ReplanStatus.NO_REJOIN:
                status = ReplanStatus.NO_PATH
            for s_goal, lead_min in goals:
                goal = original_path.position(s_goal)
                search = plan_path(d_search, spec, p, goal, search_params)
                last_search = search
                if search.status is SearchStatus.START_BLOCKED:
                    start_blocked = True
                    break
                if search.status is SearchStatus.OUTSIDE_GRID:
                    return ReplanResult(ReplanStatus.OUTSIDE_GRID, search=search, attempts=attempts)
                if not search.found:
                    continue
                status = ReplanStatus.NOT_FLYABLE
                found = _smooth_and_check(
                    search, p, course, goal, s_goal, lead_min, kappa_max, occupied, spec,
                    original_path, p_,
                )  # fmt: skip
                attempts += found[1]
                if found[0] is not None:
                    return _found(found[0], search, attempts, original_path, p_)
            if start_blocked:
                # a larger margin cannot unblock the start; the side wall may block it: try
                # without the wall; with neither at the first margin: an escape
                if side is None and k == 0:
                    return _escape(d, spec, aircraft_state, original_path, p_, prefer_side)
                break
    _log.debug("replan failed: %s after %d attempts", status.value, attempts)
    return ReplanResult(status, search=last_search, attempts=attempts)


def _escape(
    d: NDArray[np.float64],
    spec: GridSpec,
    aircraft_state: AircraftState,
    original_path: BezierPath,
    params: ReplanParams,
    prefer_side: str | None,
) -> ReplanResult:
    """The aircraft is already closer to a mapped obstacle than the planning clearance (an
    obstacle seen late): plan once more with the clearance the start allows, ``centre distance
    - sqrt(2) cell - first margin - cell``, if that is at least ``escape_clearance_m``;
    otherwise START_BLOCKED."""
    c = spec.cell_m
    iy, ix = spec.cells_of(np.array([[aircraft_state.east_m, aircraft_state.north_m]]))[0]
    reduced = float(d[iy, ix]) * c - _SQRT2 * c - params.plan_margins_m[0] - c
    if reduced < params.escape_clearance_m or reduced >= params.clearance_m:
        return ReplanResult(ReplanStatus.START_BLOCKED)
    escape = replace(params, clearance_m=reduced, plan_margins_m=params.plan_margins_m[:1])
    result = _replan(d, spec, aircraft_state, original_path, escape, prefer_side)
    if result.status is ReplanStatus.START_BLOCKED:
        return ReplanResult(ReplanStatus.START_BLOCKED, attempts=result.attempts)
    return result


def _smooth_and_check(
    search: GridPath,
    p: NDArray[np.float64],
    course: float,
    goal: NDArray[np.float64],
    s_goal: float,
    lead_min: float,
    kappa_max: float,
    occupied: NDArray[np.bool_],
    spec: GridSpec,
    original: BezierPath,
    params: ReplanParams,
) -> tuple[tuple[BezierPath, BezierPath, float, float, float] | None, int]:
    """Steps 3 and 4 for one search result: the curvature targets, each with the waypoints as
    found and without the one of the shortest leg. Returns ((path, detour, clearance, largest
    |κ|, arc length of E on the original) or None, candidates built)."""
    interior = search.waypoints_enu_m[1:-1]
    approach_from = interior[-1] if interior.shape[0] else p
    t_goal = original.tangent(s_goal)
    theta_q = _turn(approach_from, goal, goal + t_goal)
    attempts = 0
    for kappa_scale in _KAPPA_SCALES:
        kappa_target = kappa_scale * kappa_max
        lead_e = min(max(lead_min, _shoulder_m(theta_q, kappa_target)), 3.0 * lead_min)
        s_e = min(s_goal + lead_e, original.length_m)
        e = original.position(s_e)
        t_e = original.tangent(s_e)
        q = e - (s_e - s_goal) * t_e
        variants = [interior]
        dropped = _drop_shortest(interior, p, q)
        if dropped is not None:
            variants.append(dropped)
        for pts in variants:
            attempts += 1
            result = _candidate(
                (p, course, pts, q, e, s_e), kappa_target, kappa_max, occupied, spec, original,
                params,
            )  # fmt: skip
            if result is not None:
                return (*result, s_e), attempts
    return None, attempts


def _candidate(
    geometry: tuple,
    kappa_target: float,
    kappa_max: float,
    occupied: NDArray[np.bool_],
    spec: GridSpec,
    original: BezierPath,
    params: ReplanParams,
) -> tuple[BezierPath, BezierPath, float, float] | None:
    """Build and check one candidate (steps 3 and 4): ``geometry`` = (aircraft position, course,
    interior waypoints, Q, E, arc length of E on the original). Returns (path, detour, least
    clearance, largest |κ|) or None when it fails."""
    p, course, interior, q, e, s_e = geometry
    try:
        detour = _smooth(p, course, interior, q, e, kappa_target, params.min_lead_m)
    except InputError:
        return None
    kmax = detour.max_abs_curvature(128)
    if kmax > _KAPPA_GUARD * kappa_max:
        return None
    step = min(params.check_step_m, 0.5 * spec.cell_m)
    dense = detour.polyline(step)
    s_stop = min(s_e + params.rejoin_free_m, original.length_m)
    if s_stop > s_e:
        n = max(math.ceil((s_stop - s_e) / step), 1)
        dense = np.vstack((dense, original.position(np.linspace(s_e, s_stop, n + 1))))
    clearance = occupied_clearance_m(dense, occupied, spec, params.clearance_m + 4.0 * spec.cell_m)
    least = float(clearance.min())
    if least < params.clearance_m:
        return None
    tail = tail_control_points(original, s_e)
    cps = (
        np.vstack((detour.control_points, tail[1:])) if tail.shape[0] > 1 else detour.control_points
    )
    try:
        path = BezierPath(cps)
    except InputError:
        return None
    return path, detour, least, kmax
