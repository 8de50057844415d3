"""The adapted flight path of section IV.A: Table 2 drifts, TCAS-style advisories, a GPWS-style
climb. Pure functions over an explicit :class:`AvoidanceState`.

Lateral avoidance (Table 2, eq. (3), Fig. 5–7):

- An obstacle return (see :mod:`sna.avoidance.detection` for the terrain rule) is associated to a
  track. Its category comes from the horizontal distance ``D`` (Table 2); a moving track uses the
  more severe of the distance and the time-to-go category. A moving track that is not closing
  gives a TA but no manoeuvre.
- Side: the sign of the PLANNED (original) path's curvature kappa (eq. (3)) at the aircraft's
  closest point: kappa > 0 (left turn) → "right", kappa < 0 → "left" (the outside of the planned
  turn); ``|kappa| < kappa_threshold_1pm`` → ``default_side`` (right by default, as the rules of
  the air turn head-on traffic to the right).
- The drift path (:func:`drift_path`) starts at the aircraft, tangent to its course (G1), turns
  in one cubic segment onto a straight line whose course is ``chi_ref ± dθ`` (right = clockwise =
  a larger heading) with ``chi_ref`` the original path's course at the closest point; the straight
  runs ``D + drift_extra_m`` and the follower extends it along its end tangent beyond that.
- Memory: the drift is held, whether or not the beam still sees the obstacle (after a 5° drift at
  300 m the beam is ~26 m to the side and a narrow obstacle leaves it: a missing return is not
  "clear"), until every track of the manoeuvre is PASSED: its remembered position (the mean of its
  recent hit points; a moving track's latest hit extrapolated with its velocity for at most
  ``memory_extrapolation_s``; a static track's hit box too) lies more than ``pass_behind_m``
  behind the aircraft along its course.
- Rejoin (:func:`rejoin_path`, :mod:`sna.avoidance.rejoin`): once passed, a curve from the path
  being flown (the aircraft's closest point on it, tangent to it; from the aircraft along its
  course when it does not track that path) onto the original path at ``max(rejoin_ahead_m,
  |cross-track| / tan(rejoin_angle_rad))`` ahead of the closest point along the original path,
  ending tangent to it, followed by the original path's remainder (split exactly by de
  Casteljau). The curve has zero curvature at both ends. It is taken only if it never turns
  tighter than ``min_turn_radius_m`` nor than the radius flown at 60 % of ``bank_limit_rad`` at
  the aircraft's speed, and every point up to ``rejoin_ahead_m`` past the junction keeps
  ``clearance_m`` from every remembered obstacle track (the lateral clearance margin);
  otherwise the rejoin point moves farther ahead (x1.5, x2.25, x3.375, x5), and if no candidate
  passes, the drift continues and the rejoin is retried ``rejoin_retry_s`` later. The rejoin
  ends (phase NOMINAL, the record closed) once the aircraft is back on the original path:
  within ``rejoin_tolerance_m`` of it, on its course (:func:`~sna.avoidance.rejoin.back_on_path`),
  past the point from which the curve stays within that tolerance.
- A closer return during the drift whose category is more severe escalates III → II → I: a new
  drift path with the larger angle from the original course (at least as far out as the current
  drift), the side kept. A return of an obstacle NOT yet remembered by the drift, or of a
  remembered one once the aircraft is established on the drift line (course within
  ``established_rad``), means something lies on the drift line itself: the drift turns further
  out by that return's Table 2 angle (deviation capped at ``max_drift_rad``). Returns of the
  remembered obstacles while still turning onto the line change nothing. A return during the
  rejoin starts a new manoeuvre. The drift record's ``drift_deg`` is the deviation from the
  original course.
- Advisories: "TA" on the first return of a track, "RA" whenever a drift path is planned (a new
  manoeuvre, an escalation, a further turn out).

Vertical avoidance (GPWS spirit): a terrain return (or a return of a track wider than
``wide_obstacle_m``) with time to impact ``range / (aircraft velocity · beam direction)`` below
``pull_up_time_s`` raises a "PULL_UP" advisory (once per warning episode) and the altitude-command
offset target to at least ``offset + pull_up_step_m`` and the hit height plus
``terrain_clearance_m``; the offset follows its target at ``climb_rate_mps`` up and
``descent_rate_mps`` down, capped at ``max_altitude_offset_m``. ``pull_up_hold_s`` after the last
warning the target returns to zero. The loop adds the offset to the mission's altitude command.
Terrain returns never cause a lateral drift.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from dataclasses import replace as _dataclass_replace
from enum import StrEnum
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from sna.avoidance.categories import (
    AdvisoryLevel,
    Category,
    CategoryTable,
    Direction,
    more_severe,
)
from sna.avoidance.detection import (
    Detection,
    DetectionConfig,
    ObstacleReturn,
    ReturnKind,
    Track,
    associate,
    closing_speed_mps,
    is_moving,
    memory_position_en_m,
    motion_known,
    observe_free_ray,
    perceive_return,
    time_to_go_s,
    track_extent_m,
    track_velocity_en_mps,
)
from sna.avoidance.rejoin import (
    REJOIN_TOLERANCE_M,
    back_on_path,
    band_entry_s_m,
    flyable_turn_radius_m,
    rejoin_head,
    splice_point,
)
from sna.dynamics.interface import AircraftState
from sna.errors import InputError
from sna.paths.bezier import BezierPath, ClosestPoint, tail_control_points
from sna.sensing.laser import PerceivedSample

__all__ = [
    "AdaptedPathConfig",
    "Advisory",
    "AvoidanceOutput",
    "AvoidanceState",
    "Event",
    "Manoeuvre",
    "ManoeuvreKind",
    "Phase",
    "avoidance_finish",
    "avoidance_on_sample",
    "avoidance_start",
    "avoidance_update",
    "drift_course_rad",
    "drift_path",
    "rejoin_path",
    "side_from_curvature",
]

Vec3 = tuple[float, float, float]


class Phase(StrEnum):
    """Where the lateral manoeuvre stands."""

    NOMINAL = "nominal"
    """On the original path (or on the original path's remainder after a rejoin)."""
    DRIFT = "drift"
    """Holding the Table 2 drift until every remembered obstacle is passed."""
    REJOIN = "rejoin"
    """On the curve back onto the original path."""


class ManoeuvreKind(StrEnum):
    """Kinds of manoeuvre records."""

    DRIFT = "drift"
    REJOIN = "rejoin"
    CLIMB = "climb"
    REPLAN = "replan"
    TURN_AWAY = "turn_away"
    """The terrain guard gave up the climb and turned away (sna/avoidance/terrain.py)."""
    """A detour replanned on the danger map (the map strategies, :mod:`.map_strategy`)."""
    HEADING = "heading"
    """A commanded course flown by an outside baseline (:mod:`.heading_command`)."""


@dataclass(frozen=True, slots=True)
class Advisory:
    """Event: an advisory at ``t_s`` (s) of ``level`` about a return at ``range_m`` (horizontal
    distance for TA/RA, range along the beam for PULL_UP)."""

    t_s: float
    level: AdvisoryLevel
    range_m: float


@dataclass(frozen=True, slots=True)
class Manoeuvre:
    """Event: a manoeuvre from ``t_start_s`` to ``t_end_s`` (s). ``category`` is None for a
    climb; ``drift_deg`` is the Table 2 angle of a drift (0 for a rejoin or a climb)."""

    t_start_s: float
    t_end_s: float
    kind: ManoeuvreKind
    category: Category | None
    direction: Direction
    drift_deg: float


Event = Detection | Advisory | Manoeuvre


@dataclass(frozen=True, slots=True)
class AdaptedPathConfig:
    """Parameters of the adapted-path manager (SI units, radians); see the module docstring."""

    table: CategoryTable = field(default_factory=CategoryTable)
    detection: DetectionConfig = field(default_factory=DetectionConfig)
    kappa_threshold_1pm: float = 1e-5
    """Below this |kappa| (1/m; a 100 km radius) the default side applies."""
    default_side: Direction = Direction.RIGHT
    entry_leg_m: float = 40.0
    """Control-leg length of the cubic turning onto the drift line (per 15° of turn)."""
    drift_extra_m: float = 300.0
    """The drift line runs D + this (m) before the follower's end-tangent extension."""
    pass_behind_m: float = 15.0
    """A remembered obstacle is passed when it lies this far behind the aircraft (m)."""
    clearance_m: float = 20.0
    """Least distance (m) of the rejoin path from every remembered obstacle position."""
    rejoin_ahead_m: float = 150.0
    """Least distance along the original path from the closest point to the rejoin point."""
    rejoin_angle_rad: float = math.radians(20.0)
    """Rejoin point at least |cross-track| / tan(this) ahead."""
    rejoin_retry_s: float = 1.0
    max_drift_rad: float = math.radians(30.0)
    """Bound of the deviation from the original course (``[avoidance] max_deviation_deg``)."""
    deviation_step_rad: float = math.radians(5.0)
    """Step of the drift candidates beyond the Table 2 angle (and of a turn further out)."""
    deviation_hold_m: float = 2.0
    """When no drift clears, the one being flown is kept unless another clears this much
    more (m)."""
    lost_after_s: float = 0.25
    """A track of unknown motion without a return for this long is decided as static."""
    threat_horizon_s: float = 25.0
    """How far ahead (in time, at the ground speed) the path still to be flown is checked for
    threats and drift candidates for clearance."""
    min_turn_radius_m: float = 80.0
    """The rejoin curve's radius never drops below this (m), nor below the radius flown at
    ``REJOIN_BANK_FRACTION`` of ``bank_limit_rad`` (:func:`~.rejoin.flyable_turn_radius_m`)."""
    bank_limit_rad: float = math.radians(35.0)
    """The autopilot's bank limit (``[autopilot] bank_limit_deg``): how tight a rejoin may turn."""
    rejoin_tolerance_m: float = REJOIN_TOLERANCE_M
    """A rejoin ends past its junction once the aircraft is within this of the original path
    (m) and flies its course (:func:`~.rejoin.back_on_path`)."""
    forget_behind_m: float = 400.0
    """Tracks passed and this far behind are forgotten."""
    pull_up_time_s: float = 15.0
    """Terrain time-to-impact threshold of the PULL_UP advisory (s). The 360 m laser at 20 m/s
    sees at most 18 s ahead; 15 s leaves 45 m of climb at 3 m/s."""
    pull_up_step_m: float = 20.0
    terrain_clearance_m: float = 30.0
    climb_rate_mps: float = 3.0
    descent_rate_mps: float = 1.0
    pull_up_hold_s: float = 10.0
    max_altitude_offset_m: float = 150.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "default_side", Direction(self.default_side))
        if self.default_side is Direction.UP:
            raise InputError("default_side: must be 'left' or 'right'")
        for name in (
            "kappa_threshold_1pm",
            "entry_leg_m",
            "drift_extra_m",
            "pass_behind_m",
            "clearance_m",
            "rejoin_ahead_m",
            "rejoin_retry_s",
            "max_drift_rad",
            "deviation_step_rad",
            "deviation_hold_m",
            "threat_horizon_s",
            "lost_after_s",
            "min_turn_radius_m",
            "rejoin_tolerance_m",
            "forget_behind_m",
            "pull_up_time_s",
            "pull_up_step_m",
            "terrain_clearance_m",
            "climb_rate_mps",
            "descent_rate_mps",
            "pull_up_hold_s",
            "max_altitude_offset_m",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(f"{name}: must be finite and >= 0, got {value!r}")
        if not 0.0 < self.max_drift_rad < math.radians(75.0):
            raise InputError(f"max_drift_rad: must be in (0, 75°), got {self.max_drift_rad!r}")
        for name in (
            "entry_leg_m",
            "rejoin_ahead_m",
            "climb_rate_mps",
            "descent_rate_mps",
            "deviation_step_rad",
            "threat_horizon_s",
            "lost_after_s",
        ):
            if getattr(self, name) <= 0.0:
                raise InputError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        if not 0.0 < self.bank_limit_rad < math.radians(80.0):
            raise InputError(f"bank_limit_rad: must be in (0, 80°), got {self.bank_limit_rad!r}")
        if not 0.0 < self.rejoin_angle_rad < math.pi / 2.0:
            raise InputError(f"rejoin_angle_rad: must be in (0, 90°), got {self.rejoin_angle_rad}")


# ----------------------------------------------------------------------------------- geometry


def side_from_curvature(kappa_1pm: float, config: AdaptedPathConfig) -> Direction:
    """Section IV.A: kappa > 0 → right, kappa < 0 → left; ``|kappa|`` below the threshold →
    the configured default side."""
    if abs(kappa_1pm) < config.kappa_threshold_1pm:
        return config.default_side
    return Direction.RIGHT if kappa_1pm > 0.0 else Direction.LEFT


def drift_course_rad(reference_course_rad: float, side: Direction, drift_rad: float) -> float:
    """The drift line's course: ``reference ± dθ`` (clockwise from north; right adds), wrapped
    to (-pi, pi]."""
    if side is Direction.UP:
        raise ValueError("a lateral drift needs side left or right")
    c = reference_course_rad + (drift_rad if side is Direction.RIGHT else -drift_rad)
    c = math.remainder(c, 2.0 * math.pi)
    return math.pi if c == -math.pi else c


def _unit(course_rad: float) -> NDArray[np.float64]:
    return np.array((math.sin(course_rad), math.cos(course_rad)))


def drift_path(
    position_en_m: tuple[float, float],
    course_rad: float,
    target_course_rad: float,
    length_m: float,
    config: AdaptedPathConfig,
) -> BezierPath:
    """The drift path: from ``position_en_m`` tangent to ``course_rad``, one cubic turning onto
    a straight line of course ``target_course_rad`` (ENU m, radians clockwise from north), then
    that straight line for ``length_m``.

    Entry cubic ``b0 = p``, ``b1 = p + a t0``, ``b2 = b1 + a td``, ``b3 = b2 + a td`` with
    ``a = entry_leg_m * max(1, turn / 15°)``: ``b1, b2, b3`` are collinear, so the entry ends
    tangent to the line with zero curvature and meets the straight G2; its curvature at the start
    is ``2 sin(turn) / (3 a)``.
    """
    p = np.asarray(position_en_m, dtype=np.float64).reshape(2)
    t0 = _unit(course_rad)
    td = _unit(target_course_rad)
    turn = abs(math.remainder(target_course_rad - course_rad, 2.0 * math.pi))
    if turn >= math.radians(90.0):
        raise ValueError(f"drift turn of {math.degrees(turn):.1f}° is not a drift")
    a = config.entry_leg_m * max(1.0, turn / math.radians(15.0))
    b1 = p + a * t0
    b2 = b1 + a * td
    b3 = b2 + a * td
    length = max(float(length_m), 3.0 * a)
    rows = [
        p,
        b1,
        b2,
        b3,
        b3 + (length / 3.0) * td,
        b3 + (2.0 * length / 3.0) * td,
        b3 + length * td,
    ]
    return BezierPath(np.array(rows))


def rejoin_path(
    position_en_m: tuple[float, float],
    course_rad: float,
    original: BezierPath,
    rejoin_s_m: float,
    curvature_1pm: float = 0.0,
    speed_mps: float = 0.0,
) -> tuple[BezierPath, float]:
    """A path from ``position_en_m`` (tangent to ``course_rad``) back onto ``original`` at arc
    length ``rejoin_s_m``, ending tangent to it, continued by the original path's remainder.

    The rejoin curve of :func:`sna.avoidance.rejoin.rejoin_head` (three cubic segments, zero
    curvature where it leaves the aircraft and where it meets the original at ``R``), then the
    remainder's control points (G1 at ``R``: both legs lie along the original tangent).
    With ``curvature_1pm`` (the aircraft's turn, > 0 left) and ``speed_mps`` the curve starts
    with the roll-out :func:`~sna.avoidance.rejoin.lead_in` (one more cubic segment first).
    Returns ``(path, junction_s_m)``: the arc length on the new path where it meets the original.
    Raises :class:`~sna.errors.InputError` when the curve would double back (a cusp).
    """
    p = np.asarray(position_en_m, dtype=np.float64).reshape(2)
    s_r = min(max(float(rejoin_s_m), 0.0), original.length_m)
    tail = tail_control_points(original, s_r)
    r = tail[0]
    tr = original.tangent(s_r)
    if tail.shape[0] == 1:
        tr = original.tangent(original.length_m)
    gap = float(np.hypot(*(r - p)))
    if gap < 1.0:
        raise InputError("rejoin point coincides with the aircraft")
    head = rejoin_head(p, course_rad, r, tr, curvature_1pm, speed_mps)
    path = BezierPath(np.vstack((head[:-1], tail)))
    junction = float(path.s_at_parameter(float(head.shape[0] // 3)))
    return path, junction


# ------------------------------------------------------------------------------------- state


class AvoidanceOutput(NamedTuple):
    """What one :func:`avoidance_update` hands to the loop."""

    path: BezierPath | None
    """A new path to swap into the follower, or None."""
    altitude_offset_m: float
    """Add to the mission's altitude command (m, >= 0)."""
    events: tuple[Event, ...]


@dataclass(frozen=True, slots=True)
class AvoidanceState:
    """Explicit state of the adapted-path manager (all SI, ENU)."""

    original: BezierPath
    path: BezierPath
    """The path the follower flies (the original until the first manoeuvre)."""
    phase: Phase = Phase.NOMINAL
    tracks: tuple[Track, ...] = ()
    next_track_id: int = 0
    manoeuvre_tracks: frozenset[int] = frozenset()
    """Ids of the tracks the current drift must pass."""
    category: Category | None = None
    side: Direction | None = None
    drift_course_rad: float = 0.0
    drift_rad: float = 0.0
    record_start_s: float = math.nan
    """Start of the open drift/rejoin record (nan: none open)."""
    junction_s_m: float = math.nan
    """Arc length on ``path`` from which the rejoin curve stays within ``rejoin_tolerance_m`` of
    the original (:func:`~sna.avoidance.rejoin.band_entry_s_m`; at most where it meets it)."""
    next_rejoin_try_s: float = -math.inf
    original_hint: ClosestPoint | None = None
    path_hint: ClosestPoint | None = None
    altitude_offset_m: float = 0.0
    altitude_target_m: float = 0.0
    last_warning_s: float = -math.inf
    climb_start_s: float = math.nan
    """Start of the open climb record (nan: none open)."""
    last_update_s: float = math.nan
    next_forget_s: float = -math.inf
    pending_path: BezierPath | None = None
    pending_events: tuple[Event, ...] = ()
    replan_requested: bool = False
    decided_tracks: frozenset[int] = frozenset()
    """Tracks lost before their motion was known that were decided as static (once)."""
    """The current drift cannot keep ``clearance_m`` within ``max_drift_rad``: a strategy with a
    planner replans now (:class:`~sna.avoidance.map_strategy.CombinedStrategy`)."""


_STATE_FIELDS = tuple(f.name for f in fields(AvoidanceState))
_KEEP: Any = object()  # a field of :func:`replace` not given: copied


def _state_copier() -> Any:
    """The body of :func:`replace` for :class:`AvoidanceState`, generated once (as
    :mod:`dataclasses` generates ``__init__``): one keyword-only parameter per field defaulting
    to "keep", and the fields set straight through their slots' descriptors, without a loop, a
    list or ``object.__setattr__``'s lookup (2 µs instead of 5.5 for 25 fields). An unknown
    field is a ``TypeError``, as for :func:`dataclasses.replace`."""
    env: dict[str, Any] = {"_new": object.__new__, "_cls": AvoidanceState, "_KEEP": _KEEP}
    lines = []
    for name in _STATE_FIELDS:
        env[f"_set_{name}"] = getattr(AvoidanceState, name).__set__
        lines.append(f"    _set_{name}(new, obj.{name} if {name} is _KEEP else {name})")
    params = ", ".join(f"{name}=_KEEP" for name in _STATE_FIELDS)
    source = f"def copy_state(obj, /, *, {params}):\n    new = _new(_cls)\n"
    source += "\n".join(lines) + "\n    return new\n"
    exec(source, env)  # the source above: field names only
    return env["copy_state"]


_copy_state = _state_copier()


def replace(obj: Any, /, **changes: Any) -> Any:
    """:func:`dataclasses.replace`, about 3x cheaper for :class:`AvoidanceState` (the manager
    replaces its state at least once per control tick): every field copied, the changed ones
    set, no ``__init__`` (the class has no ``__post_init__`` and no computed fields)."""
    if type(obj) is not AvoidanceState:
        return _dataclass_replace(obj, **changes)
    return _copy_state(obj, **changes)


def avoidance_start(original: BezierPath) -> AvoidanceState:
    """Initial state: flying ``original``, nothing remembered."""
    return AvoidanceState(original=original, path=original)


def _project_original(
    state: AvoidanceState, aircraft: AircraftState
) -> tuple[AvoidanceState, ClosestPoint]:
    cp = state.original.closest_point((aircraft.east_m, aircraft.north_m), state.original_hint)
    return replace(state, original_hint=cp), cp


def _course(aircraft: AircraftState) -> float:
    if math.hypot(aircraft.v_east_mps, aircraft.v_north_mps) > 0.5:
        return aircraft.course_rad
    return aircraft.heading_rad


def _close_record(state: AvoidanceState, t_s: float) -> tuple[Event, ...]:
    """The record of the open drift or rejoin, ended at ``t_s`` (empty when none is open)."""
    if math.isnan(state.record_start_s) or state.category is None or state.side is None:
        return ()
    if state.phase is Phase.DRIFT:
        kind, drift_deg = ManoeuvreKind.DRIFT, math.degrees(state.drift_rad)
    elif state.phase is Phase.REJOIN:
        kind, drift_deg = ManoeuvreKind.REJOIN, 0.0
    else:
        return ()
    return (Manoeuvre(state.record_start_s, t_s, kind, state.category, state.side, drift_deg),)


def _limited_target(target_rad: float, aircraft: AircraftState) -> float:
    """The drift course, never more than 75° from the current course (a drift, not a turn)."""
    course = _course(aircraft)
    limit = math.radians(75.0)
    turn = math.remainder(target_rad - course, 2.0 * math.pi)
    if abs(turn) > limit:
        return course + math.copysign(limit, turn)
    return target_rad


def _start_drift(
    state: AvoidanceState,
    aircraft: AircraftState,
    cp: ClosestPoint,
    category: Category,
    side: Direction,
    deviation_rad: float,
    distance_m: float,
    t_s: float,
    config: AdaptedPathConfig,
) -> AvoidanceState:
    """A new drift path ``deviation_rad`` to ``side`` of the original course at ``cp`` (capped
    at ``max_drift_rad``, and never more than 75° from the current course)."""
    reference = math.atan2(cp.tangent_east, cp.tangent_north)
    deviation = min(deviation_rad, config.max_drift_rad)
    target = _limited_target(drift_course_rad(reference, side, deviation), aircraft)
    course = _course(aircraft)
    path = drift_path(
        (aircraft.east_m, aircraft.north_m),
        course,
        target,
        distance_m + config.drift_extra_m,
        config,
    )
    return replace(
        state,
        phase=Phase.DRIFT,
        path=path,
        pending_path=path,
        path_hint=None,
        category=category,
        side=side,
        drift_course_rad=target,
        drift_rad=deviation,
        record_start_s=t_s,
        junction_s_m=math.nan,
        next_rejoin_try_s=-math.inf,
    )


def _terrain_return(
    state: AvoidanceState,
    ret: ObstacleReturn,
    aircraft: AircraftState,
    config: AdaptedPathConfig,
    events: list[Event],
) -> AvoidanceState:
    """Vertical avoidance for a terrain return (GPWS-like PULL_UP and climb target)."""
    de, dn, du = ret.direction_enu
    closing = aircraft.v_east_mps * de + aircraft.v_north_mps * dn + aircraft.v_up_mps * du
    time_to_impact = ret.range_m / closing if closing > 0.0 else math.inf
    if time_to_impact >= config.pull_up_time_s:
        return state
    base_up_m = aircraft.up_m - state.altitude_offset_m
    target = max(
        state.altitude_target_m,
        state.altitude_offset_m + config.pull_up_step_m,
        ret.hit_enu_m[2] + config.terrain_clearance_m - base_up_m,
    )
    target = min(target, config.max_altitude_offset_m)
    climb_start = state.climb_start_s
    if ret.t_s - state.last_warning_s > config.pull_up_hold_s:
        events.append(Advisory(ret.t_s, AdvisoryLevel.PULL_UP, ret.range_m))
    if math.isnan(climb_start):
        climb_start = ret.t_s
    return replace(
        state, altitude_target_m=target, last_warning_s=ret.t_s, climb_start_s=climb_start
    )


def avoidance_on_sample(
    state: AvoidanceState,
    sample: PerceivedSample,
    aircraft: AircraftState,
    config: AdaptedPathConfig,
) -> AvoidanceState:
    """Take one perceived laser sample (with the aircraft's state at its time) into the state.

    Decisions (TA, RA, a new drift path, a climb target) are queued in the state and handed out
    by the next :func:`avoidance_update`.
    """
    dcfg = config.detection
    ret = perceive_return(sample, dcfg)
    if ret is None:  # a beam without a return: free space the tracker may need
        tracks = observe_free_ray(state.tracks, sample, dcfg)
        return state if tracks is state.tracks else replace(state, tracks=tracks)
    events: list[Event] = []
    if ret.kind is ReturnKind.TERRAIN:
        state = _terrain_return(state, ret, aircraft, config, events)
        return replace(state, pending_events=state.pending_events + tuple(events))
    tracks, index, new = associate(state.tracks, ret, dcfg, state.next_track_id)
    state = replace(state, tracks=tracks, next_track_id=state.next_track_id + int(new))
    track = tracks[index]
    if track_extent_m(track) > dcfg.wide_obstacle_m:
        # Rule 3: a wide object (ridge, wall) is terrain-like: vertical avoidance.
        state = _terrain_return(state, ret, aircraft, config, events)
        return replace(state, pending_events=state.pending_events + tuple(events))
    if new:
        events.append(Advisory(ret.t_s, AdvisoryLevel.TA, ret.distance_m))
    state = _lateral_decision(state, track, ret, aircraft, config, events)
    return replace(state, pending_events=state.pending_events + tuple(events))


class _Cue(NamedTuple):
    """What a lateral decision is about: a return (its time, horizontal distance ``D`` and hit
    point), or a track lost before its motion was known (its last return)."""

    t_s: float
    distance_m: float
    hit_enu_m: Vec3


def _assess(
    track: Track,
    ret: _Cue | ObstacleReturn,
    aircraft: AircraftState,
    config: AdaptedPathConfig,
    lost: bool = False,
) -> tuple[Category, float, bool] | None:
    """``(category, time to go, moving)`` of a return whose track may need a manoeuvre now, or
    None when it needs none yet: its motion is still unknown (and it is farther than Table 2's
    near distance, so there is time to learn it), or it is traffic that is not closing, or
    traffic whose time to go is above ``ra_time_to_go_s`` (and farther than near: the TA
    stands, the RA waits). A ``lost`` track (no return for ``lost_after_s`` before its motion
    was known) is taken for static: nothing more will be learnt about it."""
    dcfg, table = config.detection, config.table
    near = ret.distance_m < table.near_m
    if lost:
        return table.classify(ret.distance_m), math.inf, False
    if not motion_known(track, dcfg) and not near:
        return None
    if not is_moving(track, dcfg):
        return table.classify(ret.distance_m), math.inf, False
    closing = closing_speed_mps(
        track,
        (aircraft.east_m, aircraft.north_m),
        (aircraft.v_east_mps, aircraft.v_north_mps),
        ret.t_s,
        dcfg,
    )
    tau = time_to_go_s(ret.distance_m, closing)
    if math.isinf(tau) or (tau > table.ra_time_to_go_s and not near):
        return None
    return table.classify_moving(ret.distance_m, tau), tau, True


def _lateral_decision(
    state: AvoidanceState,
    track: Track,
    ret: _Cue | ObstacleReturn,
    aircraft: AircraftState,
    config: AdaptedPathConfig,
    events: list[Event],
    lost: bool = False,
) -> AvoidanceState:
    """The RA side of an obstacle return: a manoeuvre only for a track that needs one now
    (:func:`_assess`) and that threatens the path still to be flown (:func:`_threatens`); a new
    drift from nominal flight or a rejoin, or a turn further out during a drift. Everything else
    is remembered (the track) and changes nothing."""
    assessed = _assess(track, ret, aircraft, config, lost)
    if assessed is None:
        return state
    category, tau, moving = assessed
    # hysteresis: a track the drift already answers must come a quarter closer to escalate
    margin = 0.75 if track.id in state.manoeuvre_tracks else 1.0
    if not _threatens(state, track, aircraft, config, margin * config.clearance_m):
        return state
    state, cp = _project_original(state, aircraft)
    drifting = state.phase is Phase.DRIFT and state.category is not None
    if drifting:
        assert state.category is not None and state.side is not None
        category = more_severe(category, state.category)
        reference = math.atan2(cp.tangent_east, cp.tangent_north)
        sign = 1.0 if state.side is Direction.RIGHT else -1.0
        deviation = sign * math.remainder(state.drift_course_rad - reference, 2.0 * math.pi)
        side, least = state.side, deviation + config.deviation_step_rad
    else:
        side, least = side_from_curvature(cp.curvature_1pm, config), 0.0
    state = replace(state, manoeuvre_tracks=state.manoeuvre_tracks | {track.id})
    side, deviation, clear = _choose_drift(state, aircraft, cp, category, side, least, config)
    if drifting and side is state.side and abs(deviation - state.drift_rad) < 1e-9:
        return replace(state, replan_requested=not clear)  # already flying it
    events.extend(_close_record(state, ret.t_s))  # the open drift or rejoin ends here
    manoeuvre = state.manoeuvre_tracks if drifting else frozenset({track.id})
    state = _start_drift(
        state, aircraft, cp, category, side, deviation, ret.distance_m, ret.t_s, config
    )
    state = replace(state, manoeuvre_tracks=manoeuvre, replan_requested=not clear)
    position = (aircraft.east_m, aircraft.north_m, aircraft.up_m)
    events.append(
        Detection(
            ret.t_s,
            ret.distance_m,
            category,
            side,
            cp.curvature_1pm,
            position,
            ret.hit_enu_m,
            track.id,
            tau,
            moving,
        )
    )
    events.append(Advisory(ret.t_s, AdvisoryLevel.RA, ret.distance_m))
    return state


def _decide_lost(
    state: AvoidanceState, aircraft: AircraftState, config: AdaptedPathConfig
) -> AvoidanceState:
    """Tracks whose returns stopped (``lost_after_s``) before their motion was known are decided
    once, as static obstacles at their remembered position (a scan weave that crosses an object
    once gives a burst of a few tenths of a second: waiting for more could be too late)."""
    dcfg = config.detection
    t = aircraft.t_s
    events: list[Event] = []
    lost = [
        tr
        for tr in state.tracks
        if tr.id not in state.decided_tracks
        and t - tr.last_t_s > config.lost_after_s
        and not motion_known(tr, dcfg)
        and track_extent_m(tr) <= dcfg.wide_obstacle_m
    ]
    for tr in lost:
        pe, pn = memory_position_en_m(tr, t, dcfg)
        distance = math.hypot(pe - aircraft.east_m, pn - aircraft.north_m)
        cue = _Cue(tr.last_t_s, distance, tr.last_hit_enu_m)
        state = _lateral_decision(state, tr, cue, aircraft, config, events, lost=True)
    if lost:
        state = replace(
            state,
            decided_tracks=state.decided_tracks | {tr.id for tr in lost},
            pending_events=state.pending_events + tuple(events),
        )
    return state


def _path_ahead_m(path: BezierPath, s_m: NDArray[np.float64]) -> NDArray[np.float64]:
    """Positions (east, north; m) at arc lengths ``s_m``, beyond the end along the end tangent
    (as the follower flies it)."""
    inside = np.minimum(s_m, path.length_m)
    xy = path.position(inside)
    beyond = s_m - inside
    if np.any(beyond > 0.0):
        te, tn = (float(c) for c in path.tangent(path.length_m))
        xy = xy + beyond[:, None] * np.array((te, tn))[None, :]
    return xy


def _predicted_clearance_m(
    path: BezierPath,
    s_from_m: float,
    tracks: tuple[Track, ...],
    aircraft: AircraftState,
    config: AdaptedPathConfig,
) -> float:
    """Least predicted horizontal distance (m) between the aircraft flying ``path`` from
    ``s_from_m`` at its ground speed for ``threat_horizon_s`` and each narrow track: a static
    track's remembered points (:func:`_track_points`), a moving track's remembered position
    moved on with its velocity at the same times (its closest approach). ``inf`` without
    tracks."""
    dcfg = config.detection
    speed = max(math.hypot(aircraft.v_east_mps, aircraft.v_north_mps), 1.0)
    length = speed * config.threat_horizon_s
    s = s_from_m + np.linspace(0.0, length, max(math.ceil(length / 5.0), 1) + 1)
    xy = _path_ahead_m(path, s)
    t = (s - s_from_m) / speed
    best = math.inf
    for tr in tracks:
        if track_extent_m(tr) > dcfg.wide_obstacle_m:
            continue
        if is_moving(tr, dcfg):
            v = track_velocity_en_mps(tr, dcfg)
            assert v is not None
            pe, pn = memory_position_en_m(tr, aircraft.t_s, dcfg)
            d = np.hypot(xy[:, 0] - (pe + v[0] * t), xy[:, 1] - (pn + v[1] * t))
            best = min(best, float(d.min()))
            continue
        for pe, pn in _track_points(tr, aircraft.t_s, dcfg):
            best = min(best, float(np.hypot(xy[:, 0] - pe, xy[:, 1] - pn).min()))
    return best


def _threatens(
    state: AvoidanceState,
    track: Track,
    aircraft: AircraftState,
    config: AdaptedPathConfig,
    clearance_m: float,
) -> bool:
    """A track is a threat when its predicted closest approach to the path still to be flown
    (the current path from the aircraft's closest point) is inside ``clearance_m``."""
    cp = state.path.closest_point((aircraft.east_m, aircraft.north_m), state.path_hint)
    return _predicted_clearance_m(state.path, cp.s_m, (track,), aircraft, config) < clearance_m


def _choose_drift(
    state: AvoidanceState,
    aircraft: AircraftState,
    cp: ClosestPoint,
    category: Category,
    preferred: Direction,
    least_rad: float,
    config: AdaptedPathConfig,
) -> tuple[Direction, float, bool]:
    """The drift to fly: ``(side, deviation from the original course, clear)``.

    Candidates: the preferred side from ``max(Table 2 angle, least_rad)``, the other side from
    the Table 2 angle, each in steps of ``deviation_step_rad`` up to ``max_drift_rad``. The
    first that keeps ``clearance_m`` from every remembered track (predicted) wins, in the
    order: preferred at its first angle, other at its first angle, then both sides step by
    step (preferred first). None clear: ``clear`` False (the drift cannot clear: hand over to
    replanning) and the candidate of the largest clearance over every angle from the Table 2
    one to the bound on both sides (the preferred side's unless the other clears at least
    ``deviation_hold_m`` more); during a drift the one being flown is kept unless another
    clears at least ``deviation_hold_m`` more (no flip-flop)."""
    bound = config.max_drift_rad
    table_rad = min(config.table.drift_rad(category), bound)
    other = Direction.LEFT if preferred is Direction.RIGHT else Direction.RIGHT
    first = min(max(table_rad, least_rad), bound)
    order = [(preferred, first), (other, table_rad)]
    order += _interleaved(preferred, first, other, table_rad, config)
    ahead = tuple(
        tr
        for tr in state.tracks
        if not _is_passed(tr, aircraft, _course(aircraft), config.detection, config)
    )
    seen: dict[tuple[Direction, float], float] = {}
    for side, dev in order:
        clearance = _drift_clearance_m(state, aircraft, cp, side, dev, ahead, config)
        seen[(side, dev)] = clearance
        if clearance >= config.clearance_m:
            return side, dev, True
    every = [(preferred, table_rad), *_interleaved(preferred, table_rad, other, table_rad, config)]
    for side, dev in every:
        if (side, dev) not in seen:
            seen[(side, dev)] = _drift_clearance_m(state, aircraft, cp, side, dev, ahead, config)
    (side, dev), clearance = max(seen.items(), key=lambda item: item[1])
    mine = max((c, k) for k, c in seen.items() if k[0] is preferred)
    if side is not preferred and mine[0] >= clearance - config.deviation_hold_m:
        (side, dev), clearance = mine[1], mine[0]  # no better elsewhere: the preferred side
    if least_rad > 0.0 and state.side is not None:  # drifting: hold unless clearly better
        now = (state.side, state.drift_rad)
        held = _drift_clearance_m(state, aircraft, cp, now[0], now[1], ahead, config)
        if held >= clearance - config.deviation_hold_m:
            return now[0], now[1], False
    return side, dev, False


def _interleaved(
    a: Direction, a_from: float, b: Direction, b_from: float, config: AdaptedPathConfig
) -> list[tuple[Direction, float]]:
    """Angles beyond ``a_from`` on side ``a`` and ``b_from`` on side ``b`` in steps of
    ``deviation_step_rad`` up to ``max_drift_rad`` (the bound itself included), a first."""
    bound, step = config.max_drift_rad, config.deviation_step_rad
    out: list[tuple[Direction, float]] = []
    k = 1
    while a_from + k * step < bound + step or b_from + k * step < bound + step:
        for side, start in ((a, a_from), (b, b_from)):
            if start + k * step < bound + step:
                out.append((side, min(start + k * step, bound)))
        k += 1
    return [c for i, c in enumerate(out) if c not in out[:i]]


def _drift_clearance_m(
    state: AvoidanceState,
    aircraft: AircraftState,
    cp: ClosestPoint,
    side: Direction,
    deviation_rad: float,
    tracks: tuple[Track, ...],
    config: AdaptedPathConfig,
) -> float:
    """Predicted clearance (m) of the drift path ``deviation_rad`` to ``side`` from the
    remembered ``tracks``."""
    reference = math.atan2(cp.tangent_east, cp.tangent_north)
    target = _limited_target(drift_course_rad(reference, side, deviation_rad), aircraft)
    path = drift_path(
        (aircraft.east_m, aircraft.north_m),
        _course(aircraft),
        target,
        config.drift_extra_m,
        config,
    )
    return _predicted_clearance_m(path, 0.0, tracks, aircraft, config)


def _track_points(track: Track, t_s: float, config: DetectionConfig) -> list[tuple[float, float]]:
    """Remembered positions of a track for the passed test: its memory point and, for a static
    track, the corners of its hit box."""
    points = [memory_position_en_m(track, t_s, config)]
    if not is_moving(track, config):
        e0, n0, e1, n1 = track.box_en_m
        points.extend(((e0, n0), (e0, n1), (e1, n0), (e1, n1)))
    return points


def _along_max_m(
    track: Track, aircraft: AircraftState, course_rad: float, config: DetectionConfig
) -> float:
    """Largest along-course distance (m) of the track's remembered points ahead of the aircraft
    (negative: all behind)."""
    ce, cn = math.sin(course_rad), math.cos(course_rad)
    return max(
        (e - aircraft.east_m) * ce + (n - aircraft.north_m) * cn
        for e, n in _track_points(track, aircraft.t_s, config)
    )


def _is_passed(
    track: Track,
    aircraft: AircraftState,
    course_rad: float,
    dcfg: DetectionConfig,
    config: AdaptedPathConfig,
) -> bool:
    """Passed: every remembered point of the track is ``pass_behind_m`` behind the aircraft;
    a moving track unseen for longer than its extrapolation horizon no longer holds the drift."""
    if is_moving(track, dcfg) and aircraft.t_s - track.last_t_s > dcfg.memory_extrapolation_s:
        return True
    return _along_max_m(track, aircraft, course_rad, dcfg) < -config.pass_behind_m


def _clear_of_tracks(
    path: BezierPath, upto_s_m: float, state: AvoidanceState, t_s: float, config: AdaptedPathConfig
) -> bool:
    """True when the path up to ``upto_s_m`` keeps ``clearance_m`` from every remembered
    (narrow) obstacle's memory point."""
    dcfg = config.detection
    points = [
        memory_position_en_m(tr, t_s, dcfg)
        for tr in state.tracks
        if track_extent_m(tr) <= dcfg.wide_obstacle_m
    ]
    if not points:
        return True
    upto = min(upto_s_m, path.length_m)
    s = np.linspace(0.0, upto, max(math.ceil(upto / 5.0), 1) + 1)
    xy = path.position(s)
    obstacles = np.array(points)
    d = np.hypot(xy[:, None, 0] - obstacles[None, :, 0], xy[:, None, 1] - obstacles[None, :, 1])
    return bool(d.min() >= config.clearance_m)


_REJOIN_FACTORS = (1.0, 1.5, 2.25, 3.375, 5.0)
_REJOIN_HEAD_U = np.linspace(0.0, 3.0, 3 * 128 + 1)
"""Parameters of the rejoin curve's three segments where its curvature is checked."""
_FORGET_INTERVAL_S = 1.0


def _try_rejoin(
    state: AvoidanceState, aircraft: AircraftState, config: AdaptedPathConfig
) -> tuple[BezierPath, float] | None:
    """The first rejoin candidate that clears every remembered obstacle, or None."""
    state, cp = _project_original(state, aircraft)
    base = max(config.rejoin_ahead_m, abs(cp.cross_track_m) / math.tan(config.rejoin_angle_rad))
    course = _course(aircraft)
    start, start_course = splice_point(
        state.path, (aircraft.east_m, aircraft.north_m), course, state.path_hint
    )
    radius = flyable_turn_radius_m(
        aircraft.airspeed_mps,
        math.hypot(aircraft.v_east_mps, aircraft.v_north_mps),
        config.bank_limit_rad,
        config.min_turn_radius_m,
    )
    for factor in _REJOIN_FACTORS:
        try:
            path, junction = rejoin_path(
                start, start_course, state.original, cp.s_m + factor * base
            )
        except InputError:
            continue
        head_kappa = np.abs(path.curvature_at_parameter(_REJOIN_HEAD_U))
        if float(head_kappa.max()) * radius > 1.0:
            continue
        if _clear_of_tracks(path, junction + config.rejoin_ahead_m, state, aircraft.t_s, config):
            return path, junction
    if cp.s_m + base >= state.original.length_m:
        # Every rejoin point lies beyond the original's end, so all candidates are the same
        # tangent arrival at the end point, which may need a turn tighter than the aircraft can
        # fly: head for the end point instead (a path tangent to the course, the end free).
        end = state.original.end_m
        if math.hypot(end[0] - aircraft.east_m, end[1] - aircraft.north_m) > 2.0:
            try:
                path = BezierPath.from_state((aircraft.east_m, aircraft.north_m), course, [end])
            except InputError:
                return None
            if _clear_of_tracks(path, path.length_m, state, aircraft.t_s, config):
                return path, path.length_m
    return None


def avoidance_update(
    state: AvoidanceState, aircraft: AircraftState, config: AdaptedPathConfig
) -> tuple[AvoidanceState, AvoidanceOutput]:
    """Advance the manager to the aircraft's state: hand out queued decisions, ramp the altitude
    offset, rejoin once every remembered obstacle of the drift is passed, finish a rejoin once
    the aircraft is back on the original path, forget tracks far behind."""
    t = aircraft.t_s
    if state.tracks:
        state = _decide_lost(state, aircraft, config)
    events: list[Event] = list(state.pending_events)
    dt = 0.0 if math.isnan(state.last_update_s) else max(t - state.last_update_s, 0.0)
    target, offset, climb_start = _vertical_update(state, t, dt, config, events)
    # one replace for the common case (nothing but the clock moves): ~10 µs per update
    changes: dict[str, object] = {"last_update_s": t}
    if (target, offset) != (state.altitude_target_m, state.altitude_offset_m):
        changes["altitude_target_m"] = target
        changes["altitude_offset_m"] = offset
    if climb_start is not state.climb_start_s:
        changes["climb_start_s"] = climb_start
    if state.pending_path is not None or state.pending_events:
        changes["pending_path"] = None
        changes["pending_events"] = ()
    pending_path = state.pending_path

    dcfg = config.detection
    course = _course(aircraft)
    state, pending_path = _lateral_update(state, aircraft, course, config, events, pending_path)

    # forget tracks far behind (never the ones the drift must still pass, nor a transponder's:
    # its next report would start it again), once a second
    if state.tracks and t >= state.next_forget_s:
        changes["tracks"] = tuple(
            tr
            for tr in state.tracks
            if tr.id in state.manoeuvre_tracks
            or tr.address is not None
            or _along_max_m(tr, aircraft, course, dcfg) >= -config.forget_behind_m
        )
        changes["next_forget_s"] = t + _FORGET_INTERVAL_S
    state = replace(state, **changes)
    return state, AvoidanceOutput(pending_path, offset, tuple(events))


def _vertical_update(
    state: AvoidanceState, t_s: float, dt_s: float, config: AdaptedPathConfig, events: list[Event]
) -> tuple[float, float, float]:
    """The vertical part of :func:`avoidance_update`: the altitude target back to zero after the
    pull-up hold, the offset rate-limited towards it, the climb record closed (appended to
    ``events``) once both are back at zero. Returns (target m, offset m, climb start s)."""
    target = state.altitude_target_m
    if t_s - state.last_warning_s > config.pull_up_hold_s:
        target = 0.0
    offset = state.altitude_offset_m
    if offset < target:
        offset = min(target, offset + config.climb_rate_mps * dt_s)
    elif offset > target:
        offset = max(target, offset - config.descent_rate_mps * dt_s)
    climb_start = state.climb_start_s
    if not math.isnan(climb_start) and offset == 0.0 and target == 0.0:
        events.append(Manoeuvre(climb_start, t_s, ManoeuvreKind.CLIMB, None, Direction.UP, 0.0))
        climb_start = math.nan
    return target, offset, climb_start


def _lateral_update(
    state: AvoidanceState,
    aircraft: AircraftState,
    course_rad: float,
    config: AdaptedPathConfig,
    events: list[Event],
    pending_path: BezierPath | None,
) -> tuple[AvoidanceState, BezierPath | None]:
    """The lateral part of :func:`avoidance_update`: a drift whose remembered obstacles are all
    passed tries to rejoin (the rejoin path becomes ``pending_path``), a rejoin back on the
    original path ends in nominal; closed records are appended to ``events``."""
    t = aircraft.t_s
    dcfg = config.detection
    if state.phase is Phase.DRIFT and t >= state.next_rejoin_try_s:
        by_id = {tr.id: tr for tr in state.tracks}
        passed = all(
            _is_passed(by_id[i], aircraft, course_rad, dcfg, config)
            for i in by_id.keys() & state.manoeuvre_tracks
        )
        found = _try_rejoin(state, aircraft, config) if passed else None
        if found is not None:
            path, junction = found
            events.extend(_close_record(state, t))
            state = replace(
                state,
                phase=Phase.REJOIN,
                path=path,
                path_hint=None,
                junction_s_m=band_entry_s_m(
                    path, junction, state.original, config.rejoin_tolerance_m
                ),
                record_start_s=t,
                manoeuvre_tracks=frozenset(),
                replan_requested=False,
            )
            pending_path = path
        elif passed:
            state = replace(state, next_rejoin_try_s=t + config.rejoin_retry_s)
    if state.phase is Phase.REJOIN:
        cp = state.path.closest_point((aircraft.east_m, aircraft.north_m), state.path_hint)
        state = replace(state, path_hint=cp)
        back = False
        if cp.s_m >= state.junction_s_m:  # the curve stays near the original: back on it yet?
            state, on_original = _project_original(state, aircraft)
            back = back_on_path(on_original, course_rad, config.rejoin_tolerance_m)
        if back:
            events.extend(_close_record(state, t))
            state = replace(
                state,
                phase=Phase.NOMINAL,
                category=None,
                side=None,
                record_start_s=math.nan,
                junction_s_m=math.nan,
            )
    return state, pending_path


def avoidance_finish(state: AvoidanceState, t_s: float) -> tuple[AvoidanceState, tuple[Event, ...]]:
    """End of the run: close the open drift/rejoin and climb records at ``t_s``, and hand out
    any queued events."""
    events: list[Event] = list(state.pending_events)
    events.extend(_close_record(state, t_s))
    if not math.isnan(state.climb_start_s):
        events.append(
            Manoeuvre(state.climb_start_s, t_s, ManoeuvreKind.CLIMB, None, Direction.UP, 0.0)
        )
    state = replace(
        state, record_start_s=math.nan, climb_start_s=math.nan, pending_events=(), pending_path=None
    )
    return state, tuple(events)
