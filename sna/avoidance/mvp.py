"""Strategy ``mvp``: the Modified Voltage Potential conflict resolver, as BlueSky ships it.

Sources: J. M. Hoekstra, R. C. J. Ruigrok, R. N. H. W. van Gent, "Designing for safety: the
'free flight' air traffic management concept", Reliability Engineering & System Safety 75(2),
2002 (the MVP geometry: the resolution pushes the predicted closest point of approach out to
the edge of the protected zone along the miss vector); J. M. Hoekstra, J. Ellerbroek,
"BlueSky ATC simulator project: an open data and open source approach", ICRAT 2016, and
BlueSky's documentation of its ASAS (state-based conflict detection, ``RESO MVP``, the
``RFACH`` resolution factor, look-ahead ``DTLOOK``, resumption once the pair is past CPA).
Written from those descriptions; no BlueSky code is used.

Per decision (every ``decision_period_s``), against every intruder of the
:class:`~sna.avoidance.traffic.TrafficPicture` (the one tracker's tracks, never the truth):

1. **Detection** (state based): straight-line relative motion enters the protected zone
   (radius ``pz_radius_m``, half height ``pz_half_height_m``) within ``lookahead_s``
   (:func:`~sna.avoidance.traffic.cylinder_interval`).
2. **Resolution** (:func:`mvp_velocity_change`) for each conflict, summed: with ``d`` and ``v``
   the intruder's position and velocity relative to the ownship, the miss vector at CPA
   ``m = d_h + v_h t_cpa``; the ownship's velocity changes by ``-m̂ (R/e - |m|) / t_cpa`` with
   ``R = resolution_factor x pz_radius_m`` and BlueSky's correction ``e = cos(asin(R/|d|) -
   asin(|m|/|d|))`` (outside the zone; inside, ``e = 1``): the new relative track is then
   tangent to the circle of radius ``R`` (the published case: ``tests/avoidance/test_mvp.py``
   checks the new miss distance equals ``R``). A head-on miss below 10 m is taken as 10 m
   perpendicular to the line of sight, on the side that turns the ownship right (the rules of
   the air; BlueSky also picks a fixed perpendicular). Vertically ``iV / t_solve`` away from
   the intruder (optional, climbs only: ``Decision.altitude_offset_m`` is never negative).
3. **Command**: the course of the ownship's velocity plus the summed change (heading-only
   resolution: BlueSky's ``RMETHH HDG``; the autopilot holds the airspeed), flown through
   :class:`~sna.avoidance.heading_command.HeadingCommander`.
4. **Resumption**: a pair stays resolved until it is past CPA (``d·v > 0``) and horizontally
   outside ``R`` (or its track is forgotten); the last course is held meanwhile; then the
   aircraft rejoins the planned path.

Advisories: a TA on a new track, an RA (with a detection record) when a pair enters
resolution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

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
    time_to_cpa_s,
)
from sna.dynamics.interface import AircraftState
from sna.errors import InputError
from sna.paths.bezier import BezierPath

if TYPE_CHECKING:
    from sna.sim.build import BuildContext

__all__ = ["MvpParams", "MvpStrategy", "build_mvp", "mvp_velocity_change"]

HEAD_ON_MISS_M = 10.0
"""Below this miss distance the miss vector is taken perpendicular to the line of sight."""


@dataclass(frozen=True, slots=True)
class MvpParams:
    """MVP's parameters (SI units; the ``[mvp]`` section's meaning)."""

    pz_radius_m: float = 30.0
    pz_half_height_m: float = 15.0
    lookahead_s: float = 20.0
    resolution_factor: float = 1.05
    vertical: bool = False
    max_altitude_offset_m: float = 60.0
    climb_rate_mps: float = 3.0
    memory_s: float = 10.0

    def __post_init__(self) -> None:
        for name in ("pz_radius_m", "pz_half_height_m", "lookahead_s", "climb_rate_mps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f"{name}: must be finite and > 0, got {value!r}")
        if not self.resolution_factor >= 1.0:
            raise InputError(f"resolution_factor: must be >= 1, got {self.resolution_factor!r}")


def mvp_velocity_change(
    d: NDArray[np.float64],
    v: NDArray[np.float64],
    radius_m: float,
    half_height_m: float,
    t_cpa_s: float,
    t_los_s: float,
    lookahead_s: float,
) -> NDArray[np.float64]:
    """The ownship's velocity change (ENU m/s, shape (3,)) that resolves one conflict by MVP
    (module docstring, step 2). ``d``, ``v``: intruder minus ownship position and velocity
    (ENU, (3,)); ``radius_m``: the zone resolved to (the factor applied); ``t_cpa_s``,
    ``t_los_s``: time to CPA and to loss of separation."""
    dist = math.hypot(d[0], d[1])
    t_cpa = max(abs(t_cpa_s), 1e-3)
    miss = d[:2] + v[:2] * t_cpa_s
    miss_m = math.hypot(miss[0], miss[1])
    intrusion = radius_m - miss_m
    if miss_m <= HEAD_ON_MISS_M:
        miss_m = HEAD_ON_MISS_M
        # the ownship moves by -miss: the miss on the left of the line of sight turns it right
        miss = np.array((-d[1], d[0])) / max(dist, 1e-9) * miss_m
    if radius_m < dist and miss_m < dist:
        erratum = math.cos(math.asin(radius_m / dist) - math.asin(miss_m / dist))
        dv_h = (radius_m / erratum - miss_m) * miss / (t_cpa * miss_m)
    else:
        dv_h = intrusion * miss / (t_cpa * miss_m)
    vz, dz = float(v[2]), float(d[2])
    if abs(vz) > 0.0:
        i_v, t_solve = half_height_m, abs(dz / vz)
    else:
        i_v, t_solve = half_height_m - abs(dz), t_los_s
    if t_solve > lookahead_s:
        i_v, t_solve = half_height_m, t_los_s
    t_solve = max(t_solve, 1e-3)
    # away from the intruder vertically: against the closing vertical motion, else away
    away = -math.copysign(1.0, vz) if abs(vz) > 0.0 else (1.0 if dz <= 0.0 else -1.0)
    return np.array((-dv_h[0], -dv_h[1], away * max(i_v, 0.0) / t_solve))


class MvpStrategy(TrafficStrategy[MvpParams]):
    """Strategy ``mvp`` (see the module docstring)."""

    def __init__(
        self,
        original: BezierPath,
        params: MvpParams | None = None,
        command: HeadingCommandConfig | None = None,
    ) -> None:
        super().__init__(original, MvpParams() if params is None else params, command)
        self.active: set[int] = set()
        """Track ids of the pairs in resolution (until past CPA and outside the zone)."""
        self.held_course_rad: float | None = None
        self.resolutions = 0

    def decide(
        self, aircraft: AircraftState, intruders: list[Intruder]
    ) -> tuple[float | None, float]:
        """MVP's course (None when nothing is in resolution) and climb target."""
        p = self.params
        radius = p.pz_radius_m * p.resolution_factor
        # the ownship's intended velocity: its ground speed along the course it is meant to
        # fly (BlueSky's current velocity, without the scan weave's wiggle)
        speed = math.hypot(aircraft.v_east_mps, aircraft.v_north_mps)
        course = self.commander.reference_course_rad(aircraft)
        own_v = (speed * math.sin(course), speed * math.cos(course), aircraft.v_up_mps)
        d, v = relative_states((aircraft.east_m, aircraft.north_m, aircraft.up_m), own_v, intruders)
        t_in, t_out = cylinder_interval(d, v, p.pz_radius_m, p.pz_half_height_m)
        conflict = in_conflict(t_in, t_out, p.lookahead_s)
        t_cpa = time_to_cpa_s(d, v)
        dv = np.zeros(3)
        for k in np.flatnonzero(conflict):
            dv += mvp_velocity_change(
                d[k], v[k], radius, p.pz_half_height_m, t_cpa[k], t_in[k], p.lookahead_s
            )
            if intruders[k].track_id not in self.active:
                self._start(aircraft, intruders[k], own_v, dv)
        self._resume(intruders, d, v, radius, conflict)
        if conflict.any():
            new_v = np.asarray(own_v) + dv
            if math.hypot(new_v[0], new_v[1]) > 1e-6:
                self.held_course_rad = math.atan2(new_v[0], new_v[1])
            climb = self.altitude_target_m  # MVP's vertical speed, integrated per decision
            if p.vertical and dv[2] > 0.0:
                climb = min(p.max_altitude_offset_m, climb + dv[2] * self.decision_period_s)
            return self.held_course_rad, climb
        if self.active:
            return self.held_course_rad, self.altitude_target_m
        self.held_course_rad = None
        return None, 0.0

    def _start(
        self,
        aircraft: AircraftState,
        intruder: Intruder,
        own_v: tuple[float, float, float],
        dv: NDArray[np.float64],
    ) -> None:
        """A pair enters resolution: RA and a detection record."""
        self.active.add(intruder.track_id)
        self.resolutions += 1
        before = math.atan2(own_v[0], own_v[1])
        course = math.atan2(own_v[0] + dv[0], own_v[1] + dv[1])
        side = Direction.RIGHT if wrap(course - before) >= 0.0 else Direction.LEFT
        cp = self.commander.planned(aircraft)
        detection = resolution_detection(aircraft, intruder, side, cp.curvature_1pm)
        self._events.append(Advisory(aircraft.t_s, AdvisoryLevel.RA, detection.range_m))
        self._events.append(detection)

    def _resume(
        self,
        intruders: list[Intruder],
        d: NDArray[np.float64],
        v: NDArray[np.float64],
        radius_m: float,
        conflict: NDArray[np.bool_],
    ) -> None:
        """Drop the pairs past CPA and outside the zone (and those whose track is gone)."""
        index = {intruder.track_id: k for k, intruder in enumerate(intruders)}
        for track_id in sorted(self.active):
            k = index.get(track_id)
            if k is None:
                self.active.discard(track_id)
                continue
            past_cpa = float(np.dot(d[k, :2], v[k, :2])) > 0.0
            outside = math.hypot(d[k, 0], d[k, 1]) > radius_m
            if past_cpa and outside and not conflict[k]:
                self.active.discard(track_id)


def mvp_params(section: object) -> MvpParams:
    """:class:`MvpParams` from the scenario's ``[mvp]`` section."""
    return params_from_section(MvpParams, section)


def build_mvp(context: BuildContext) -> MvpStrategy:
    """The registry's factory of strategy ``mvp`` (the scenario's ``[mvp]`` section)."""
    section = context.scenario.mvp
    command = HeadingCommander.from_section(section, context.scenario.autopilot.bank_limit_rad)
    return MvpStrategy(context.path, mvp_params(section), command)
