"""Path following: a Bézier path and the aircraft state in, course/bank/altitude/airspeed out.

The law is a vector field about the path (Nelson, Barber, McLain & Beard, "Vector field path
following for miniature air vehicles", IEEE T-RO 2007) with curvature feed-forward:

    chi_cmd = chi_path + chi_inf · (2/pi) · atan(k · e) + course_offset
    bank_ff = -atan(Vg² · kappa_e / g) · max(0, cos(chi - chi_path))
    kappa_e = kappa / (1 - kappa · e)

with ``chi_path`` the path course at the closest point, ``e`` the signed cross-track error
(> 0 left of the path), ``kappa`` the path's signed curvature there (eq. (3), > 0 = left turn),
``kappa_e`` the curvature of the parallel curve through the aircraft, ``Vg`` the groundspeed.
Left turns need negative bank (bank > 0 = right wing down), hence the minus sign. Far from the
path the aircraft approaches at ``chi_inf`` (< 90°), so from any offset it turns toward the path
along the shortest way and never loops.

:func:`bank_from_course` is a proportional course-to-bank law on top (course rate proportional
to the course error, turned into a coordinated bank): enough for the kinematic twin; the 6-DOF
autopilot uses its own designed course loop with ``course_cmd_rad`` and ``bank_ff_rad``.

Path swaps (avoidance): :func:`swap_path` installs a new path; at the next step the jump between
the old and the new path's commands (course, feed-forward bank and bank) is captured and faded
out linearly over ``FollowerParams.swap_blend_s``, so every command is continuous at a swap
whatever the new path looks like.

Beyond the path's ends the path is extended by its end tangents: the along-track distance keeps
growing past ``length_m`` and the cross-track error is measured from the extension line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

from sna.dynamics.interface import AircraftState
from sna.errors import InputError
from sna.paths.bezier import BezierPath, ClosestPoint

__all__ = [
    "FollowerParams",
    "FollowerState",
    "GuidanceCommand",
    "PathFollower",
    "bank_from_course",
    "crab_heading_rad",
    "follower_start",
    "follower_step",
    "swap_path",
    "wrap_angle",
]

GRAVITY_MPS2 = 9.80665
_PI = math.pi
_TWO_PI = 2.0 * math.pi
_atan = math.atan
_atan2 = math.atan2
_cos = math.cos
_fmod = math.fmod
_sqrt = math.sqrt
_new_tuple = tuple.__new__


def wrap_angle(angle_rad: float) -> float:
    """The angle in (-pi, pi]."""
    a = math.fmod(angle_rad + math.pi, _TWO_PI)
    if a <= 0.0:
        a += _TWO_PI
    return a - math.pi


@dataclass(frozen=True, slots=True)
class FollowerParams:
    """Tuning of the path follower (SI units, radians)."""

    course_inf_rad: float = math.radians(80.0)
    """Approach angle to the path far from it (chi_inf, must be in (0, 90°])."""
    cross_track_gain_1pm: float = 1.0 / 60.0
    """k of the vector field: the approach angle is half of chi_inf at e = 1/k (60 m)."""
    course_gain_1ps: float = 0.7
    """Course rate per radian of course error in :func:`bank_from_course` (1/s)."""
    bank_limit_rad: float = math.radians(35.0)
    """Largest bank command (the issue's default 35°)."""
    swap_blend_s: float = 3.0
    """Time over which the command jump of a path swap is faded out (s)."""
    min_groundspeed_mps: float = 5.0
    """Floor of the groundspeed used in the feed-forward (guards a hovering-in-wind case)."""

    def __post_init__(self) -> None:
        if not 0.0 < self.course_inf_rad <= math.pi / 2.0:
            raise InputError(f"course_inf_rad must be in (0, pi/2], got {self.course_inf_rad}")
        for name in ("cross_track_gain_1pm", "course_gain_1ps", "min_groundspeed_mps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f"{name} must be > 0, got {value}")
        if not 0.0 < self.bank_limit_rad < math.radians(80.0):
            raise InputError(f"bank_limit_rad must be in (0, 80°), got {self.bank_limit_rad}")
        if not (math.isfinite(self.swap_blend_s) and self.swap_blend_s >= 0.0):
            raise InputError(f"swap_blend_s must be >= 0, got {self.swap_blend_s}")


class GuidanceCommand(NamedTuple):
    """What the follower commands and what it measured (SI, radians, ENU)."""

    course_cmd_rad: float
    """Commanded course over ground, clockwise from north, (-pi, pi]."""
    bank_ff_rad: float
    """Feed-forward bank from the path curvature (> 0 right)."""
    bank_cmd_rad: float
    """Bank from :func:`bank_from_course` (feed-forward + proportional course law), limited."""
    alt_cmd_msl_m: float
    airspeed_cmd_mps: float
    cross_track_m: float
    """Signed cross-track error: > 0 when the aircraft is LEFT of the path."""
    along_track_m: float
    """Arc length of the closest point; beyond the ends measured along the end tangents."""
    progress: float
    """along_track_m / length_m clipped to [0, 1]."""
    distance_to_go_m: float
    """length_m - along_track_m (negative once past the end)."""
    path_course_rad: float
    """Path course at the closest point."""
    path_curvature_1pm: float
    """Path curvature at the closest point (eq. (3)); 0 on the end extensions."""
    end_reached: bool
    """True once the aircraft has passed the plane through the path's end normal to it."""


class FollowerState(NamedTuple):
    """Explicit state of the follower between steps."""

    path: BezierPath
    alt_cmd_msl_m: float
    airspeed_cmd_mps: float
    hint: ClosestPoint | None
    """Last projection (the incremental closest-point search starts there)."""
    last: GuidanceCommand | None
    """The previous output (None before the first step)."""
    swap_pending: bool
    blend_course_rad: float
    blend_ff_rad: float
    blend_bank_rad: float
    blend_left_s: float


def crab_heading_rad(
    course_rad: float, airspeed_mps: float, wind_enu_mps: tuple[float, float, float]
) -> float:
    """The heading (rad, clockwise from north) whose air velocity plus the wind makes good
    ``course_rad``: ``course - asin(w_right / V)`` with ``w_right`` the wind component to the
    right of the course (the wind triangle; the nose points into the wind). Raises
    :class:`InputError` when the crosswind is as fast as the airspeed (no course can be held)."""
    we, wn = wind_enu_mps[0], wind_enu_mps[1]
    w_right = we * math.cos(course_rad) - wn * math.sin(course_rad)
    if not abs(w_right) < airspeed_mps:
        raise InputError(
            f"a crosswind of {abs(w_right):.2f} m/s cannot be crabbed at {airspeed_mps:g} m/s"
        )
    return wrap_angle(course_rad - math.asin(w_right / airspeed_mps))


def follower_start(
    path: BezierPath, *, alt_cmd_msl_m: float, airspeed_cmd_mps: float
) -> FollowerState:
    """Initial follower state for ``path`` with the mission's altitude and airspeed."""
    if not (math.isfinite(alt_cmd_msl_m) and math.isfinite(airspeed_cmd_mps)):
        raise InputError("alt_cmd_msl_m and airspeed_cmd_mps must be finite")
    return FollowerState(
        path, float(alt_cmd_msl_m), float(airspeed_cmd_mps), None, None, False, 0.0, 0.0, 0.0, 0.0
    )


def swap_path(state: FollowerState, path: BezierPath) -> FollowerState:
    """Install ``path``; the next :func:`follower_step` blends the command jump out."""
    return state._replace(path=path, hint=None, swap_pending=state.last is not None)


def bank_from_course(
    course_cmd_rad: float,
    course_rad: float,
    bank_ff_rad: float,
    groundspeed_mps: float,
    params: FollowerParams,
) -> float:
    """Proportional course-to-bank law: bank = ff + atan(Vg · k_chi · wrap(chi_cmd - chi) / g),
    limited to ±``params.bank_limit_rad``. > 0 = right bank (course increasing)."""
    error = wrap_angle(course_cmd_rad - course_rad)
    vg = max(groundspeed_mps, params.min_groundspeed_mps)
    bank = bank_ff_rad + math.atan(vg * params.course_gain_1ps * error / GRAVITY_MPS2)
    limit = params.bank_limit_rad
    return -limit if bank < -limit else (limit if bank > limit else bank)


def _constants(params: FollowerParams) -> tuple[float, float, float, float, float, float]:
    """The tuning as the step uses it: chi_inf·2/pi, k, the groundspeed floor, the bank limit,
    the course gain, the swap blend time."""
    return (
        params.course_inf_rad * (2.0 / math.pi),
        params.cross_track_gain_1pm,
        params.min_groundspeed_mps,
        params.bank_limit_rad,
        params.course_gain_1ps,
        params.swap_blend_s,
    )


_last_constants: list[Any] = [None]
"""One-entry cache of :func:`_constants` for :func:`follower_step` called with the same params:
(params, constants), replaced whole so that a reader always sees a matching pair."""


def follower_step(
    state: FollowerState,
    aircraft: AircraftState,
    params: FollowerParams,
    dt_s: float,
    *,
    course_offset_rad: float = 0.0,
    bank_offset_rad: float = 0.0,
    cross_track_bias_m: float = 0.0,
) -> tuple[FollowerState, GuidanceCommand]:
    """One guidance step: project the aircraft onto the path, compute the commands.

    ``course_offset_rad`` is added to the course command (the scan weave's periodic offset),
    ``bank_offset_rad`` to the feed-forward bank (the weave's turn, so that it is flown and
    not only commanded), and ``cross_track_bias_m`` is taken off the cross-track error the
    vector field sees (the weave's own excursion; the reported ``cross_track_m`` is the true
    one). See :meth:`sna.guidance.scan.ScanWeave.terms`.
    ``dt_s`` is the time since the previous step (it paces the swap blend). Plain floats
    throughout (it runs at the control rate); the bank command is :func:`bank_from_course`.
    """
    entry = _last_constants[0]
    if entry is not None and entry[0] is params:
        constants = entry[1]
    else:
        constants = _constants(params)
        _last_constants[0] = (params, constants)
    raw, command = _step(
        state, aircraft, constants, dt_s, course_offset_rad, bank_offset_rad, cross_track_bias_m
    )
    return _as_state(raw), command


def _step(
    state: tuple[Any, ...],
    aircraft: AircraftState,
    constants: tuple[float, float, float, float, float, float],
    dt_s: float,
    course_offset_rad: float,
    bank_offset_rad: float = 0.0,
    cross_track_bias_m: float = 0.0,
) -> tuple[tuple[Any, ...], GuidanceCommand]:
    """:func:`follower_step` on a state tuple, with the tuning as :func:`_constants`.

    The hot path: tuples read by index and unpacking instead of attribute lookups, helpers
    inlined, same arithmetic. The new state is a plain tuple in :class:`FollowerState`'s field
    order whose hint may be a plain tuple in :class:`ClosestPoint`'s (building the two
    NamedTuples costs more than the rest of the bookkeeping); :func:`_as_state` makes the
    public :class:`FollowerState` of it. The guidance law is :func:`_course_bank_cmds_rad`,
    the swap blend and the outputs :func:`_blend_and_pack`."""
    path = state[0]
    hint = state[3]
    # AircraftState fields 1, 2: east, north
    east = aircraft[1]
    north = aircraft[2]
    if hint is None:
        cp = path.closest_point((east, north))
    else:
        cp = path._track(east, north, hint[1], 100.0)  # closest_point((east, north), hint)
    along, u, cp_east, cp_north, tx, ty, kappa, _, cross = cp
    if u <= 0.0 or u >= path._segments:
        # On an end extension: measure along the end tangent line.
        de = east - cp_east
        dn = north - cp_north
        beyond = de * tx + dn * ty
        if (u > 0.0 and beyond > 0.0) or (u <= 0.0 and beyond < 0.0):
            along += beyond
            cross = -ty * de + tx * dn
            kappa = 0.0
    chi_path, course_cmd, bank_ff, bank_cmd = _course_bank_cmds_rad(
        aircraft,
        constants,
        tx,
        ty,
        kappa,
        cross,
        course_offset_rad,
        bank_offset_rad,
        cross_track_bias_m,
    )
    return _blend_and_pack(
        state, constants, dt_s, cp, along, cross, kappa, chi_path, course_cmd, bank_ff, bank_cmd
    )


def _course_bank_cmds_rad(
    aircraft: AircraftState,
    constants: tuple[float, float, float, float, float, float],
    tx: float,
    ty: float,
    kappa_per_m: float,
    cross_m: float,
    course_offset_rad: float,
    bank_offset_rad: float,
    cross_track_bias_m: float,
) -> tuple[float, float, float, float]:
    """The guidance law of :func:`_step` at the path point with unit tangent ``(tx, ty)``
    (east, north), curvature ``kappa_per_m`` and signed cross-track ``cross_m``: the path
    course, the vector-field course command, the curvature feed-forward bank and the bank
    command (all rad, before the swap blend). ``wrap_angle`` and ``bank_from_course`` inlined."""
    course_gain, cross_gain, vg_floor, limit, chi_gain, _ = constants
    # AircraftState fields 4, 5: velocity east, north
    v_east = aircraft[4]
    v_north = aircraft[5]
    # vector field (course) and curvature feed-forward (bank); wrap_angle inlined
    chi_path = _atan2(tx, ty)
    course_cmd = _fmod(
        chi_path
        + course_gain * _atan(cross_gain * (cross_m - cross_track_bias_m))
        + course_offset_rad
        + _PI,
        _TWO_PI,
    )
    if course_cmd <= 0.0:
        course_cmd += _TWO_PI
    course_cmd -= _PI
    vg = _sqrt(v_east * v_east + v_north * v_north)
    if vg < vg_floor:
        vg = vg_floor
    course = _atan2(v_east, v_north)
    ke = kappa_per_m * cross_m
    ke = -0.5 if ke < -0.5 else (0.5 if ke > 0.5 else ke)
    alignment = _cos(course - chi_path)
    if alignment > 0.0:
        bank_ff = -_atan(vg * vg * kappa_per_m / ((1.0 - ke) * GRAVITY_MPS2)) * alignment
    else:
        bank_ff = 0.0
    bank_ff += bank_offset_rad

    # bank_from_course, inlined
    error = _fmod(course_cmd - course + _PI, _TWO_PI)
    if error <= 0.0:
        error += _TWO_PI
    error -= _PI
    bank_cmd = bank_ff + _atan(vg * chi_gain * error / GRAVITY_MPS2)
    bank_cmd = -limit if bank_cmd < -limit else (limit if bank_cmd > limit else bank_cmd)
    return chi_path, course_cmd, bank_ff, bank_cmd


def _blend_and_pack(
    state: tuple[Any, ...],
    constants: tuple[float, float, float, float, float, float],
    dt_s: float,
    cp: tuple[Any, ...],
    along_m: float,
    cross_m: float,
    kappa_per_m: float,
    chi_path_rad: float,
    course_cmd_rad: float,
    bank_ff_rad: float,
    bank_cmd_rad: float,
) -> tuple[tuple[Any, ...], GuidanceCommand]:
    """The end of :func:`_step`: blend a path swap's command jump out over ``swap_blend_s``,
    then build the :class:`GuidanceCommand` and the new state tuple (``cp`` the new hint)."""
    # the state tuple in FollowerState's field order (3, the old hint, is replaced by cp)
    path, alt_cmd, airspeed_cmd, _, last, swap_pending = state[:6]
    blend_course, blend_ff, blend_bank, blend_left = state[6:]
    _, _, _, limit, _, swap_blend_s = constants
    length = path.length_m

    # swap blend
    blend_left -= dt_s
    if swap_pending and last is not None and swap_blend_s > 0.0:
        # Capture the jump against the previous output (itself possibly still blending); last
        # is the previous GuidanceCommand: 0 course_cmd_rad, 1 bank_ff_rad, 2 bank_cmd_rad.
        blend_course = wrap_angle(last[0] - course_cmd_rad)
        blend_ff = last[1] - bank_ff_rad
        blend_bank = last[2] - bank_cmd_rad
        blend_left = swap_blend_s
    if blend_left > 0.0:
        w = blend_left / swap_blend_s
        course_cmd_rad = wrap_angle(course_cmd_rad + w * blend_course)
        bank_ff_rad += w * blend_ff
        bank_cmd_rad += w * blend_bank
        bank_cmd_rad = (
            -limit if bank_cmd_rad < -limit else (limit if bank_cmd_rad > limit else bank_cmd_rad)
        )
    else:
        blend_left = blend_course = blend_ff = blend_bank = 0.0

    progress = along_m / length
    progress = 0.0 if progress < 0.0 else (1.0 if progress > 1.0 else progress)
    # tuple.__new__: positional NamedTuple construction without the keyword handling.
    command = _new_tuple(
        GuidanceCommand,
        (
            course_cmd_rad,
            bank_ff_rad,
            bank_cmd_rad,
            alt_cmd,
            airspeed_cmd,
            cross_m,
            along_m,
            progress,
            length - along_m,
            chi_path_rad,
            kappa_per_m,
            along_m >= length,
        ),
    )
    # the follower state as a plain tuple in FollowerState's field order (cp may be a plain
    # tuple in ClosestPoint's field order): see _as_state
    return (
        path,
        alt_cmd,
        airspeed_cmd,
        cp,
        command,
        False,
        blend_course,
        blend_ff,
        blend_bank,
        blend_left,
    ), command


def _as_state(raw: tuple[Any, ...]) -> FollowerState:
    """The :class:`FollowerState` for a state tuple of :func:`_step` (the hint a ClosestPoint)."""
    hint = raw[3]
    if hint is not None and type(hint) is not ClosestPoint:
        hint = _new_tuple(ClosestPoint, hint)
    return _new_tuple(FollowerState, (*raw[:3], hint, *raw[4:]))


class PathFollower:
    """A thin mutable shell around :func:`follower_step` for the simulation loop.

    It keeps the state as the plain tuple of :func:`_step` (``state`` builds the
    :class:`FollowerState` when asked), which spares two NamedTuple constructions per step.
    """

    __slots__ = ("_constants", "_params", "_raw")

    def __init__(
        self,
        path: BezierPath,
        params: FollowerParams | None = None,
        *,
        alt_cmd_msl_m: float,
        airspeed_cmd_mps: float,
    ) -> None:
        self.params = FollowerParams() if params is None else params
        self.state = follower_start(
            path, alt_cmd_msl_m=alt_cmd_msl_m, airspeed_cmd_mps=airspeed_cmd_mps
        )

    @property
    def state(self) -> FollowerState:
        """The follower's explicit state (assignable)."""
        return _as_state(self._raw)

    @state.setter
    def state(self, state: FollowerState) -> None:
        self._raw = tuple(state)

    @property
    def params(self) -> FollowerParams:
        """The tuning (assignable)."""
        return self._params

    @params.setter
    def params(self, params: FollowerParams) -> None:
        self._params = params
        self._constants = _constants(params)

    @property
    def path(self) -> BezierPath:
        """The path being followed."""
        return self.state.path

    def swap(self, path: BezierPath) -> None:
        """Follow ``path`` from now on (commands stay continuous, see the module docstring)."""
        self.state = swap_path(self.state, path)

    def step(
        self,
        aircraft: AircraftState,
        dt_s: float,
        *,
        course_offset_rad: float = 0.0,
        bank_offset_rad: float = 0.0,
        cross_track_bias_m: float = 0.0,
    ) -> GuidanceCommand:
        """One guidance step (see :func:`follower_step`)."""
        self._raw, command = _step(
            self._raw,
            aircraft,
            self._constants,
            dt_s,
            course_offset_rad,
            bank_offset_rad,
            cross_track_bias_m,
        )
        return command
