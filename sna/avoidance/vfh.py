"""Strategy ``vfh``: VFH+ over the occupancy map built from the range returns.

Source: I. Ulrich, J. Borenstein, "VFH+: Reliable obstacle avoidance for fast mobile robots",
IEEE ICRA 1998, pp. 1572-1577 (the four stages below, eq. numbers of that paper). Written from
the paper; only its ground robot becomes a fixed-wing aircraft flying a course at a constant
speed (its turning radius ``r = V² / (g tan(bank_limit))``).

The map is an :class:`~sna.mapping.occupancy.OccupancyGrid` of the perceived samples (the same
log-odds map as section IV.B's strategies; never the truth); the active window is the disc of
``window_m`` about the aircraft. Every decision (``decision_period_s``):

1. **Primary polar histogram** (:func:`primary_histogram`, eqs. (1)-(5)): every occupied cell
   ``i`` at distance ``d`` and bearing ``β`` (compass) adds ``m = c² (a - b d²)`` (``c``: its
   occupancy probability; ``a - b window² = 1`` with ``b = 1 / window²``) to every sector within
   the enlargement angle ``γ = asin(min(1, r_r+s / d))`` of ``β`` (``r_r+s = safety_m``).
2. **Binary polar histogram** (:func:`binary_histogram`, eq. (6)): blocked above ``tau_high``,
   free below ``tau_low``, else as before (hysteresis).
3. **Masked polar histogram** (:func:`masked_histogram`, eqs. (7)-(9)): the cells that block the
   right or the left turning circle (centres ``r`` to either side; blocked when nearer than
   ``r + r_r+s``) limit the reachable sectors on that side to the nearest such cell's bearing;
   the sectors behind are out of reach.
4. **Selection** (:func:`candidate_sectors`, :func:`select_sector`, eq. (10)): the openings of
   consecutive free sectors; a narrow one (at most ``s_max = wide_sectors``) gives its centre,
   a wide one its two borders ``s_max / 2`` inside, and the target if it lies between;
   the cost ``mu1 Δ(c, k_t) + mu2 Δ(c, k_θ) + mu3 Δ(c, k_prev)`` (the paper's
   ``mu1 > mu2 + mu3``: 5, 2, 2) picks one. The target ``k_t`` is the bearing of the planned
   path's point ``lookahead_m`` ahead of the aircraft's closest point; ``k_θ`` its course.

The command: when the target sector itself is chosen, nothing is commanded (the follower flies
the planned path, or rejoins it once the target has been chosen for ``clear_hold_s``); else the
chosen sector's course, through :class:`~sna.avoidance.heading_command.HeadingCommander`. With
every sector blocked the course is held. A TA on each new track of the one tracker, an RA with
a detection record (the nearest occupied cell ahead) when a heading episode starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from sna.avoidance.adapted_path import Advisory, Event
from sna.avoidance.categories import AdvisoryLevel, Direction
from sna.avoidance.heading_command import (
    CommandMode,
    HeadingCommandConfig,
    HeadingCommander,
    wrap,
)
from sna.avoidance.strategy import BaseStrategy, Decision
from sna.avoidance.traffic import Intruder, TrafficPicture, resolution_detection
from sna.dynamics.interface import AircraftState
from sna.errors import InputError
from sna.mapping.occupancy import GridSpec, OccupancyGrid
from sna.paths.bezier import BezierPath
from sna.sensing.laser import PerceivedSample

if TYPE_CHECKING:
    from sna.sim.build import BuildContext

__all__ = [
    "VfhParams",
    "VfhStrategy",
    "binary_histogram",
    "build_vfh",
    "candidate_sectors",
    "check_vfh",
    "masked_histogram",
    "primary_histogram",
    "select_sector",
]

GRAVITY_MPS2 = 9.80665


@dataclass(frozen=True, slots=True)
class VfhParams:
    """VFH+'s parameters (SI units, radians; the ``[vfh]`` section's meaning)."""

    sector_rad: float = math.radians(5.0)
    window_m: float = 200.0
    safety_m: float = 20.0
    tau_low: float = 0.5
    tau_high: float = 1.0
    wide_sectors: int = 16
    mu_target: float = 5.0
    mu_heading: float = 2.0
    mu_previous: float = 2.0
    lookahead_m: float = 150.0
    turn_radius_m: float = 58.0
    clear_hold_s: float = 1.0
    decision_period_s: float = 0.25

    def __post_init__(self) -> None:
        n = 2.0 * math.pi / self.sector_rad
        if abs(n - round(n)) > 1e-6:
            raise InputError(f"sector_rad: must divide 360°, got {math.degrees(self.sector_rad)}°")
        if not self.tau_low < self.tau_high:
            raise InputError(f"tau_low: must be < tau_high ({self.tau_high}), got {self.tau_low}")

    @property
    def sectors(self) -> int:
        return round(2.0 * math.pi / self.sector_rad)


def _sector_centres(n: int) -> NDArray[np.float64]:
    """Compass course of each sector's centre: sector k covers ``[k α, (k + 1) α)``."""
    return (np.arange(n, dtype=np.float64) + 0.5) * (2.0 * math.pi / n)


def primary_histogram(
    rel_en_m: NDArray[np.float64], certainty: NDArray[np.float64], params: VfhParams
) -> NDArray[np.float64]:
    """Stage 1: the primary polar histogram ``(n,)`` of occupied cells at ``rel_en_m`` (``(k,
    2)``, cell centre minus aircraft, ENU m) with occupancy probabilities ``certainty``."""
    n = params.sectors
    d = np.hypot(rel_en_m[:, 0], rel_en_m[:, 1])
    keep = (d <= params.window_m) & (d > 1e-9)
    d, c, rel = d[keep], certainty[keep], rel_en_m[keep]
    b = 1.0 / params.window_m**2
    a = 1.0 + b * params.window_m**2
    m = c * c * (a - b * d * d)
    beta = np.arctan2(rel[:, 0], rel[:, 1])
    gamma = np.arcsin(np.minimum(1.0, params.safety_m / d))
    centres = _sector_centres(n)
    diff = np.abs((centres[None, :] - beta[:, None] + math.pi) % (2.0 * math.pi) - math.pi)
    inside = diff <= gamma[:, None] + 0.5 * params.sector_rad
    return np.asarray((m[:, None] * inside).sum(axis=0), dtype=np.float64)


def binary_histogram(
    primary: NDArray[np.float64], previous: NDArray[np.bool_] | None, params: VfhParams
) -> NDArray[np.bool_]:
    """Stage 2: True (blocked) above ``tau_high``, False below ``tau_low``, else as before
    (``previous`` None: free)."""
    before = np.zeros(primary.shape, bool) if previous is None else previous
    return np.where(
        primary > params.tau_high, True, np.where(primary < params.tau_low, False, before)
    )


def masked_histogram(
    binary: NDArray[np.bool_],
    rel_en_m: NDArray[np.float64],
    course_rad: float,
    params: VfhParams,
) -> NDArray[np.bool_]:
    """Stage 3: blocked (True) where the binary histogram is, and beyond the bearings that the
    turning circles cannot pass (``rel_en_m``: occupied cells minus aircraft, ENU m)."""
    r = params.turn_radius_m
    right_c = r * np.array((math.cos(course_rad), -math.sin(course_rad)))
    left_c = -right_c
    beta = np.arctan2(rel_en_m[:, 0], rel_en_m[:, 1])
    offset = (beta - course_rad + math.pi) % (2.0 * math.pi) - math.pi  # > 0: right
    reach = r + params.safety_m
    right_limit, left_limit = math.pi, math.pi
    blocks_right = np.hypot(*(rel_en_m - right_c).T) < reach
    blocks_left = np.hypot(*(rel_en_m - left_c).T) < reach
    if np.any(blocks_right & (offset >= 0.0)):
        right_limit = float(np.min(offset[blocks_right & (offset >= 0.0)]))
    if np.any(blocks_left & (offset < 0.0)):
        left_limit = float(np.min(-offset[blocks_left & (offset < 0.0)]))
    centres = _sector_centres(binary.size)
    sector_offset = (centres - course_rad + math.pi) % (2.0 * math.pi) - math.pi
    reachable = (sector_offset <= right_limit) & (sector_offset >= -left_limit)
    return binary | ~reachable


def candidate_sectors(masked: NDArray[np.bool_], target: int, wide: int) -> list[int]:
    """Stage 4's candidates: per opening (a run of free sectors, circular), its centre if
    narrow (at most ``wide`` sectors), else its borders ``wide // 2`` inside and ``target`` if
    it lies in the opening."""
    n = masked.size
    if not masked.any():
        return [target]
    start = int(np.flatnonzero(masked)[0])  # a blocked sector: the openings follow it
    out: list[int] = []
    k = 0
    while k < n:
        if masked[(start + k) % n]:
            k += 1
            continue
        first = k
        while k < n and not masked[(start + k) % n]:
            k += 1
        width = k - first
        lo = start + first
        if width <= wide:
            out.append((lo + (width - 1) // 2) % n)
            continue
        out += [(lo + wide // 2) % n, (lo + width - 1 - wide // 2) % n]
        if (target - lo) % n < width:
            out.append(target)
    return sorted(set(out))


def _delta(a: int, b: int, n: int) -> int:
    """Sectors between ``a`` and ``b`` the short way round."""
    d = abs(a - b) % n
    return min(d, n - d)


def select_sector(
    candidates: list[int], target: int, heading: int, previous: int, n: int, params: VfhParams
) -> int:
    """Eq. (10): the candidate of least ``mu1 Δ(c, target) + mu2 Δ(c, heading) + mu3 Δ(c,
    previous)`` (the lowest index on ties)."""

    def cost(c: int) -> float:
        return (
            params.mu_target * _delta(c, target, n)
            + params.mu_heading * _delta(c, heading, n)
            + params.mu_previous * _delta(c, previous, n)
        )

    return min(candidates, key=lambda c: (cost(c), c))


def _sector_of(course_rad: float, n: int) -> int:
    return int((course_rad % (2.0 * math.pi)) // (2.0 * math.pi / n)) % n


class VfhStrategy(BaseStrategy):
    """Strategy ``vfh`` (see the module docstring)."""

    def __init__(
        self,
        original: BezierPath,
        spec: GridSpec,
        params: VfhParams | None = None,
        command: HeadingCommandConfig | None = None,
    ) -> None:
        self.params = VfhParams() if params is None else params
        self.grid = OccupancyGrid(spec)
        self.traffic = TrafficPicture()
        self.commander = HeadingCommander(original, command)
        self.binary: NDArray[np.bool_] | None = None
        self.previous: int | None = None
        self.course_rad: float | None = None
        self.target_since_s = math.nan
        self.episodes = 0
        self._next_decision_s = -math.inf
        self._events: list[Event] = []

    @property
    def map_updates(self) -> int:
        return 0

    def on_sample(self, sample: PerceivedSample, aircraft: AircraftState) -> None:
        """Map the perceived sample; track its return (a new track gives a TA)."""
        self.grid.integrate(sample)
        advisory = self.traffic.on_sample(sample)  # without a return: the tracker's free space
        if advisory is not None:
            self._events.append(advisory)

    def window(self, aircraft: AircraftState) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The occupied cells of the active window: (cell centre minus aircraft, probability)."""
        spec, w = self.grid.spec, self.params.window_m
        lo = spec.cells_of(np.array([[aircraft.east_m - w, aircraft.north_m - w]]))[0]
        hi = spec.cells_of(np.array([[aircraft.east_m + w, aircraft.north_m + w]]))[0]
        ny, nx = spec.shape
        y0, x0 = max(int(lo[0]), 0), max(int(lo[1]), 0)
        y1, x1 = min(int(hi[0]) + 1, ny), min(int(hi[1]) + 1, nx)
        if y0 >= y1 or x0 >= x1:
            return np.zeros((0, 2)), np.zeros(0)
        iy, ix = np.nonzero(self.grid.occupied[y0:y1, x0:x1])
        cells = np.stack((iy + y0, ix + x0), axis=-1)
        centres = spec.centers_enu_m(cells) - np.array((aircraft.east_m, aircraft.north_m))
        log_odds = self.grid.log_odds[cells[:, 0], cells[:, 1]]
        return centres, 1.0 / (1.0 + np.exp(-log_odds))

    def decide(self, aircraft: AircraftState) -> float | None:
        """VFH+'s course (None: the target direction is chosen; see the module docstring)."""
        p = self.params
        n = p.sectors
        rel, certainty = self.window(aircraft)
        cp = self.commander.planned(aircraft)
        ahead = self.commander.original.position(cp.s_m + p.lookahead_m)
        target_rad = math.atan2(ahead[0] - aircraft.east_m, ahead[1] - aircraft.north_m)
        course = aircraft.course_rad
        self.binary = binary_histogram(primary_histogram(rel, certainty, p), self.binary, p)
        masked = masked_histogram(self.binary, rel, course, p)
        k_t, k_h = _sector_of(target_rad, n), _sector_of(course, n)
        if masked.all():
            return self.course_rad  # no opening: hold what is flown
        previous = k_h if self.previous is None else self.previous
        chosen = select_sector(
            candidate_sectors(masked, k_t, p.wide_sectors), k_t, k_h, previous, n, p
        )
        self.previous = chosen
        if chosen == k_t and not masked[k_t]:
            if self.course_rad is None:
                return None
            if math.isnan(self.target_since_s):
                self.target_since_s = aircraft.t_s
            if aircraft.t_s - self.target_since_s >= p.clear_hold_s:
                self.course_rad = None
            return self.course_rad
        self.target_since_s = math.nan
        if self.course_rad is None and self.commander.mode is not CommandMode.HEADING:
            self._episode(aircraft, rel, chosen, course, cp.curvature_1pm)
        self.course_rad = (chosen + 0.5) * p.sector_rad
        return self.course_rad

    def _episode(
        self,
        aircraft: AircraftState,
        rel: NDArray[np.float64],
        chosen: int,
        course_rad: float,
        kappa: float,
    ) -> None:
        """A heading episode starts: RA and a detection record (the nearest cell ahead)."""
        self.episodes += 1
        side = (
            Direction.RIGHT
            if wrap((chosen + 0.5) * self.params.sector_rad - course_rad) >= 0
            else Direction.LEFT
        )
        ahead = rel @ np.array((math.sin(course_rad), math.cos(course_rad)))
        pool = rel[ahead > 0.0] if np.any(ahead > 0.0) else rel
        if pool.shape[0] == 0:
            return
        k = int(np.argmin(np.hypot(pool[:, 0], pool[:, 1])))
        hit = (aircraft.east_m + pool[k, 0], aircraft.north_m + pool[k, 1], aircraft.up_m)
        detection = resolution_detection(aircraft, self._cell_track(hit, aircraft.t_s), side, kappa)
        self._events.append(Advisory(aircraft.t_s, AdvisoryLevel.RA, detection.range_m))
        self._events.append(detection)

    def _cell_track(self, hit: tuple[float, float, float], t_s: float) -> Intruder:
        """The track whose latest return lies nearest the cell (within the association gate),
        as an intruder at that return; else the cell itself (track id -1, at ``t_s``)."""
        gate = self.traffic.detection.association_gate_m
        best: Intruder | None = None
        for track in self.traffic.tracks:
            e, n, u = track.last_hit_enu_m
            d = math.hypot(e - hit[0], n - hit[1])
            if d <= gate:
                gate, best = d, Intruder(track.id, (e, n, u), (0.0, 0.0, 0.0), track.last_t_s)
        return best if best is not None else Intruder(-1, hit, (0.0, 0.0, 0.0), t_s)

    def update(self, aircraft: AircraftState) -> Decision:
        """Decide when due and hand the course (or the rejoin) to the follower."""
        path = None
        if aircraft.t_s >= self._next_decision_s:
            self._next_decision_s = aircraft.t_s + self.params.decision_period_s
            path, records = self.commander.command(aircraft, self.decide(aircraft))
            self._events.extend(records)
        events = tuple(self._events)
        self._events.clear()
        return Decision(path, 0.0, events)

    def finish(self, t_s: float) -> tuple[Event, ...]:
        """Close the open heading or rejoin record."""
        events = (*self._events, *self.commander.finish(t_s))
        self._events.clear()
        return events


def vfh_params(context: BuildContext) -> VfhParams:
    """:class:`VfhParams` from the scenario's ``[vfh]`` section; the turning radius from the
    path's airspeed and the autopilot's bank limit."""
    scenario = context.scenario
    s = scenario.vfh
    speed = scenario.path.airspeed_mps
    return VfhParams(
        sector_rad=s.sector_rad,
        window_m=s.window_m,
        safety_m=s.safety_m,
        tau_low=s.tau_low,
        tau_high=s.tau_high,
        wide_sectors=s.wide_sectors,
        mu_target=s.mu_target,
        mu_heading=s.mu_heading,
        mu_previous=s.mu_previous,
        lookahead_m=s.lookahead_m,
        turn_radius_m=speed * speed / (GRAVITY_MPS2 * math.tan(scenario.autopilot.bank_limit_rad)),
    )


def _grid(context: BuildContext) -> GridSpec:
    from sna.avoidance.map_strategy import mission_grid

    s = context.scenario.vfh
    return mission_grid(context.path, s.cell_m, s.margin_m)


def check_vfh(context: BuildContext) -> None:
    """Before a flight: the section's numbers make a VFH+ and its grid is within bounds."""
    from sna.errors import ScenarioError
    from sna.limits import MAX_MAP_CELLS

    try:
        vfh_params(context)
    except InputError as error:
        raise ScenarioError(f"{context.loaded.path}: vfh.{error}") from None
    ny, nx = _grid(context).shape
    if ny * nx > MAX_MAP_CELLS:
        raise ScenarioError(
            f"{context.loaded.path}: vfh.cell_m: the grid would have {ny * nx} cells, "
            f"more than {MAX_MAP_CELLS}"
        )


def build_vfh(context: BuildContext) -> VfhStrategy:
    """The registry's factory of strategy ``vfh`` (the scenario's ``[vfh]`` section)."""
    return VfhStrategy(
        context.path,
        _grid(context),
        vfh_params(context),
        HeadingCommander.from_section(
            context.scenario.vfh, context.scenario.autopilot.bank_limit_rad
        ),
    )
