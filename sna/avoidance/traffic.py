"""Intruders as the outside baselines see them: the one tracker's tracks, and straight-line
conflict geometry against a cylinder (a protected zone, a well-clear volume).

:class:`TrafficPicture` feeds perceived returns (never the truth) to the one tracker of
:mod:`sna.avoidance.detection` (:func:`~sna.avoidance.detection.associate`) and turns its tracks
into intruder states at a time: the remembered position (a moving track's extrapolated), the
fitted horizontal velocity of a track that counts as moving (zero for a static one: a tree is an
intruder that does not move), the height of its latest return and no vertical speed (the laser
gives none). Terrain returns and terrain-like (wide) tracks are no intruders: vertical avoidance
of terrain stays with the paper's strategies.

:func:`cylinder_interval` is the straight-line detector of BlueSky's state-based conflict
detection and of DAIDALUS's ``CD3D`` (Muñoz et al. 2015, section 2): with the relative position
``d`` (intruder minus ownship) and relative velocity ``v`` (intruder minus ownship), the times
when ``|d_h + v_h t| < R`` and ``|d_z + v_z t| < H`` both hold, vectorized over any leading
shape.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Generic, NamedTuple, Protocol, TypeVar

import numpy as np
from numpy.typing import NDArray

from sna.avoidance.adapted_path import Advisory, Event
from sna.avoidance.categories import AdvisoryLevel, CategoryTable, Direction
from sna.avoidance.detection import (
    Detection,
    DetectionConfig,
    ReturnKind,
    Track,
    associate,
    is_moving,
    memory_position_en_m,
    observe_free_ray,
    perceive_return,
    track_extent_m,
    track_velocity_en_mps,
)
from sna.avoidance.heading_command import HeadingCommandConfig, HeadingCommander
from sna.avoidance.strategy import BaseStrategy, Decision
from sna.dynamics.interface import AircraftState
from sna.paths.bezier import BezierPath
from sna.sensing.laser import PerceivedSample

__all__ = [
    "Intruder",
    "TrafficPicture",
    "TrafficStrategy",
    "bearing_rad",
    "cylinder_interval",
    "in_conflict",
    "relative_states",
    "resolution_detection",
    "time_to_cpa_s",
]


class Intruder(NamedTuple):
    """One tracked object at a time ``t_s`` (ENU m, m/s)."""

    track_id: int
    position_enu_m: tuple[float, float, float]
    velocity_enu_mps: tuple[float, float, float]
    last_t_s: float


class TrafficPicture:
    """The tracks of the perceived returns (explicit state; see the module docstring)."""

    def __init__(self, detection: DetectionConfig | None = None, memory_s: float = 10.0) -> None:
        self.detection = DetectionConfig() if detection is None else detection
        self.memory_s = memory_s
        self.tracks: tuple[Track, ...] = ()
        self._next_id = 0

    def on_sample(self, sample: PerceivedSample) -> Advisory | None:
        """Track one sample; the TA of a new track (its first return), else None."""
        ret = perceive_return(sample, self.detection)
        if ret is None:  # no return: where space is free, for the association
            self.tracks = observe_free_ray(self.tracks, sample, self.detection)
            return None
        if ret.kind is ReturnKind.TERRAIN:
            return None
        self.tracks, _, new = associate(self.tracks, ret, self.detection, self._next_id)
        if new:
            self._next_id += 1
            return Advisory(ret.t_s, AdvisoryLevel.TA, ret.distance_m)
        return None

    def intruders(self, t_s: float) -> list[Intruder]:
        """Every track seen within ``memory_s`` before ``t_s`` and not terrain-like, at
        ``t_s``; older tracks are forgotten."""
        cfg = self.detection
        self.tracks = tuple(tr for tr in self.tracks if t_s - tr.last_t_s <= self.memory_s)
        out: list[Intruder] = []
        for track in self.tracks:
            if track_extent_m(track) > cfg.wide_obstacle_m:
                continue
            e, n = memory_position_en_m(track, t_s, cfg)
            ve, vn = 0.0, 0.0
            if is_moving(track, cfg):
                v = track_velocity_en_mps(track, cfg)
                assert v is not None
                ve, vn = v
            up = track.last_hit_enu_m[2]
            out.append(Intruder(track.id, (e, n, up), (ve, vn, 0.0), track.last_t_s))
        return out


def relative_states(
    own_position_enu_m: tuple[float, float, float],
    own_velocity_enu_mps: tuple[float, float, float],
    intruders: list[Intruder],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(d, v)``, each ``(N, 3)``: intruder minus ownship position and velocity (ENU)."""
    if not intruders:
        return np.zeros((0, 3)), np.zeros((0, 3))
    p = np.array([i.position_enu_m for i in intruders], dtype=np.float64)
    v = np.array([i.velocity_enu_mps for i in intruders], dtype=np.float64)
    return p - np.asarray(own_position_enu_m), v - np.asarray(own_velocity_enu_mps)


def cylinder_interval(
    d: NDArray[np.float64], v: NDArray[np.float64], radius_m: float, half_height_m: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(t_in, t_out)`` (s), shape ``d.shape[:-1]``: the straight-line times of being inside
    the cylinder of ``radius_m`` and ``half_height_m`` about the ownship (``t_in > t_out``:
    never; may be negative: inside now or in the past). ``d``, ``v``: ``(..., 3)`` relative
    position and velocity (intruder minus ownship, ENU)."""
    dh, vh = d[..., :2], v[..., :2]
    a = np.sum(vh * vh, axis=-1)
    b = np.sum(dh * vh, axis=-1)
    c = np.sum(dh * dh, axis=-1) - radius_m * radius_m
    moving = a > 1e-12
    a_safe = np.where(moving, a, 1.0)
    disc = b * b - a * c
    root = np.sqrt(np.maximum(disc, 0.0))
    inside_now = c < 0.0
    h_in = np.where(moving, (-b - root) / a_safe, np.where(inside_now, -np.inf, np.inf))
    h_out = np.where(moving, (-b + root) / a_safe, np.where(inside_now, np.inf, -np.inf))
    never = moving & (disc <= 0.0)
    h_in = np.where(never, np.inf, h_in)
    h_out = np.where(never, -np.inf, h_out)
    dz, vz = d[..., 2], v[..., 2]
    climbing = np.abs(vz) > 1e-9
    vz_safe = np.where(climbing, vz, 1.0)
    t1 = (-half_height_m - dz) / vz_safe
    t2 = (half_height_m - dz) / vz_safe
    level_in = np.abs(dz) < half_height_m
    v_in = np.where(climbing, np.minimum(t1, t2), np.where(level_in, -np.inf, np.inf))
    v_out = np.where(climbing, np.maximum(t1, t2), np.where(level_in, np.inf, -np.inf))
    return np.maximum(h_in, v_in), np.minimum(h_out, v_out)


def in_conflict(
    t_in: NDArray[np.float64], t_out: NDArray[np.float64], lookahead_s: float
) -> NDArray[np.bool_]:
    """A conflict within the look-ahead: inside at some ``t`` in ``[0, lookahead_s]``."""
    return (t_in <= t_out) & (t_out > 0.0) & (t_in < lookahead_s)


def time_to_cpa_s(d: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Horizontal time of closest approach ``-d·v / |v|²`` (0 without relative motion)."""
    a = np.sum(v[..., :2] ** 2, axis=-1)
    b = np.sum(d[..., :2] * v[..., :2], axis=-1)
    return np.where(a > 1e-12, -b / np.where(a > 1e-12, a, 1.0), 0.0)


def bearing_rad(d: tuple[float, float]) -> float:
    """Compass bearing (clockwise from north) of an ENU offset."""
    return math.atan2(d[0], d[1])


def resolution_detection(
    aircraft: AircraftState,
    intruder: Intruder,
    direction: Direction,
    kappa_1pm: float,
    table: CategoryTable | None = None,
) -> Detection:
    """The detection record of a resolution started against ``intruder``: Table 2's category
    of its horizontal distance (for the house's records; the baselines do not use Table 2),
    ``tau = r / closing speed`` as the time to go (inf when not closing). Its ``t_s`` is the
    time of the track's latest return (the loop finds the truth of the record by it), at
    most ``memory_s`` before the decision; the RA advisory carries the decision's time."""
    table = CategoryTable() if table is None else table
    de = intruder.position_enu_m[0] - aircraft.east_m
    dn = intruder.position_enu_m[1] - aircraft.north_m
    r = math.hypot(de, dn)
    ve = aircraft.v_east_mps - intruder.velocity_enu_mps[0]
    vn = aircraft.v_north_mps - intruder.velocity_enu_mps[1]
    closing = (ve * de + vn * dn) / r if r > 1e-9 else math.inf
    tau = r / closing if closing > 0.0 else math.inf
    moving = intruder.velocity_enu_mps != (0.0, 0.0, 0.0)
    return Detection(
        intruder.last_t_s,
        r,
        table.classify(r),
        direction,
        kappa_1pm,
        (aircraft.east_m, aircraft.north_m, aircraft.up_m),
        intruder.position_enu_m,
        intruder.track_id,
        tau,
        moving,
    )


class TrafficParams(Protocol):
    """What the shell reads of a baseline's parameters."""

    @property
    def memory_s(self) -> float: ...

    @property
    def climb_rate_mps(self) -> float: ...


P = TypeVar("P", bound=TrafficParams)


def params_from_section(params_type: type[P], section: object) -> P:
    """A baseline's parameter dataclass from its scenario section (same field names, SI units:
    the section converts its degrees)."""
    # P is bound to a Protocol, which mypy cannot know to be a dataclass: the baselines' are
    names = [f.name for f in dataclasses.fields(params_type)]  # type: ignore[arg-type]
    return params_type(**{name: getattr(section, name) for name in names})


class TrafficStrategy(BaseStrategy, Generic[P]):
    """The shell shared by the intruder baselines (:mod:`.mvp`, :mod:`.bands`): the traffic
    picture from the perceived samples (kept ``params.memory_s``), a decision every
    ``decision_period_s`` by :meth:`decide` (a course or None, and a climb target), handed to
    the follower by a :class:`~sna.avoidance.heading_command.HeadingCommander` (``command``,
    default :class:`HeadingCommandConfig`); the climb target is followed at
    ``params.climb_rate_mps`` up and a third of it down."""

    def __init__(
        self,
        original: BezierPath,
        params: P,
        command: HeadingCommandConfig | None = None,
        *,
        decision_period_s: float = 0.25,
    ) -> None:
        self.params = params
        self.traffic = TrafficPicture(DetectionConfig(ground_ref_up_m=0.0), params.memory_s)
        self.commander = HeadingCommander(
            original, HeadingCommandConfig() if command is None else command
        )
        self.climb_rate_mps = params.climb_rate_mps
        self.decision_period_s = decision_period_s
        self.altitude_offset_m = 0.0
        self.altitude_target_m = 0.0
        self._next_decision_s = -math.inf
        self._last_t_s = math.nan
        self._events: list[Event] = []

    def on_sample(self, sample: PerceivedSample, aircraft: AircraftState) -> None:
        """Track a perceived return (a new track gives a TA; a sample without a return tells
        the tracker where space is free)."""
        advisory = self.traffic.on_sample(sample)
        if advisory is not None:
            self._events.append(advisory)

    def decide(
        self, aircraft: AircraftState, intruders: list[Intruder]
    ) -> tuple[float | None, float]:
        """``(course_rad or None, climb target m)``; may append events to ``self._events``."""
        raise NotImplementedError

    def update(self, aircraft: AircraftState) -> Decision:
        """Decide when due, hand the course to the follower, follow the climb target."""
        path = None
        t = aircraft.t_s
        if t >= self._next_decision_s:
            self._next_decision_s = t + self.decision_period_s
            course, self.altitude_target_m = self.decide(aircraft, self.traffic.intruders(t))
            path, records = self.commander.command(aircraft, course)
            self._events.extend(records)
        dt = 0.0 if math.isnan(self._last_t_s) else max(t - self._last_t_s, 0.0)
        self._last_t_s = t
        gap = self.altitude_target_m - self.altitude_offset_m
        rate = self.climb_rate_mps if gap > 0.0 else self.climb_rate_mps / 3.0
        self.altitude_offset_m += math.copysign(min(abs(gap), rate * dt), gap)
        events = tuple(self._events)
        self._events.clear()
        return Decision(path, max(self.altitude_offset_m, 0.0), events)

    def finish(self, t_s: float) -> tuple[Event, ...]:
        """Close the open heading or rejoin record."""
        events = (*self._events, *self.commander.finish(t_s))
        self._events.clear()
        return events
