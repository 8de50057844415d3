"""The rejoin onto the original path (issue 14, item 7), shared by the adapted path of section
IV.A (:mod:`.adapted_path`) and the outside baselines' course hand-over (:mod:`.heading_command`):
the curve, how tight it may turn, and when it is over.

- **The curve** (:func:`rejoin_head`): the uniform cubic B-spline of eq. (2) on the four de Boor
  points ``p, p + a t0, R - a tR, R`` (``p`` the aircraft, ``t0`` its course, ``R`` the rejoin
  point on the original, ``tR`` the original's tangent there, ``a = REJOIN_LEG_FRACTION |R - p|``):
  three cubic segments, C2, leaving the aircraft tangent to its course with ZERO curvature and
  arriving at ``R`` tangent to the original with zero curvature. The aircraft comes off a
  straight drift or heading line, so the swap asks for no jump of the feed-forward bank: the
  follower's swap blend (3 s) has nothing to fade out and the bank builds up along the curve as
  the curvature does. Before, one cubic ``p, p + L/3 t0, R - L/3 tR, R`` started at its largest
  curvature (1/130 m for 30 m off over 150 m): that bank was faded in over 3 s, and at 20-25 m/s
  the aircraft fell behind the curve by up to 19 m (29 m with the scan weave) and was 8-22 m
  off the path when the record was closed at the junction. With ``a = 0.25 |R - p|`` the
  four-point family turns least (its peak curvature about 1.5 times that of the two-arc S
  through the same ends, e.g. 131 m for 30 m off over 150 m).
- **How tight** (:func:`flyable_turn_radius_m`): the curve is accepted only if it never turns
  tighter than the radius the aircraft flies at ``bank_fraction`` of its bank limit at its
  airspeed and ground speed, ``Va Vg / (g tan(f phi_max))`` (the ground track's curvature at bank
  ``phi`` is ``g tan(phi) / (Va Vg)``), and never tighter than the configured floor. The rest of
  the bank (``1 - f``) is left to the follower's feedback and to wind. The P 200's 35° limit and
  ``f = 0.6`` (21°): 60 m at 15 m/s, 106 m at 20 m/s, 166 m at 25 m/s; before, the adapted path
  accepted 80 m at every speed, tighter than the 91 m the aircraft turns at 35° at 25 m/s.
- **Where it leaves** (:func:`splice_point`, the adapted path): from the path being flown, so
  that a scan weave goes on about the new path (the baselines' rejoin leaves from the aircraft:
  their course paths turn it until the command clears). The baselines' rejoin leaves an
  aircraft still banked into a turn, so their curve first rolls out of it (:func:`lead_in`: one
  cubic from the turn's curvature to straight over ``LEAD_IN_S`` of flight, G2 into the curve;
  :func:`~sna.avoidance.adapted_path.rejoin_path` with ``curvature_1pm``); without it their
  track lagged the curve 11 m (vfh, 20 m/s) to 27 m (mvp, 25 m/s). The adapted path's rejoin
  leaves its straight drift line and needs none.
- **Its end** (:func:`back_on_path`): a rejoin is over once the aircraft is back on the
  original path: within ``tolerance_m`` (5 m) of it and its course within
  ``course_tolerance_rad`` (10°) of the path's, and past the point of the curve from which the
  curve itself stays within the tolerance (:func:`band_entry_s_m`; the curve may first swing
  out). Until then the record stays open (past the junction the aircraft flies the original's
  remainder). Measured on the state the strategy perceives (the estimate in ``[estimation]
  mode = "estimated"``). A record also ends when a new manoeuvre interrupts it, or at the
  run's end (then the aircraft had not rejoined).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from sna.paths.bezier import BezierPath, ClosestPoint, bspline_control_points

__all__ = [
    "BAND_COURSE_RAD",
    "GRAVITY_MPS2",
    "LEAD_IN_S",
    "REJOIN_BANK_FRACTION",
    "REJOIN_COURSE_TOLERANCE_RAD",
    "REJOIN_LEG_FRACTION",
    "REJOIN_TOLERANCE_M",
    "SPLICE_MAX_COURSE_RAD",
    "SPLICE_MAX_M",
    "back_on_path",
    "band_entry_s_m",
    "flyable_turn_radius_m",
    "lead_in",
    "rejoin_head",
    "splice_point",
    "turn_curvature_1pm",
]

GRAVITY_MPS2 = 9.80665
LEAD_IN_S = 1.5
"""Length of the roll-out lead-in, in seconds of flight (:func:`lead_in`)."""
REJOIN_LEG_FRACTION = 0.25
"""The de Boor legs of the curve, as a fraction of the distance from the aircraft to ``R``."""
REJOIN_BANK_FRACTION = 0.6
"""The curve is planned at this fraction of the bank limit (the rest is the follower's)."""
REJOIN_TOLERANCE_M = 5.0
"""A rejoin ends within this distance (m) of the original path."""
REJOIN_COURSE_TOLERANCE_RAD = math.radians(10.0)
"""... with the course within this of the original path's (rad)."""
BAND_COURSE_RAD = math.radians(5.0)
"""From where the rejoin curve may end, its course stays within this of the original's."""
SPLICE_MAX_M = 8.0
"""Farther than this (m) from the path being flown, a rejoin leaves from the aircraft itself."""
SPLICE_MAX_COURSE_RAD = math.radians(15.0)
"""... and also when its course is farther than this from the path's (still turning onto it;
a scan weave swings the course by about 8°)."""


def rejoin_head(
    position_en_m: NDArray[np.float64],
    course_rad: float,
    rejoin_en_m: NDArray[np.float64],
    tangent_en: NDArray[np.float64],
    curvature_1pm: float = 0.0,
    speed_mps: float = 0.0,
) -> NDArray[np.float64]:
    """Control points of the rejoin curve from ``position_en_m`` (tangent to ``course_rad``,
    radians clockwise from north) to ``rejoin_en_m`` (tangent to the unit ``tangent_en``), ENU
    metres: (10, 2), or (13, 2) with the roll-out :func:`lead_in` of an aircraft turning at
    ``curvature_1pm`` (> 0 left) at ``speed_mps`` first; see the module docstring."""
    p = np.asarray(position_en_m, dtype=np.float64).reshape(2)
    r = np.asarray(rejoin_en_m, dtype=np.float64).reshape(2)
    lead = lead_in(p, course_rad, curvature_1pm, speed_mps)
    if lead is not None:
        p = lead[-1]
        d = lead[-1] - lead[-2]
        course_rad = math.atan2(float(d[0]), float(d[1]))
    leg = REJOIN_LEG_FRACTION * float(np.hypot(*(r - p)))
    t0 = np.array((math.sin(course_rad), math.cos(course_rad)))
    curve = bspline_control_points(np.array([p, p + leg * t0, r - leg * tangent_en, r]))
    return curve if lead is None else np.vstack((lead[:-1], curve))


def lead_in(
    position_en_m: NDArray[np.float64], course_rad: float, curvature_1pm: float, speed_mps: float
) -> NDArray[np.float64] | None:
    """The roll-out of an aircraft still turning at ``curvature_1pm`` (> 0 left; from its
    bank, ``g tan(phi) / (Va Vg)``) when the rejoin starts: one cubic (4, 2) from the aircraft
    tangent to its course, starting at that curvature and ending straight, ``LEAD_IN_S`` of
    flight at ``speed_mps`` long (the entry construction of the drift path: ``b1 = p + a t0,
    b2 = b1 + a t1, b3 = b2 + a t1``, start curvature ``2 sin(turn) / (3 a)``). None when the
    aircraft flies (nearly) straight: the rejoin curve then starts at the aircraft. Without it
    a curve starting straight asks an aircraft banked into a turn to level at once, and it
    falls behind the curve (10-11 m for the baselines at 20 m/s)."""
    length = speed_mps * LEAD_IN_S
    if abs(curvature_1pm) * length < 0.02:  # less than about 1° of turn in the roll-out
        return None
    turn = math.asin(min(0.5, length * abs(curvature_1pm) / 2.0))
    leg = 2.0 * math.sin(turn) / (3.0 * abs(curvature_1pm))
    p = np.asarray(position_en_m, dtype=np.float64).reshape(2)
    t0 = np.array((math.sin(course_rad), math.cos(course_rad)))
    c1 = course_rad - math.copysign(turn, curvature_1pm)  # a left turn (> 0) lowers the course
    t1 = np.array((math.sin(c1), math.cos(c1)))
    b1 = p + leg * t0
    b2 = b1 + leg * t1
    return np.array([p, b1, b2, b2 + leg * t1])


def turn_curvature_1pm(roll_rad: float, airspeed_mps: float, groundspeed_mps: float) -> float:
    """The ground track's signed curvature (> 0 left) of a coordinated turn at bank
    ``roll_rad`` (> 0 right): ``-g tan(phi) / (Va Vg)``."""
    va, vg = max(airspeed_mps, 1.0), max(groundspeed_mps, 1.0)
    return -GRAVITY_MPS2 * math.tan(roll_rad) / (va * vg)


def flyable_turn_radius_m(
    airspeed_mps: float,
    groundspeed_mps: float,
    bank_limit_rad: float,
    floor_m: float,
    bank_fraction: float = REJOIN_BANK_FRACTION,
) -> float:
    """The tightest radius (m) a rejoin may turn: ``Va Vg / (g tan(f phi_max))``, at least
    ``floor_m``."""
    va, vg = max(airspeed_mps, 1.0), max(groundspeed_mps, 1.0)
    return max(floor_m, va * vg / (GRAVITY_MPS2 * math.tan(bank_fraction * bank_limit_rad)))


def back_on_path(
    cp: ClosestPoint,
    course_rad: float,
    tolerance_m: float = REJOIN_TOLERANCE_M,
    course_tolerance_rad: float = REJOIN_COURSE_TOLERANCE_RAD,
) -> bool:
    """True when the aircraft, whose closest point on the original path is ``cp``, is within
    ``tolerance_m`` of the path and flies its course within ``course_tolerance_rad``."""
    if cp.distance_m > tolerance_m:
        return False
    path_course = math.atan2(cp.tangent_east, cp.tangent_north)
    return abs(math.remainder(course_rad - path_course, 2.0 * math.pi)) <= course_tolerance_rad


def splice_point(
    path: BezierPath,
    position_en_m: tuple[float, float],
    course_rad: float,
    hint: ClosestPoint | None = None,
) -> tuple[tuple[float, float], float]:
    """Where a rejoin curve leaves ``path``, the path being flown: ``(point, course)``.

    The aircraft's closest point on ``path`` (on its end tangent's extension once past its end,
    as the follower flies it), tangent to the path: the new path continues the one flown, so the
    follower's cross-track error and course reference do not jump at the swap, and a scan
    weave about the flown path goes on about the new one (a curve leaving from the aircraft
    along its instantaneous course would take the weave's swing in as a turn of the path, then
    the weave would swing again about it). The aircraft's own position and ``course_rad`` when
    it does not track ``path`` (more than :data:`SPLICE_MAX_M` from it, or its course more than
    :data:`SPLICE_MAX_COURSE_RAD` from the path's)."""
    east, north = position_en_m
    cp = path.closest_point((east, north), hint)
    te, tn = cp.tangent_east, cp.tangent_north
    pe, pn = cp.east_m, cp.north_m
    beyond = (east - pe) * te + (north - pn) * tn
    if beyond > 0.0 and cp.s_m >= path.length_m - 1e-9:
        pe, pn = pe + beyond * te, pn + beyond * tn
    path_course = math.atan2(te, tn)
    if (
        math.hypot(east - pe, north - pn) > SPLICE_MAX_M
        or abs(math.remainder(course_rad - path_course, 2.0 * math.pi)) > SPLICE_MAX_COURSE_RAD
    ):
        return (east, north), course_rad
    return (pe, pn), path_course


def band_entry_s_m(
    path: BezierPath, junction_s_m: float, original: BezierPath, tolerance_m: float
) -> float:
    """Arc length on the rejoin ``path`` from which it stays within ``tolerance_m`` of the
    ``original``, its course within :data:`BAND_COURSE_RAD` of the original's, up to
    ``junction_s_m`` (sampled every 5 m; at most ``junction_s_m``): a rejoin may end there at
    the earliest, once the aircraft is back on the path. Before it the curve may still swing
    out (it leaves tangent to the aircraft's course, possibly away from the original) or still
    cross towards the path."""
    n = max(math.ceil(junction_s_m / 5.0), 1)
    s = np.linspace(0.0, junction_s_m, n + 1)
    xy = path.position(s)
    tangents = path.tangent(s)
    entry, hint = 0.0, None
    cos_limit = math.cos(BAND_COURSE_RAD)
    for k in range(n + 1):
        hint = original.closest_point((float(xy[k, 0]), float(xy[k, 1])), hint)
        along = tangents[k, 0] * hint.tangent_east + tangents[k, 1] * hint.tangent_north
        if hint.distance_m > tolerance_m or along < cos_limit:
            entry = float(s[min(k + 1, n)])
    return entry
