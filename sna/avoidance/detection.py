"""From perceived laser returns to obstacle-ahead detections and tracked objects (section IV.A).

Only :class:`~sna.sensing.laser.PerceivedSample` goes in: time, beam origin and unit direction
(ENU) and the measured range. No obstacle id, no world geometry.

One return (:func:`perceive_return`):

- hit point ``origin + range * direction`` (ENU m);
- the distance ``D`` of Table 2 is the HORIZONTAL distance from the beam origin to the hit point,
  ``range * hypot(d_e, d_n)`` (the beam lies along the aircraft's longitudinal axis, so the hit is
  ahead by construction);
- the beam's depression angle ``asin(-d_u)`` (> 0 when the beam points down).

Terrain rule (stated): a return is a TERRAIN return, fed to vertical avoidance and never to a
lateral drift, when

1. its hit point is at most ``terrain_height_m`` above the mission's ground reference
   ``ground_ref_up_m`` (the ground and low terrain), or
2. the beam points down by at least ``terrain_depression_rad`` (whatever a clearly
   down-pointing beam hits lies below the aircraft: GPWS's "terrain ahead"; level flight pitches
   the P 200's nose up a few degrees, so this takes a dive or a pitched-down attitude), or
3. it belongs to a track wider than ``wide_obstacle_m`` across (the bounding box of its hit points):
   a ridge or a wall keeps returning as the beam moves sideways, a tree or a pole does not.

Everything else is an OBSTACLE return. Terrain returns are never discarded.

Tracks (:func:`associate`): ONE tracker for every source of position measurements. A
measurement is anything with ``t_s``, ``hit_enu_m`` (where the object was seen, ENU m) and
``origin_enu_m`` (where it was seen from): a laser return today (:class:`ObstacleReturn`); more
beams, or an ADS-B report (its position as ``hit_enu_m``, the own position as origin), feed the
same :func:`associate` later. A measurement joins the track whose predicted position is nearest
within the gate:

- horizontal distance to the track's remembered position (a mover's extrapolated with its
  velocity) within ``association_gate_m``, plus ``velocity_slack_mps`` per second since the
  last return for a mover. A track of unknown motion gets no more: growing its gate towards
  the aircraft (for a mover that a scan weave ranges in bursts a few seconds apart) merged
  neighbouring trees of a forest into spurious movers; such a mover gives one track per burst,
  each decided as static when lost (:mod:`sna.avoidance.adapted_path`).
- free space: a point of a static track (its latest hit, its mean) does not take a return that
  beams seen since the track's latest return separate from it (they crossed between the two
  without a return there: every obstacle is convex, so the two are two objects; see
  :mod:`sna.avoidance.free_space`). Beams without a return reach the tracker through
  :func:`observe_free_ray`, the beams of other returns inside :func:`associate`. Two
  neighbouring trees whose gap the scan weave sweeps through are two tracks, however near;
  at least ``free_space_rays`` beams spread over ``free_space_gap_m`` are needed, so a run of
  dropouts inside one object splits it only with probability ``p ** free_space_rays``.

Motion (:func:`is_moving`): the object's horizontal velocity is the least-squares slope of its
hit points (world frame: the aircraft's own motion is removed by construction, the hit point is
``origin + range * direction``) over the last ``motion_window_s``. With one beam only the
component along the line of sight (the range rate) is observable while the beam stays on the
object; the across component shows only when the object is ranged from different directions. A
track counts as moving when its fit spans at least ``motion_min_span_s`` (two returns 1 s apart
at least) and the fitted speed along the line of sight exceeds :func:`motion_threshold_mps`:
``moving_speed_mps`` plus ``motion_sigmas`` standard errors of the slope (the ±1 m range noise,
uniform, over the fit's time spread) plus what the footprint sliding over a static surface can
fake (at most the spread of the hits across the line of sight, at most ``surface_depth_m``, over
the fit's span). The time to go is ``tau = -r / r_dot`` (:func:`time_to_go_s`): ``r`` the
horizontal distance to the hit, ``r_dot`` the rate the distance changes, from the relative
velocity (the object's only when it counts as moving) along the line of sight; the truth side
(:func:`sna.world.separation.time_to_go_s`) uses the same definition on the true geometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import NamedTuple, Protocol

from sna.avoidance.categories import Category, Direction
from sna.avoidance.free_space import FreeRay, crossing, free_length_m, passes_near
from sna.errors import InputError
from sna.sensing.laser import PerceivedSample

__all__ = [
    "Detection",
    "DetectionConfig",
    "Measurement",
    "ObstacleReturn",
    "ReturnKind",
    "Track",
    "associate",
    "closing_speed_mps",
    "gate_distance_m",
    "is_moving",
    "memory_position_en_m",
    "motion_known",
    "motion_threshold_mps",
    "observe_free_ray",
    "perceive_return",
    "radial_velocity_mps",
    "time_to_go_s",
    "track_extent_m",
    "track_velocity_en_mps",
]

Vec3 = tuple[float, float, float]


class ReturnKind(StrEnum):
    """What a return is taken for."""

    OBSTACLE = "obstacle"
    TERRAIN = "terrain"


@dataclass(frozen=True, slots=True)
class DetectionConfig:
    """How returns are classified and tracked (SI units, radians). See the module docstring."""

    ground_ref_up_m: float = 0.0
    """The mission's ground reference height (ENU up, m)."""
    terrain_height_m: float = 10.0
    """Hit points at most this far above the ground reference are terrain returns."""
    terrain_depression_rad: float = math.radians(5.0)
    """A beam pointing down by at least this angle gives a terrain return."""
    association_gate_m: float = 12.0
    """A return joins a track when its hit point is this close (horizontally) to the track."""
    velocity_slack_mps: float = 3.0
    """A moving track's gate grows by this per second since its last return (velocity error)."""
    motion_window_s: float = 5.0
    """Velocity fit over the hits of the last this many seconds."""
    motion_min_span_s: float = 0.9
    """A velocity fit needs hits spanning at least this long (the motion is unknown before)."""
    moving_speed_mps: float = 2.0
    """Least radial speed of a moving obstacle (plus the allowances below)."""
    motion_sigmas: float = 3.0
    """Standard errors of the fitted slope a moving track must exceed."""
    range_noise_m: float = 1.0
    """Bound of the range noise (Table 1: ±1 m)."""
    surface_depth_m: float = 5.0
    """How far (radially) a hit point may slide over a static object's surface as the beam
    moves (a tree's radius)."""
    wide_obstacle_m: float = 30.0
    """A track whose hit points spread wider than this is terrain-like (rule 3); inf disables."""
    memory_extrapolation_s: float = 10.0
    """A moving track's remembered position is extrapolated this long at most after its last
    return; beyond that its position is unknown and it no longer holds a manoeuvre."""
    max_hits_per_track: int = 256
    """Hits kept per track for the velocity fit (the bounding box keeps all of them)."""
    free_space_margin_m: float = 0.5
    """A beam separates two hits when it passes between them at least this far from each
    (:func:`sna.avoidance.free_space.separates`)."""
    free_space_height_m: float = 1.0
    """... and at most this far above or below the segment between them where it crosses."""
    free_space_rays: int = 3
    """Beams that must separate a return from a track's point before that point no longer
    takes it: a dropout or two in a row inside one object prove nothing (with dropouts of
    probability ``p``, a run of this many has ``p ** free_space_rays``)."""
    free_space_gap_m: float = 1.5
    """... and they must cross the segment between them spread over at least this much of it
    (a gap narrower than this plus the margins is no way through for the aircraft anyway)."""
    max_free_rays_per_track: int = 64
    """Free beams kept per track since its latest return (the most recent ones)."""

    def __post_init__(self) -> None:
        for name in ("ground_ref_up_m", "terrain_height_m", "terrain_depression_rad"):
            if not math.isfinite(getattr(self, name)):
                raise InputError(f"{name}: must be finite, got {getattr(self, name)!r}")
        for name in (
            "association_gate_m",
            "velocity_slack_mps",
            "motion_window_s",
            "motion_sigmas",
            "motion_min_span_s",
            "moving_speed_mps",
            "wide_obstacle_m",
            "memory_extrapolation_s",
        ):
            value = getattr(self, name)
            if math.isnan(value) or value <= 0.0:
                raise InputError(f"{name}: must be > 0, got {value!r}")
        for name in ("range_noise_m", "surface_depth_m", "free_space_margin_m", "free_space_gap_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(f"{name}: must be finite and >= 0, got {value!r}")
        if self.max_hits_per_track < 2:
            raise InputError(f"max_hits_per_track: must be >= 2, got {self.max_hits_per_track}")
        if not (math.isfinite(self.free_space_height_m) and self.free_space_height_m >= 0.0):
            raise InputError(
                f"free_space_height_m: must be finite and >= 0, got {self.free_space_height_m!r}"
            )
        if self.free_space_rays < 1:
            raise InputError(f"free_space_rays: must be >= 1, got {self.free_space_rays}")
        if self.max_free_rays_per_track < self.free_space_rays:
            raise InputError(
                f"max_free_rays_per_track: must be >= free_space_rays ({self.free_space_rays}),"
                f" got {self.max_free_rays_per_track}"
            )


class ObstacleReturn(NamedTuple):
    """One perceived return, classified (ENU metres, radians)."""

    t_s: float
    origin_enu_m: Vec3
    direction_enu: Vec3
    range_m: float
    hit_enu_m: Vec3
    distance_m: float
    """Horizontal distance origin → hit point: the ``D`` of Table 2."""
    depression_rad: float
    """Beam angle below the horizon (> 0 pointing down)."""
    kind: ReturnKind
    address: int | None = None
    """A cooperative report's transponder address (None for a range return)."""
    velocity_en_mps: tuple[float, float] | None = None
    """A cooperative report's horizontal velocity (east, north; m/s)."""


def perceive_return(sample: PerceivedSample, config: DetectionConfig) -> ObstacleReturn | None:
    """Classify one perceived sample (rules 1 and 2 of the module docstring); ``None`` when the
    sample has no return. Rule 3 needs the track: see :func:`associate`."""
    r = sample.range_m
    if r is None:
        return None
    r = float(r)
    address = getattr(sample, "address", None)
    ox, oy, oz = (float(c) for c in sample.origin_enu_m)
    dx, dy, dz = (float(c) for c in sample.direction_enu)
    hit = (ox + r * dx, oy + r * dy, oz + r * dz)
    distance = r * math.hypot(dx, dy)
    depression = math.asin(max(-1.0, min(1.0, -dz)))
    terrain = (
        hit[2] <= config.ground_ref_up_m + config.terrain_height_m
        or depression >= config.terrain_depression_rad
    )
    kind = ReturnKind.TERRAIN if terrain and address is None else ReturnKind.OBSTACLE
    velocity = None
    if address is not None:  # a transponder's report: an aircraft, never terrain
        ve, vn, _ = getattr(sample, "velocity_enu_mps")  # noqa: B009 (an AdsbReport)
        velocity = (float(ve), float(vn))
    return ObstacleReturn(
        float(sample.t_s),
        (ox, oy, oz),
        (dx, dy, dz),
        r,
        hit,
        distance,
        depression,
        kind,
        address,
        velocity,
    )


@dataclass(frozen=True, slots=True)
class Track:
    """The memory of one sensed object: its recent hit points and the box around all of them.

    ``hits`` holds ``(t_s, east_m, north_m, up_m, origin_east_m, origin_north_m)`` tuples (the
    hit point and the beam origin it was seen from), oldest first, at most
    ``max_hits_per_track``; the box ``(min_e, min_n, max_e, max_n)`` (ENU m) covers every hit
    (a cooperative track's: its latest hit only; its reports are of one small aircraft).
    """

    id: int
    hits: tuple[tuple[float, float, float, float, float, float], ...]
    box_en_m: tuple[float, float, float, float]
    n_returns: int
    first_t_s: float
    address: int | None = None
    """The transponder address of a cooperative track (set by its first ADS-B report)."""
    reported_velocity_en_mps: tuple[float, float] | None = None
    """The latest reported velocity of a cooperative track (east, north; m/s)."""
    free_rays: tuple[FreeRay, ...] = ()
    """Beams that passed near a static track since its latest return without returning from
    it (:func:`observe_free_ray`; at most ``max_free_rays_per_track``, the most recent)."""
    _recent: tuple[DetectionConfig, _Recent] | None = field(
        default=None, init=False, repr=False, compare=False
    )
    """Cache of :func:`_recent_stats` (a pure function of ``hits`` and the config)."""

    @property
    def last_t_s(self) -> float:
        """Time of the latest return."""
        return self.hits[-1][0]

    @property
    def last_hit_enu_m(self) -> Vec3:
        """The latest hit point."""
        _, e, n, u, _, _ = self.hits[-1]
        return (e, n, u)


def track_extent_m(track: Track) -> float:
    """Diagonal of the bounding box of all the track's hit points (m)."""
    e0, n0, e1, n1 = track.box_en_m
    return math.hypot(e1 - e0, n1 - n0)


class _Recent(NamedTuple):
    """What the hits of a track's last ``motion_window_s`` say."""

    velocity_en_mps: tuple[float, float] | None
    mean_en_m: tuple[float, float]
    t_first_s: float
    time_spread_s2: float
    """Sum of squared deviations of the hit times from their mean (s²): the slope's leverage."""
    across_spread_m: float
    """Spread of the hits across the latest line of sight (m)."""


def _recent_stats(track: Track, config: DetectionConfig) -> _Recent:
    """The least-squares velocity, the mean position, the first time and the spreads of the
    recent hits, computed once per track (tracks are immutable; every return makes a new one)
    and config: a manager asks for them for every track on every return."""
    cached = track._recent
    if cached is not None and cached[0] is config:
        return cached[1]
    t_last, le, ln, _, loe, lon = track.hits[-1]
    recent = [h for h in track.hits if h[0] >= t_last - config.motion_window_s]
    n = len(recent)
    e_mean = sum(h[1] for h in recent) / n
    n_mean = sum(h[2] for h in recent) / n
    t_mean = sum(h[0] for h in recent) / n
    stt = sum((h[0] - t_mean) ** 2 for h in recent)
    velocity = None
    if n >= 2 and recent[-1][0] - recent[0][0] >= config.motion_min_span_s - 1e-6:
        ve = sum((h[0] - t_mean) * (h[1] - e_mean) for h in recent) / stt
        vn = sum((h[0] - t_mean) * (h[2] - n_mean) for h in recent) / stt
        velocity = (ve, vn)
    d = math.hypot(le - loe, ln - lon)
    across = 0.0
    if d > 1e-9:
        ae, an = -(ln - lon) / d, (le - loe) / d
        offsets = [h[1] * ae + h[2] * an for h in recent]
        across = max(offsets) - min(offsets)
    stats = _Recent(velocity, (e_mean, n_mean), recent[0][0], stt, across)
    object.__setattr__(track, "_recent", (config, stats))
    return stats


def track_velocity_en_mps(track: Track, config: DetectionConfig) -> tuple[float, float] | None:
    """Least-squares horizontal velocity (east, north; m/s) of the hit points of the last
    ``motion_window_s``; ``None`` when fewer than two hits or they span less than
    ``motion_min_span_s``. A cooperative track's velocity is the reported one."""
    if track.reported_velocity_en_mps is not None:
        return track.reported_velocity_en_mps
    return _recent_stats(track, config).velocity_en_mps


def motion_known(track: Track, config: DetectionConfig) -> bool:
    """True once the track's returns span ``motion_min_span_s`` (from its first return): moving
    or static is then decided (:func:`is_moving`: a track whose recent hits give no fit is
    static); before, the object may be either. A cooperative track reports its motion."""
    if track.reported_velocity_en_mps is not None:
        return True
    return track.last_t_s - track.first_t_s >= config.motion_min_span_s - 1e-6


def radial_velocity_mps(track: Track, config: DetectionConfig) -> float | None:
    """The fitted hit-point velocity along the latest line of sight (beam origin → hit,
    horizontal; m/s, > 0 moving away); ``None`` without a fit."""
    v = track_velocity_en_mps(track, config)
    if v is None:
        return None
    _, e, n, _, oe, on = track.hits[-1]
    d = math.hypot(e - oe, n - on)
    if d < 1e-9:
        return None
    return (v[0] * (e - oe) + v[1] * (n - on)) / d


def is_moving(track: Track, config: DetectionConfig) -> bool:
    """True when the hit point moves along the line of sight faster than
    :func:`motion_threshold_mps`.

    Only the radial component counts: a beam sweeping over a wide static surface (a ridge, a
    wall) during a turn moves the hit point ACROSS the line of sight at ``D`` times the turn
    rate, which says nothing about the object's motion; the range rate, which decides the time
    to go, is the radial component. A wide (terrain-like) track never counts as moving. A
    cooperative track moves when its reported speed is at least ``moving_speed_mps``.
    """
    reported = track.reported_velocity_en_mps
    if reported is not None:
        return math.hypot(*reported) >= config.moving_speed_mps
    if track_extent_m(track) > config.wide_obstacle_m:
        return False
    radial = radial_velocity_mps(track, config)
    if radial is None:
        return False
    stats = _recent_stats(track, config)
    span = track.hits[-1][0] - stats.t_first_s
    return abs(radial) >= motion_threshold_mps(
        span, config, stats.time_spread_s2, stats.across_spread_m
    )


def motion_threshold_mps(
    span_s: float,
    config: DetectionConfig,
    time_spread_s2: float | None = None,
    across_spread_m: float | None = None,
) -> float:
    """Radial hit-point speed (m/s) above which a track counts as moving, for hits spanning
    ``span_s``: ``moving_speed_mps + motion_sigmas * sigma + slide / span_s``.

    ``sigma = (range_noise_m / sqrt(3)) / sqrt(time_spread_s2)`` is the standard error of the
    least-squares slope for uniform ±``range_noise_m`` noise (without ``time_spread_s2``: two
    hits at the ends of the span, ``span² / 2``); ``slide = min(surface_depth_m,
    across_spread_m)`` is how far the footprint can slide radially over a static surface (a
    tree's front is at most its radius deep, and the hits then spread at least that far across
    the line of sight; without ``across_spread_m``: ``surface_depth_m``)."""
    span = max(span_s, 1e-9)
    stt = 0.5 * span * span if time_spread_s2 is None else max(time_spread_s2, 1e-18)
    sigma = config.range_noise_m / math.sqrt(3.0) / math.sqrt(stt)
    slide = config.surface_depth_m
    if across_spread_m is not None:
        slide = min(slide, across_spread_m)
    return config.moving_speed_mps + config.motion_sigmas * sigma + slide / span


def memory_position_en_m(track: Track, t_s: float, config: DetectionConfig) -> tuple[float, float]:
    """Where the object is believed to be at ``t_s`` (east, north; m): a moving track's latest
    hit extrapolated with its velocity (for at most ``memory_extrapolation_s``); a static
    track's mean of its recent hits (less noise)."""
    _, e, n, _, _, _ = track.hits[-1]
    if is_moving(track, config):
        v = track_velocity_en_mps(track, config)
        assert v is not None
        dt = min(t_s - track.hits[-1][0], config.memory_extrapolation_s)
        return (e + v[0] * dt, n + v[1] * dt)
    return _recent_stats(track, config).mean_en_m


class Measurement(Protocol):
    """What the tracker takes from any sensor: when, where the object was seen and from where
    (ENU m). :class:`ObstacleReturn` is one."""

    @property
    def t_s(self) -> float: ...
    @property
    def origin_enu_m(self) -> Vec3: ...
    @property
    def hit_enu_m(self) -> Vec3: ...


def gate_distance_m(track: Track, measurement: Measurement, config: DetectionConfig) -> float:
    """Horizontal distance (m) of ``measurement`` from ``track``'s prediction, less what the
    track's motion allows for (see the module docstring): compare with ``association_gate_m``."""
    e, n, _ = measurement.hit_enu_m
    dt = max(min(measurement.t_s - track.last_t_s, config.motion_window_s), 0.0)
    pe, pn = memory_position_en_m(track, measurement.t_s, config)
    de, dn = e - pe, n - pn
    slack = config.velocity_slack_mps * dt if is_moving(track, config) else 0.0
    return max(math.hypot(de, dn) - slack, 0.0)


def associate(
    tracks: tuple[Track, ...], ret: Measurement, config: DetectionConfig, next_id: int
) -> tuple[tuple[Track, ...], int, bool]:
    """Add ``ret`` to the track of the smallest :func:`gate_distance_m` within
    ``association_gate_m``, or start a new track with id ``next_id``. Returns ``(tracks, index
    of the track that got the return, is_new)``.

    A track's point that free space separates from the return (beams since its latest return
    crossed between them over at least ``free_space_gap_m``, :func:`observe_free_ray`) does
    not take it: the return is of another object, however near. A range return's beam is
    itself free up to its hit, for every other static track.

    A cooperative report (an ``address``, :mod:`sna.sensing.adsb`) joins the track of its
    address; its first joins the nearest track without an address within the gate (the range
    sensors saw the aircraft first) or starts one. A range return may join a cooperative track
    by the gate like any other (the fusion of the two).

    Pure: the input tuple is not changed; the updated track replaces the old one in place.
    """
    e, n, u = ret.hit_enu_m
    address = getattr(ret, "address", None)
    best_i = _address_index(tracks, address)
    best_d = config.association_gate_m
    for i, track in enumerate(tracks) if best_i < 0 else ():
        if address is not None and track.address is not None:
            continue  # another transponder's track
        d = _candidate_distance_m(track, ret, config)
        if d <= best_d:
            best_i, best_d = i, d
    hit = (ret.t_s, e, n, u, ret.origin_enu_m[0], ret.origin_enu_m[1])
    velocity = getattr(ret, "velocity_en_mps", None)
    if best_i < 0:
        new = Track(next_id, (hit,), (e, n, e, n), 1, ret.t_s, address, velocity)
        out, index = (*tracks, new), len(tracks)
    else:
        old = tracks[best_i]
        e0, n0, e1, n1 = old.box_en_m
        hits = (*old.hits, hit)[-config.max_hits_per_track :]
        cooperative = old.address is not None or address is not None
        box = (e, n, e, n) if cooperative else (min(e0, e), min(n0, n), max(e1, e), max(n1, n))
        updated = replace(
            old,
            hits=hits,
            box_en_m=box,
            n_returns=old.n_returns + 1,
            address=old.address if address is None else address,
            reported_velocity_en_mps=old.reported_velocity_en_mps if velocity is None else velocity,
            free_rays=(),
        )
        listed = list(tracks)
        listed[best_i] = updated
        out, index = tuple(listed), best_i
    if address is None:  # a range return: its beam flew free up to the hit
        out = _note_free(out, _beam_of(ret, config), config, skip=index)
    return out, index, best_i < 0


def _candidate_distance_m(track: Track, ret: Measurement, config: DetectionConfig) -> float:
    """The smaller of the return's horizontal distances to the track's latest hit and to its
    prediction (:func:`gate_distance_m`), leaving out a point free space separates from the
    return (``inf`` when both are)."""
    e, n, _ = ret.hit_enu_m
    _, le, ln, lu, _, _ = track.hits[-1]
    d_last = math.hypot(e - le, n - ln)
    d_pred = gate_distance_m(track, ret, config)
    if not track.free_rays:
        return min(d_last, d_pred)
    gate = config.association_gate_m
    if d_last <= gate and _separated(track, ret.hit_enu_m, (le, ln, lu), config):
        d_last = math.inf
    if d_pred <= gate:
        pe, pn = memory_position_en_m(track, ret.t_s, config)
        if _separated(track, ret.hit_enu_m, (pe, pn, lu), config):
            d_pred = math.inf
    return min(d_last, d_pred)


def _separated(track: Track, a_enu_m: Vec3, b_enu_m: Vec3, config: DetectionConfig) -> bool:
    """True when at least ``free_space_rays`` of the track's free beams cross between the two
    points, spread over at least ``free_space_gap_m`` of the segment
    (:func:`sna.avoidance.free_space.crossing`)."""
    margin, height = config.free_space_margin_m, config.free_space_height_m
    length = math.hypot(b_enu_m[0] - a_enu_m[0], b_enu_m[1] - a_enu_m[1])
    count, lo, hi = 0, math.inf, -math.inf
    for ray in track.free_rays:
        f = crossing(ray, a_enu_m, b_enu_m, margin, height)
        if f is not None:
            count, lo, hi = count + 1, min(lo, f), max(hi, f)
            if count >= config.free_space_rays and (hi - lo) * length >= config.free_space_gap_m:
                return True
    return False


def _beam_of(ret: Measurement, config: DetectionConfig) -> FreeRay:
    """The free part of a range return's beam: from its origin towards the hit, up to the
    range less the noise bound."""
    ox, oy, oz = ret.origin_enu_m
    e, n, u = ret.hit_enu_m
    r = math.sqrt((e - ox) ** 2 + (n - oy) ** 2 + (u - oz) ** 2)
    if r < 1e-9:
        return FreeRay(ret.t_s, (ox, oy, oz), (1.0, 0.0, 0.0), 0.0)
    direction = ((e - ox) / r, (n - oy) / r, (u - oz) / r)
    return FreeRay(ret.t_s, (ox, oy, oz), direction, free_length_m(r, config.range_noise_m))


def observe_free_ray(
    tracks: tuple[Track, ...], sample: PerceivedSample, config: DetectionConfig
) -> tuple[Track, ...]:
    """Take a beam WITHOUT a return (``range_m is None``) into the tracks: the free space it
    proves may separate a later return from a track (:func:`associate`). The same tuple back
    when no track is near the beam. A sample with a return goes to :func:`associate`."""
    if not tracks or sample.range_m is not None:
        return tracks
    ray = FreeRay(sample.t_s, sample.origin_enu_m, sample.direction_enu, math.inf)
    return _note_free(tracks, ray, config, skip=-1)


def _note_free(
    tracks: tuple[Track, ...], ray: FreeRay, config: DetectionConfig, skip: int
) -> tuple[Track, ...]:
    """Remember ``ray`` on every static range track (not ``skip``) whose latest hit it passes
    within twice the gate of (the only beams that can separate a return in the gate)."""
    reach = 2.0 * config.association_gate_m
    out: list[Track] | None = None
    for i, track in enumerate(tracks):
        if i == skip or track.address is not None or ray.t_s < track.last_t_s:
            continue
        _, le, ln, _, _, _ = track.hits[-1]
        if not passes_near(ray, (le, ln), reach) or is_moving(track, config):
            continue
        rays = (*track.free_rays, ray)[-config.max_free_rays_per_track :]
        updated = replace(track, free_rays=rays)
        object.__setattr__(updated, "_recent", track._recent)  # the same hits, the same fit
        if out is None:
            out = list(tracks)
        out[i] = updated
    return tracks if out is None else tuple(out)


def _address_index(tracks: tuple[Track, ...], address: int | None) -> int:
    """Index of the track of transponder ``address`` (-1: none, or no address)."""
    if address is not None:
        for i, track in enumerate(tracks):
            if track.address == address:
                return i
    return -1


def closing_speed_mps(
    track: Track,
    position_en_m: tuple[float, float],
    velocity_en_mps: tuple[float, float],
    t_s: float,
    config: DetectionConfig,
) -> float:
    """Rate (m/s) at which the horizontal distance aircraft → object shrinks: the relative
    velocity (aircraft minus object; the object's only when it counts as moving) along the
    line of sight. Negative when opening."""
    pe, pn = memory_position_en_m(track, t_s, config)
    le, ln = pe - position_en_m[0], pn - position_en_m[1]
    dist = math.hypot(le, ln)
    if dist < 1e-9:
        return math.inf
    ve, vn = velocity_en_mps
    if is_moving(track, config):
        v = track_velocity_en_mps(track, config)
        assert v is not None
        ve, vn = ve - v[0], vn - v[1]
    return (ve * le + vn * ln) / dist


def time_to_go_s(distance_m: float, closing_mps: float) -> float:
    """``tau = -r / r_dot`` (s) with ``r = distance_m`` and ``r_dot = -closing_mps``; ``inf``
    when the distance does not shrink."""
    if closing_mps <= 0.0:
        return math.inf
    return max(distance_m, 0.0) / closing_mps


@dataclass(frozen=True, slots=True)
class Detection:
    """Event: an obstacle detected ahead that started or changed a manoeuvre decision.

    ``range_m`` is the horizontal distance D of Table 2; ``kappa_per_m`` the planned path's
    curvature (eq. (3)) at the aircraft's closest point; ``position_enu_m`` the aircraft's (beam
    origin's) position; ``hit_enu_m`` the return's hit point. ``time_to_go_s`` is ``inf`` for a
    static obstacle (Table 2 by distance only). ``track_id`` names the perceived track (not the
    world's obstacle id: the loop matches that from the truth side of the sample at ``t_s``).
    """

    t_s: float
    range_m: float
    category: Category
    direction: Direction
    kappa_per_m: float
    position_enu_m: Vec3
    hit_enu_m: Vec3
    track_id: int
    time_to_go_s: float = math.inf
    moving: bool = False
