"""How an outside baseline's commanded course reaches the aircraft: through the path follower.

The baselines (:mod:`.mvp`, :mod:`.bands`, :mod:`.vfh`) decide a course over ground (radians,
clockwise from north) or "no command" (clear). They never bypass the autopilot: like the
adapted path of section IV.A they hand the follower a path (``Decision.path``).

- **A course** (:func:`course_path`): from the aircraft, tangent to its course, one cubic turning
  onto a straight line of the wanted course (G1 at the start, G2 onto the line), the line
  ``leg_m`` long (the follower extends it along its end tangent). The turn of one path is
  limited to ``max_turn_rad`` (75°) from the current course; a larger wanted turn is reached by
  the paths rebuilt as the aircraft turns. A path is rebuilt when the (limited) wanted course
  moves more than ``rebuild_rad`` from the one flown: the command's hysteresis.
- **Clear** after a course command: a rejoin onto the planned path
  (:func:`sna.avoidance.adapted_path.rejoin_path`: the curve of :mod:`sna.avoidance.rejoin`
  from the aircraft, tangent to its course, onto the planned path at ``max(rejoin_ahead_m,
  |cross-track| / tan 20°)`` ahead, then the planned path's remainder); the rejoin point moves
  farther ahead (x1.5 ... x5) until the curve turns no tighter than ``min_turn_radius_m`` nor
  than the radius flown at 60 % of ``bank_limit_rad``
  (:func:`~sna.avoidance.rejoin.flyable_turn_radius_m`).
- Clear with no room left before the planned path's end (the rejoin point would lie beyond
  it): the course direct to the path's end (the goal) instead, rebuilt like any course.
- Records: a ``heading`` manoeuvre from the first command to the rejoin (direction: the side of
  the planned course the largest deviation went to; ``drift_deg``: that deviation), then a
  ``rejoin`` until the aircraft is back on the planned path (within ``rejoin_tolerance_m``, on
  its course: :func:`~sna.avoidance.rejoin.back_on_path`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from sna.avoidance.adapted_path import Event, Manoeuvre, ManoeuvreKind, rejoin_path
from sna.avoidance.baseline_sections import HeadingCommandFields
from sna.avoidance.categories import Direction
from sna.avoidance.rejoin import (
    REJOIN_TOLERANCE_M,
    back_on_path,
    band_entry_s_m,
    flyable_turn_radius_m,
    lead_in,
    turn_curvature_1pm,
)
from sna.dynamics.interface import AircraftState
from sna.errors import InputError
from sna.paths.bezier import BezierPath, ClosestPoint

__all__ = ["CommandMode", "HeadingCommandConfig", "HeadingCommander", "course_path", "wrap"]


def wrap(angle_rad: float) -> float:
    """The angle in [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True, slots=True)
class HeadingCommandConfig:
    """Parameters of the course hand-over (SI units, radians; see the module docstring)."""

    rebuild_rad: float = math.radians(5.0)
    min_turn_radius_m: float = 60.0
    rejoin_ahead_m: float = 150.0
    rejoin_angle_rad: float = math.radians(20.0)
    leg_m: float = 1000.0
    max_turn_rad: float = math.radians(75.0)
    bank_limit_rad: float = math.radians(35.0)
    """The autopilot's bank limit: the rejoin turns no tighter than
    :func:`~sna.avoidance.rejoin.flyable_turn_radius_m` at it."""
    rejoin_tolerance_m: float = REJOIN_TOLERANCE_M
    """A rejoin ends past its junction within this of the planned path, on its course."""

    def __post_init__(self) -> None:
        for name in (
            "rebuild_rad",
            "min_turn_radius_m",
            "rejoin_ahead_m",
            "leg_m",
            "bank_limit_rad",
            "rejoin_tolerance_m",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f"{name}: must be finite and > 0, got {value!r}")
        if not 0.0 < self.max_turn_rad < math.radians(90.0):
            raise InputError(f"max_turn_rad: must be in (0, 90°), got {self.max_turn_rad!r}")


def _unit(course_rad: float) -> np.ndarray:
    return np.array((math.sin(course_rad), math.cos(course_rad)))


def course_path(
    position_en_m: tuple[float, float],
    course_rad: float,
    target_course_rad: float,
    length_m: float,
    min_turn_radius_m: float,
) -> BezierPath:
    """From ``position_en_m`` tangent to ``course_rad``, a cubic onto the straight line of
    ``target_course_rad``, then that line for ``length_m`` (ENU m; turn below 90°).

    Entry cubic ``b0 = p, b1 = p + a t0, b2 = b1 + a td, b3 = b2 + a td``: its curvature at the
    start is ``2 sin(turn) / (3 a)``, so ``a = max(10 m, 2 R sin(turn) / 3)`` starts the turn at
    radius ``R = min_turn_radius_m``; it ends on the line with zero curvature."""
    turn = abs(wrap(target_course_rad - course_rad))
    if turn >= math.radians(90.0):
        raise ValueError(f"a course path turns less than 90°, got {math.degrees(turn):.1f}°")
    p = np.asarray(position_en_m, dtype=np.float64).reshape(2)
    t0, td = _unit(course_rad), _unit(target_course_rad)
    a = max(10.0, 2.0 * min_turn_radius_m * math.sin(turn) / 3.0)
    b1 = p + a * t0
    b2 = b1 + a * td
    b3 = b2 + a * td
    rows = [p, b1, b2, b3, b3 + (length_m / 3.0) * td, b3 + (2 * length_m / 3.0) * td]
    return BezierPath(np.array([*rows, b3 + length_m * td]))


class CommandMode(StrEnum):
    """Where the hand-over stands."""

    NOMINAL = "nominal"
    HEADING = "heading"
    REJOIN = "rejoin"


def _course(aircraft: AircraftState) -> float:
    if math.hypot(aircraft.v_east_mps, aircraft.v_north_mps) > 0.5:
        return aircraft.course_rad
    return aircraft.heading_rad


class HeadingCommander:
    """The explicit state of the hand-over around the planned path ``original``."""

    def __init__(self, original: BezierPath, config: HeadingCommandConfig | None = None) -> None:
        self.config = HeadingCommandConfig() if config is None else config
        self.original = original
        self.mode = CommandMode.NOMINAL
        self.target_rad = math.nan
        """The course of the heading path flown (nan: none)."""
        self.deviation_rad = 0.0
        """Signed largest deviation of a commanded course from the planned course (> 0 right)."""
        self.record_start_s = math.nan
        self.junction_s_m = math.nan
        self.paths_built = 0
        self._hint: ClosestPoint | None = None
        self._path_hint: ClosestPoint | None = None
        self._path = original

    def planned(self, aircraft: AircraftState) -> ClosestPoint:
        """The aircraft's closest point on the planned path (incremental)."""
        self._hint = self.original.closest_point((aircraft.east_m, aircraft.north_m), self._hint)
        return self._hint

    def reference_course_rad(self, aircraft: AircraftState) -> float:
        """The course the aircraft is meant to fly now: the heading path's while one is flown,
        else the planned path's at the closest point (a scan weave's wiggle left out)."""
        if self.mode is CommandMode.HEADING and not math.isnan(self.target_rad):
            return self.target_rad
        cp = self.planned(aircraft)
        return math.atan2(cp.tangent_east, cp.tangent_north)

    def command(
        self, aircraft: AircraftState, course_rad: float | None
    ) -> tuple[BezierPath | None, tuple[Event, ...]]:
        """Fly ``course_rad`` (None: nothing to avoid). Returns a path to swap in (or None) and
        the manoeuvre records closed now."""
        if course_rad is not None:
            return self._heading(aircraft, course_rad)
        if self.mode is CommandMode.HEADING:
            return self._rejoin(aircraft)
        if self.mode is CommandMode.REJOIN:
            cp = self._path.closest_point((aircraft.east_m, aircraft.north_m), self._path_hint)
            self._path_hint = cp
            if cp.s_m >= self.junction_s_m and back_on_path(
                self.planned(aircraft), _course(aircraft), self.config.rejoin_tolerance_m
            ):
                return None, self._close(aircraft.t_s, ManoeuvreKind.REJOIN, CommandMode.NOMINAL)
        return None, ()

    def _heading(
        self, aircraft: AircraftState, course_rad: float
    ) -> tuple[BezierPath | None, tuple[Event, ...]]:
        events: tuple[Event, ...] = ()
        if self.mode is CommandMode.REJOIN:
            events = self._close(aircraft.t_s, ManoeuvreKind.REJOIN, CommandMode.NOMINAL)
        if self.mode is CommandMode.NOMINAL:
            self.mode, self.record_start_s, self.deviation_rad = (
                CommandMode.HEADING,
                aircraft.t_s,
                0.0,
            )
            self.target_rad = math.nan
        cp = self.planned(aircraft)
        deviation = wrap(course_rad - math.atan2(cp.tangent_east, cp.tangent_north))
        if abs(deviation) > abs(self.deviation_rad):
            self.deviation_rad = deviation
        current = _course(aircraft)
        turn = wrap(course_rad - current)
        limit = self.config.max_turn_rad
        target = current + math.copysign(limit, turn) if abs(turn) > limit else course_rad
        if not math.isnan(self.target_rad) and abs(wrap(target - self.target_rad)) <= (
            self.config.rebuild_rad
        ):
            return None, events
        self.target_rad = wrap(target)
        path = course_path(
            (aircraft.east_m, aircraft.north_m),
            current,
            self.target_rad,
            self.config.leg_m,
            self.config.min_turn_radius_m,
        )
        self._path, self._path_hint = path, None
        self.paths_built += 1
        return path, events

    def _rejoin(self, aircraft: AircraftState) -> tuple[BezierPath | None, tuple[Event, ...]]:
        cfg = self.config
        cp = self.planned(aircraft)
        ahead = max(cfg.rejoin_ahead_m, abs(cp.cross_track_m) / math.tan(cfg.rejoin_angle_rad))
        if cp.s_m + ahead >= self.original.length_m:
            # no room to rejoin before the end: fly direct to the path's end (the goal), as
            # BlueSky's resumption flies direct to the active waypoint
            end_e, end_n = (float(c) for c in self.original.position(self.original.length_m))
            bearing = math.atan2(end_e - aircraft.east_m, end_n - aircraft.north_m)
            return self._heading(aircraft, bearing)
        position, course = (aircraft.east_m, aircraft.north_m), _course(aircraft)
        speed = aircraft.groundspeed_mps
        radius = flyable_turn_radius_m(
            aircraft.airspeed_mps, speed, cfg.bank_limit_rad, cfg.min_turn_radius_m
        )
        # the course paths may leave the aircraft banked into a turn: roll out of it first
        turning = turn_curvature_1pm(aircraft.roll_rad, aircraft.airspeed_mps, speed)
        lead = lead_in(np.array(position), course, turning, speed) is not None
        best: tuple[BezierPath, float] | None = None
        for factor in (1.0, 1.5, 2.25, 3.375, 5.0):
            try:
                path, junction = rejoin_path(
                    position, course, self.original, cp.s_m + ahead * factor, turning, speed
                )
            except InputError:
                continue
            best = (path, junction)
            s_lead = float(path.s_at_parameter(1.0)) if lead else 0.0
            s = np.linspace(s_lead, junction, 64)
            kappa = float(np.max(np.abs(path.curvature(s))))
            if kappa * radius <= 1.0:
                break
        events = self._close(aircraft.t_s, ManoeuvreKind.HEADING, CommandMode.REJOIN)
        if best is None:  # at the planned path's end: fly the rest of it
            best = (self.original, cp.s_m)
        self._path = best[0]
        self.junction_s_m = band_entry_s_m(
            best[0], best[1], self.original, self.config.rejoin_tolerance_m
        )
        self._path_hint = None
        self.record_start_s = aircraft.t_s
        self.target_rad = math.nan
        return self._path, events

    def _close(self, t_s: float, kind: ManoeuvreKind, then: CommandMode) -> tuple[Event, ...]:
        """The open record of ``kind`` ended at ``t_s``; the mode becomes ``then``."""
        side = Direction.RIGHT if self.deviation_rad >= 0.0 else Direction.LEFT
        drift_deg = math.degrees(abs(self.deviation_rad)) if kind is ManoeuvreKind.HEADING else 0.0
        record = Manoeuvre(self.record_start_s, t_s, kind, None, side, drift_deg)
        self.mode = then
        self.record_start_s = math.nan if then is CommandMode.NOMINAL else self.record_start_s
        return (record,)

    def finish(self, t_s: float) -> tuple[Event, ...]:
        """The record still open, ended at ``t_s``."""
        if self.mode is CommandMode.HEADING:
            return self._close(t_s, ManoeuvreKind.HEADING, CommandMode.NOMINAL)
        if self.mode is CommandMode.REJOIN:
            return self._close(t_s, ManoeuvreKind.REJOIN, CommandMode.NOMINAL)
        return ()

    @staticmethod
    def from_section(
        section: HeadingCommandFields, bank_limit_rad: float = math.radians(35.0)
    ) -> HeadingCommandConfig:
        """The config from a scenario section with the fields of
        :class:`~sna.avoidance.baseline_sections.HeadingCommandFields` and the autopilot's
        ``bank_limit_rad``."""
        return HeadingCommandConfig(
            rebuild_rad=section.rebuild_rad,
            min_turn_radius_m=section.min_turn_radius_m,
            rejoin_ahead_m=section.rejoin_ahead_m,
            bank_limit_rad=bank_limit_rad,
        )
