"""Strategy ``bands``: heading (and altitude) bands in the style of DAIDALUS.

Source: C. Muñoz, A. Narkawicz, G. Hagen, J. Upchurch, A. Dutle, M. Consiglio, J. Chamberlain,
"DAIDALUS: Detect and Avoid Alerting Logic for Unmanned Systems", 34th DASC, 2015 (and NASA's
DAIDALUS reference manual, nasa/daidalus docs): a band is a range of ownship manoeuvres (track,
vertical speed, altitude) that leads to a loss of well clear with some aircraft within the
look-ahead time; the guidance is the conflict-free value nearest to the current (here: the
planned) one in a preferred direction; when every value is in conflict, recovery bands.
Written from that description; no DAIDALUS code is used.

What this module computes (instantaneous manoeuvres: DAIDALUS's bands with zero turn rate and
zero vertical acceleration; straight-line projections, the ``CD3D`` cylinder):

- :func:`heading_bands`: for every candidate course ``preferred + k step`` (``|k step| <=
  max_turn``), the ownship flying it at its ground speed, whether any track's relative motion
  enters the well-clear cylinder (``dthr_m``, ``zthr_m``) within ``lookahead_s``
  (:func:`~sna.avoidance.traffic.cylinder_interval`), and the earliest entry time.
- :func:`choose_heading`: the preferred course if it is free; else the free course nearest to
  it, on the side chosen before unless the other side is ``hysteresis_rad`` nearer; with no free
  course, recovery: the course of the latest entry (nearest the preferred on ties).
- :func:`altitude_bands`: the same test for the ownship moved up by each altitude offset (on the
  preferred course); the lowest free one is climbed to (``vertical``: only when no course is
  free; climbs only, as ``Decision.altitude_offset_m`` is never negative).

The strategy (:class:`BandsStrategy`): the preferred course is the planned path's course at the
aircraft's closest point; while it is in conflict the chosen course is flown (through
:class:`~sna.avoidance.heading_command.HeadingCommander`); once it has been free for
``persistence_s`` the aircraft rejoins the planned path. A TA on each new track; an RA with a
detection record at the start of each conflict episode (the track of the earliest entry).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from sna.avoidance.adapted_path import Advisory
from sna.avoidance.categories import AdvisoryLevel, Direction
from sna.avoidance.heading_command import HeadingCommandConfig, HeadingCommander, wrap
from sna.avoidance.traffic import (
    Intruder,
    TrafficStrategy,
    cylinder_interval,
    in_conflict,
    params_from_section,
    relative_states,
    resolution_detection,
)
from sna.dynamics.interface import AircraftState
from sna.errors import InputError
from sna.paths.bezier import BezierPath

if TYPE_CHECKING:
    from sna.sim.build import BuildContext

__all__ = [
    "Bands",
    "BandsParams",
    "BandsStrategy",
    "altitude_bands",
    "build_bands",
    "choose_heading",
    "heading_bands",
]


@dataclass(frozen=True, slots=True)
class BandsParams:
    """The bands' parameters (SI units, radians; the ``[bands]`` section's meaning)."""

    dthr_m: float = 50.0
    zthr_m: float = 15.0
    lookahead_s: float = 25.0
    step_rad: float = math.radians(1.0)
    max_turn_rad: float = math.radians(90.0)
    hysteresis_rad: float = math.radians(10.0)
    persistence_s: float = 3.0
    vertical: bool = False
    max_altitude_offset_m: float = 60.0
    altitude_step_m: float = 5.0
    climb_rate_mps: float = 3.0
    memory_s: float = 10.0

    def __post_init__(self) -> None:
        for name in ("dthr_m", "zthr_m", "lookahead_s", "step_rad", "max_turn_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f"{name}: must be finite and > 0, got {value!r}")


class Bands(NamedTuple):
    """Heading bands about a preferred course: ``offsets_rad`` (ascending, > 0 right),
    ``conflict`` per offset, ``entry_s`` the earliest well-clear entry per offset (inf: none),
    ``first`` the index of the intruder entering first per offset (-1: none)."""

    offsets_rad: NDArray[np.float64]
    conflict: NDArray[np.bool_]
    entry_s: NDArray[np.float64]
    first: NDArray[np.intp]


def _conflicts(
    d: NDArray[np.float64], v: NDArray[np.float64], params: BandsParams
) -> tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.intp]]:
    """Over the last axis of intruders: any conflict, earliest entry, its intruder."""
    t_in, t_out = cylinder_interval(d, v, params.dthr_m, params.zthr_m)
    conflict = in_conflict(t_in, t_out, params.lookahead_s)
    entry = np.where(conflict, np.maximum(t_in, 0.0), np.inf)
    if entry.shape[-1] == 0:
        shape = entry.shape[:-1]
        return np.zeros(shape, bool), np.full(shape, np.inf), np.full(shape, -1, np.intp)
    first = np.argmin(entry, axis=-1)
    earliest = np.take_along_axis(entry, first[..., None], axis=-1)[..., 0]
    any_conflict = np.asarray(conflict.any(axis=-1), dtype=bool)
    earliest = np.asarray(earliest, dtype=np.float64)
    return any_conflict, earliest, np.where(np.isfinite(earliest), first, -1).astype(np.intp)


def heading_bands(
    d: NDArray[np.float64],
    intruder_v: NDArray[np.float64],
    speed_mps: float,
    vz_mps: float,
    preferred_rad: float,
    params: BandsParams,
) -> Bands:
    """The heading bands (module docstring). ``d``: ``(N, 3)`` intruder minus ownship
    position; ``intruder_v``: ``(N, 3)`` intruder velocities (ENU); the ownship flies each
    candidate course at ``speed_mps`` with vertical speed ``vz_mps``."""
    n = round(params.max_turn_rad / params.step_rad)
    offsets = np.arange(-n, n + 1, dtype=np.float64) * params.step_rad
    courses = preferred_rad + offsets
    own = np.stack(
        (speed_mps * np.sin(courses), speed_mps * np.cos(courses), np.full_like(courses, vz_mps)),
        axis=-1,
    )
    rel_v = intruder_v[None, :, :] - own[:, None, :]
    rel_d = np.broadcast_to(d[None, :, :], rel_v.shape)
    conflict, entry, first = _conflicts(rel_d, rel_v, params)
    return Bands(offsets, conflict, entry, first)


def choose_heading(
    bands: Bands, previous_side: Direction | None, hysteresis_rad: float
) -> tuple[float, Direction | None, bool]:
    """``(offset_rad, side, free)``: the offset from the preferred course to fly (module
    docstring); ``free`` is False for a recovery course (no offset is free)."""
    offsets, conflict = bands.offsets_rad, bands.conflict
    zero = int(np.argmin(np.abs(offsets)))
    if not conflict[zero]:
        return 0.0, None, True
    free = ~conflict
    right = np.flatnonzero(free & (offsets > 0.0))
    left = np.flatnonzero(free & (offsets < 0.0))
    best_right = offsets[right[0]] if right.size else math.inf
    best_left = -offsets[left[-1]] if left.size else math.inf
    if math.isinf(best_right) and math.isinf(best_left):
        entry = np.where(np.isfinite(bands.entry_s), bands.entry_s, 1e9)
        latest = np.flatnonzero(entry >= entry.max() - 1e-9)
        k = latest[np.argmin(np.abs(offsets[latest]))]
        return float(offsets[k]), None, False
    side = Direction.RIGHT if best_right <= best_left else Direction.LEFT
    if previous_side is Direction.RIGHT and best_right <= best_left + hysteresis_rad:
        side = Direction.RIGHT
    elif previous_side is Direction.LEFT and best_left <= best_right + hysteresis_rad:
        side = Direction.LEFT
    return (best_right if side is Direction.RIGHT else -best_left), side, True


def altitude_bands(
    d: NDArray[np.float64],
    rel_v: NDArray[np.float64],
    offsets_m: NDArray[np.float64],
    params: BandsParams,
) -> NDArray[np.bool_]:
    """Conflict per altitude offset (the ownship moved up by it, same velocity). ``d``,
    ``rel_v``: ``(N, 3)`` relative position and velocity (intruder minus ownship)."""
    shifted = (
        d[None, :, :]
        - np.stack((np.zeros_like(offsets_m), np.zeros_like(offsets_m), offsets_m), axis=-1)[
            :, None, :
        ]
    )
    conflict, _, _ = _conflicts(shifted, np.broadcast_to(rel_v[None], shifted.shape), params)
    return conflict


class BandsStrategy(TrafficStrategy[BandsParams]):
    """Strategy ``bands`` (see the module docstring)."""

    def __init__(
        self,
        original: BezierPath,
        params: BandsParams | None = None,
        command: HeadingCommandConfig | None = None,
    ) -> None:
        super().__init__(original, BandsParams() if params is None else params, command)
        self.side: Direction | None = None
        self.course_rad: float | None = None
        self.clear_since_s = math.nan
        self.episodes = 0

    def decide(
        self, aircraft: AircraftState, intruders: list[Intruder]
    ) -> tuple[float | None, float]:
        """The bands' course (None when the preferred course is free long enough) and climb."""
        p = self.params
        cp = self.commander.planned(aircraft)
        preferred = math.atan2(cp.tangent_east, cp.tangent_north)
        own_p = (aircraft.east_m, aircraft.north_m, aircraft.up_m)
        d, _ = relative_states(own_p, (0.0, 0.0, 0.0), intruders)
        intruder_v = np.array([i.velocity_enu_mps for i in intruders]).reshape(-1, 3)
        speed = math.hypot(aircraft.v_east_mps, aircraft.v_north_mps)
        bands = heading_bands(d, intruder_v, speed, aircraft.v_up_mps, preferred, p)
        offset, side, free = choose_heading(bands, self.side, p.hysteresis_rad)
        if offset == 0.0 and free:
            return self._clear(aircraft.t_s)
        if self.course_rad is None:
            k = int(bands.first[int(np.argmin(np.abs(bands.offsets_rad)))])
            self._episode(aircraft, intruders[k], side or Direction.RIGHT, cp.curvature_1pm)
        self.side, self.clear_since_s = side or self.side, math.nan
        self.course_rad = wrap(preferred + offset)
        climb = self.altitude_target_m
        if p.vertical and not free:
            climb = self._altitude(aircraft, d, intruder_v, preferred)
        return self.course_rad, climb

    def _clear(self, t_s: float) -> tuple[float | None, float]:
        """The preferred course is free: hold the resolution ``persistence_s``, then rejoin."""
        if self.course_rad is None:
            return None, 0.0
        if math.isnan(self.clear_since_s):
            self.clear_since_s = t_s
        if t_s - self.clear_since_s < self.params.persistence_s:
            return self.course_rad, self.altitude_target_m
        self.course_rad, self.side = None, None
        return None, 0.0

    def _altitude(
        self,
        aircraft: AircraftState,
        d: NDArray[np.float64],
        intruder_v: NDArray[np.float64],
        preferred_rad: float,
    ) -> float:
        """The lowest free altitude band on the preferred course (the top when none is)."""
        p = self.params
        speed = math.hypot(aircraft.v_east_mps, aircraft.v_north_mps)
        own = (speed * math.sin(preferred_rad), speed * math.cos(preferred_rad), 0.0)
        offsets = np.arange(0.0, p.max_altitude_offset_m + 1e-9, p.altitude_step_m)
        up = offsets - self.altitude_offset_m
        conflict = altitude_bands(d, intruder_v - np.asarray(own), up, p)
        free = np.flatnonzero(~conflict)
        return float(offsets[free[0]]) if free.size else p.max_altitude_offset_m

    def _episode(
        self, aircraft: AircraftState, intruder: Intruder, side: Direction, kappa: float
    ) -> None:
        """A conflict episode starts: RA and a detection record."""
        self.episodes += 1
        detection = resolution_detection(aircraft, intruder, side, kappa)
        self._events.append(Advisory(aircraft.t_s, AdvisoryLevel.RA, detection.range_m))
        self._events.append(detection)


def bands_params(section: object) -> BandsParams:
    """:class:`BandsParams` from the scenario's ``[bands]`` section (degrees converted)."""
    return params_from_section(BandsParams, section)


def build_bands(context: BuildContext) -> BandsStrategy:
    """The registry's factory of strategy ``bands`` (the scenario's ``[bands]`` section)."""
    section = context.scenario.bands
    return BandsStrategy(
        context.path,
        bands_params(section),
        HeadingCommander.from_section(section, context.scenario.autopilot.bank_limit_rad),
    )
