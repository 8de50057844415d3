"""Strategies on the occupancy map (paper section IV.B; issue 6, sections 5 and 6).

:class:`DistanceTransformStrategy` (scenario strategy ``distance_transform``):

- **Map.** Every perceived laser sample (never the truth) goes into an
  :class:`~sna.mapping.occupancy.OccupancyGrid` (hit cell occupied, crossed cells freer, ground
  returns and missing returns mark nothing); the cells that flip feed the exact
  :class:`~sna.mapping.incremental.IncrementalEDT` (saturated at the larger of the danger
  saturation and the largest planning clearance of :class:`~sna.avoidance.replan.ReplanParams`).
  The normalized danger map of Fig. 9 is :meth:`DistanceTransformStrategy.danger_map`.
- **Trigger.** A sample whose newly occupied cells lie (centre) within ``conflict_m`` of the
  current path's polyline ahead of the aircraft (from its closest point, ``conflict_horizon_m``
  far) raises a TA advisory (once per episode) and marks a replan due.
- **Replan**, at most once per ``min_replan_interval_s`` (rate limit on the simulation clock):
  at the next :meth:`update`, the current path ahead is checked against the whole distance map
  (a polyline point whose cell is closer than ``conflict_m`` to an occupied cell is a conflict);
  with a conflict, :func:`~sna.avoidance.replan.replan` plans from the aircraft back onto the
  reference path (the original, or the offline plan). A found path is handed to the loop
  (``Decision.path``) with an RA advisory, a :class:`~sna.avoidance.detection.Detection` of the
  triggering return (Table 2 category of its horizontal distance, direction = the side of the
  detour) and a manoeuvre record of kind ``"replan"`` that ends when the aircraft passes the
  junction with the reference path (or at the next replan, or at :meth:`finish`). A failed
  replan is retried after the interval while the conflict lasts; a conflict that disappears
  (cells freed again) cancels it.
- **Offline planning** before take-off: ``prior_occupied`` (a bool matrix ``[row=north,
  col=east]`` of the grid's shape, e.g. a loaded ``.npy``, or ``(k, 2)`` cells ``(iy, ix)``)
  is loaded as known obstacles (saturated log-odds) and the original path is replanned around
  them, conflict after conflict (:meth:`plan_offline`); :attr:`initial_path` is then the
  planned path, handed to the loop by the first :meth:`update`.

:class:`CombinedStrategy` (``combined``): the immediate Table 2 drift of
:class:`~sna.avoidance.strategy.AdaptedPathStrategy` on detection, handing over to the replanned
path once the map holds the obstacle: once a drift episode of the adapted manager is
``handover_delay_s`` old (its further turns out and escalations do not restart the clock), the
map part replans (rate-limited) around everything the map holds (at once, without the delay,
when the drift cannot keep the clearance within its bounded deviation); a found path
closes the drift record, is swapped in and the adapted manager goes back to nominal (it keeps
its tracks, its advisories and its vertical avoidance). While the replanned path is flown, a new
drift of the adapted manager is let through only for a return that threatens the flown path (its
hit point within ``threat_m`` of the path ahead); the other returns give no drift (the map
replans when their cells come within ``conflict_m`` of the path).

Cost statistic: :attr:`DistanceTransformStrategy.update_cost_s` holds the wall time
(``time.perf_counter``) of every map update (occupancy + EDT, one entry per laser sample) and
:attr:`~DistanceTransformStrategy.replan_cost_s` that of every replan. They are the ONLY use of
the wall clock, never feed a decision and must stay out of deterministic results.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from sna.avoidance.adapted_path import (
    AdaptedPathConfig,
    Advisory,
    AvoidanceState,
    Event,
    Manoeuvre,
    ManoeuvreKind,
    Phase,
)
from sna.avoidance.categories import AdvisoryLevel, Category, CategoryTable, Direction
from sna.avoidance.detection import (
    Detection,
    DetectionConfig,
    ObstacleReturn,
    Track,
    associate,
    observe_free_ray,
    perceive_return,
)
from sna.avoidance.replan import ReplanParams, ReplanResult, replan
from sna.avoidance.strategy import (
    AdaptedPathStrategy,
    BaseStrategy,
    Decision,
    adapted_path_config,
)
from sna.dynamics.interface import AircraftState
from sna.errors import InputError, ScenarioError
from sna.mapping.distance import normalized_map
from sna.mapping.incremental import IncrementalEDT
from sna.mapping.occupancy import GridSpec, OccupancyGrid, OccupancyParams
from sna.paths.bezier import BezierPath, ClosestPoint, head_control_points
from sna.sensing.laser import PerceivedSample
from sna.world.separation import signed_distance_m
from sna.world.shapes import Box, Sphere, VerticalCylinder, World

if TYPE_CHECKING:
    from sna.sim.build import BuildContext

__all__ = [
    "CombinedStrategy",
    "DistanceTransformStrategy",
    "MapManoeuvreKind",
    "MapStrategyConfig",
    "build_combined",
    "build_distance_transform",
    "check_map",
    "known_obstacle_matrix",
    "map_grid",
    "mission_grid",
]

_log = logging.getLogger(__name__)

_POLYLINE_STEP_M = 2.0


def mission_grid(path: BezierPath, cell_m: float = 2.0, margin_m: float = 400.0) -> GridSpec:
    """A map over the mission: the bounding box of ``path`` (its polyline every 5 m) grown by
    ``margin_m`` on every side (room for detours and the laser's 360 m), ``cell_m`` cells."""
    if not (math.isfinite(margin_m) and margin_m >= 0.0):
        raise InputError(f"margin_m: must be finite and >= 0, got {margin_m!r}")
    pts = path.polyline(5.0)
    lo = pts.min(axis=0) - margin_m
    hi = pts.max(axis=0) + margin_m
    return GridSpec.from_area(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]), cell_m)


def known_obstacle_matrix(
    world: World, spec: GridSpec, up_m: float, t_s: float = 0.0
) -> NDArray[np.bool_]:
    """The offline map of the obstacles flagged ``known`` (prior knowledge, the paper's Fig. 2):
    a bool matrix of ``spec.shape`` ``[row=north, col=east]``, True where a known obstacle comes
    within half a cell diagonal of the cell centre at height ``up_m`` (ENU m; the flight level)
    at time ``t_s``. For the scenario builder, before take-off: the strategies themselves never
    read the world; pass the result as ``prior_occupied``."""
    out = np.zeros(spec.shape, dtype=bool)
    c = spec.cell_m
    reach = c / math.sqrt(2.0)
    ny, nx = spec.shape
    for obstacle in world.obstacles:
        if not obstacle.known:
            continue
        dx, dy, _ = obstacle.motion.displacement_enu_m(t_s)
        if isinstance(obstacle, VerticalCylinder):
            (cx, cy), half = obstacle.centre_en_m, obstacle.radius_m
        elif isinstance(obstacle, Sphere):
            cx, cy, _ = obstacle.centre_enu_m
            half = obstacle.radius_m
        elif isinstance(obstacle, Box):
            cx, cy, _ = obstacle.centre_enu_m
            half = 0.5 * math.hypot(obstacle.size_m[0], obstacle.size_m[1])
        else:  # pragma: no cover (World admits only the three shapes)
            raise TypeError(f"not an obstacle shape: {obstacle!r}")
        lo = spec.cells_of(np.array([[cx + dx - half - c, cy + dy - half - c]]))[0]
        hi = spec.cells_of(np.array([[cx + dx + half + c, cy + dy + half + c]]))[0]
        for iy in range(max(int(lo[0]), 0), min(int(hi[0]) + 1, ny)):
            for ix in range(max(int(lo[1]), 0), min(int(hi[1]) + 1, nx)):
                x, y = spec.centers_enu_m(np.array([[iy, ix]]))[0]
                if signed_distance_m(obstacle, (float(x), float(y), up_m), t_s) <= reach:
                    out[iy, ix] = True
    return out


MapManoeuvreKind = ManoeuvreKind
"""The manoeuvre kinds the map strategies record (``REPLAN``): those of :mod:`.adapted_path`."""


@dataclass(frozen=True, slots=True)
class MapStrategyConfig:
    """Parameters of the map strategies (SI units).

    ``replan``: the replanning rules (clearance 20 m, danger saturation 40 m, danger weight 1,
    20 m/s, 35° bank ...); ``occupancy``: the log-odds sensor model; ``table``: Table 2 for the
    category of the detections; ``detection``: how a return's horizontal distance is taken;
    ``min_replan_interval_s`` (1 s): least time between two replans; ``conflict_horizon_m``
    (500 m): how far ahead the current path is checked; ``conflict_m`` (None: ``clearance_m -
    cell_m``): centre distance below which an occupied cell conflicts with the path;
    ``offline_back_m`` (150 m): offline, a detour starts this far before a conflict;
    ``max_offline_detours`` (32): bound of the offline loop; ``handover_delay_s`` (2 s, combined
    strategy only): the first replan of a drift comes this long after the drift started (the
    drift is the immediate answer, the planner's path the considered one);
    ``side_by_curvature`` (True): a replan passes the obstacle on the side of section IV.A's rule
    (the outside of the planned turn: κ > 0 → right, κ < 0 → left, ``|κ| <
    kappa_threshold_1pm`` (1e-5 1/m) → ``default_side``, right) when it can, on either side
    otherwise; False: either side, whichever the search finds cheaper; ``threat_m`` (10 m,
    combined only): while the replanned path is flown, a return whose hit point lies within this
    of the path ahead is a threat and gets the immediate drift (a farther one is the map's
    business: a replan if its cells come within ``conflict_m``).
    """

    replan: ReplanParams = field(default_factory=ReplanParams)
    occupancy: OccupancyParams = field(default_factory=OccupancyParams)
    table: CategoryTable = field(default_factory=CategoryTable)
    detection: DetectionConfig = field(default_factory=DetectionConfig)
    min_replan_interval_s: float = 1.0
    conflict_horizon_m: float = 500.0
    conflict_m: float | None = None
    offline_back_m: float = 150.0
    max_offline_detours: int = 32
    handover_delay_s: float = 2.0
    side_by_curvature: bool = True
    kappa_threshold_1pm: float = 1e-5
    default_side: Direction = Direction.RIGHT
    threat_m: float = 10.0
    track_memory_s: float = 60.0
    """Tracks of the ``distance_transform`` strategy unseen for this long are forgotten."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "default_side", Direction(self.default_side))
        if self.default_side is Direction.UP:
            raise InputError("default_side: must be 'left' or 'right'")
        for name in (
            "min_replan_interval_s",
            "conflict_horizon_m",
            "offline_back_m",
            "handover_delay_s",
            "threat_m",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(f"{name}: must be finite and >= 0, got {value!r}")
        if self.conflict_m is not None and not (
            math.isfinite(self.conflict_m) and self.conflict_m > 0.0
        ):
            raise InputError(f"conflict_m: must be finite and > 0, got {self.conflict_m!r}")
        if self.max_offline_detours < 0:
            raise InputError(f"max_offline_detours: must be >= 0, got {self.max_offline_detours}")


class _Trigger:
    """The return that made a replan due (kept until the replan is done or cancelled)."""

    __slots__ = ("distance_m", "hit_enu_m", "kappa_1pm", "position_enu_m", "t_s", "track_id")

    def __init__(
        self,
        t_s: float,
        distance_m: float,
        hit_enu_m: tuple[float, float, float],
        position_enu_m: tuple[float, float, float],
        kappa_1pm: float,
        track_id: int,
    ) -> None:
        self.track_id = track_id
        self.t_s = t_s
        self.distance_m = distance_m
        self.hit_enu_m = hit_enu_m
        self.position_enu_m = position_enu_m
        self.kappa_1pm = kappa_1pm


def _course(aircraft: AircraftState) -> float:
    if math.hypot(aircraft.v_east_mps, aircraft.v_north_mps) > 0.5:
        return aircraft.course_rad
    return aircraft.heading_rad


def _state_at(path: BezierPath, s_m: float, t_s: float, speed_mps: float) -> AircraftState:
    """A level state on ``path`` at ``s_m`` moving along it (for offline planning)."""
    e, n = (float(c) for c in path.position(s_m))
    te, tn = (float(c) for c in path.tangent(s_m))
    base = dict.fromkeys(AircraftState._fields, 0.0)
    base.update(
        t_s=t_s,
        east_m=e,
        north_m=n,
        heading_rad=math.atan2(te, tn),
        v_east_mps=speed_mps * te,
        v_north_mps=speed_mps * tn,
        airspeed_mps=speed_mps,
    )
    return AircraftState(**base)


class DistanceTransformStrategy(BaseStrategy):
    """Strategy ``distance_transform`` (section IV.B): the map from perceived samples, the exact
    incremental EDT, replanning on the danger map (see the module docstring).

    ``original_path``: the mission path (ENU m); ``spec``: the map's grid; ``config``:
    :class:`MapStrategyConfig`; ``prior_occupied``: known obstacles for offline planning (bool
    ``spec.shape`` matrix or ``(k, 2)`` cells), None for none.
    """

    def __init__(
        self,
        original_path: BezierPath,
        spec: GridSpec,
        config: MapStrategyConfig | None = None,
        *,
        prior_occupied: NDArray[np.generic] | None = None,
    ) -> None:
        self.config = MapStrategyConfig() if config is None else config
        self.spec = spec
        rp = self.config.replan
        self._conflict_m = (
            rp.clearance_m - spec.cell_m
            if self.config.conflict_m is None
            else self.config.conflict_m
        )
        edt_saturation = max(
            rp.saturation_m, rp.clearance_m + math.sqrt(2.0) * spec.cell_m + max(rp.plan_margins_m)
        )
        self._edt_saturation_m = edt_saturation
        self.grid = OccupancyGrid(spec, self.config.occupancy)
        self.edt = IncrementalEDT.for_grid(spec, edt_saturation)
        self.original = original_path
        self.reference = original_path
        """The path replans rejoin: the original, or the offline plan."""
        self.path = original_path
        """The path the follower flies."""
        self._hint: ClosestPoint | None = None
        self._ref_hint: ClosestPoint | None = None
        self._s_a = 0.0
        self._poly: NDArray[np.float64] = np.empty((0, 2))
        self._poly_s: NDArray[np.float64] = np.empty(0)
        self.set_path(original_path)
        self._trigger: _Trigger | None = None
        self._due = False
        self._next_replan_s = -math.inf
        self._pending_path: BezierPath | None = None
        self._pending_events: list[Event] = []
        self._record: tuple[float, Category | None, Direction, float] | None = None
        self._junction_s_m = math.nan
        self._tracks: tuple[Track, ...] = ()
        self._next_track_id = 0
        self._next_forget_s = -math.inf
        self._ta_tracks: set[int] = set()
        self._map_updates = 0
        self.replans = 0
        """Replans that found a path (offline ones included)."""
        self.replan_failures = 0
        self.update_cost_s: list[float] = []
        """Wall time of each map update (one per sample): statistics only, not deterministic."""
        self.replan_cost_s: list[float] = []
        """Wall time of each replan: statistics only, not deterministic."""
        self.last_replan: ReplanResult | None = None
        if prior_occupied is not None:
            self.plan_offline(prior_occupied)

    # ------------------------------------------------------------------------- read access
    @property
    def initial_path(self) -> BezierPath:
        """The path to fly from the start (the offline plan, or the original)."""
        return self.reference

    @property
    def map_updates(self) -> int:
        """Samples that flipped at least one cell."""
        return self._map_updates

    def danger_map(self) -> tuple[NDArray[np.float64], tuple[float, float], float] | None:
        """The normalized map of Fig. 9 for logging: ``(array [row=north, col=east] in [0, 1]
        (0 on obstacles, 1 at and beyond the danger saturation), origin_enu_m of the south-west
        corner, cell_m)``."""
        norm = normalized_map(
            self.edt.distance_cells(), self.spec.cell_m, self.config.replan.saturation_m
        )
        return norm, self.spec.origin_enu_m, self.spec.cell_m

    # ------------------------------------------------------------------------- internals
    def set_path(self, path: BezierPath) -> None:
        self.path = path
        self._hint = None
        self._s_a = 0.0
        count = max(math.ceil(path.length_m / _POLYLINE_STEP_M), 1)
        self._poly_s = np.linspace(0.0, path.length_m, count + 1)
        self._poly = path.position(self._poly_s)

    def near_path_ahead(
        self, points_en_m: NDArray[np.float64], within_m: float | None = None
    ) -> bool:
        """True when a point lies within ``within_m`` (default ``conflict_m``) of the current
        path ahead."""
        s0 = self._s_a
        lo = int(np.searchsorted(self._poly_s, s0))
        hi = int(np.searchsorted(self._poly_s, s0 + self.config.conflict_horizon_m))
        seg = self._poly[lo : hi + 1]
        if seg.shape[0] == 0:
            return False
        d2 = (seg[None, :, 0] - points_en_m[:, None, 0]) ** 2 + (
            seg[None, :, 1] - points_en_m[:, None, 1]
        ) ** 2
        limit = self._conflict_m if within_m is None else within_m
        return bool(d2.min() < limit * limit)

    def path_conflict(
        self, path: BezierPath, s_from_m: float, length_m: float | None = None
    ) -> float | None:
        """Arc length of the first point of ``path`` in ``[s_from_m, s_from_m + length_m]``
        (to the end when None) whose cell is closer than ``conflict_m`` to an occupied cell of
        the map (centre to centre); None when there is none."""
        s_to = path.length_m if length_m is None else min(path.length_m, s_from_m + length_m)
        if s_to <= s_from_m:
            return None
        step = 0.5 * self.spec.cell_m
        s = np.arange(s_from_m, s_to + 0.5 * step, step)
        cells = self.spec.cells_of(path.position(np.minimum(s, path.length_m)))
        inside = self.spec.inside(cells)
        if not inside.any():
            return None
        ci = cells[inside]
        sq = self.edt.sq_cells[ci[:, 0], ci[:, 1]]
        limit = (self._conflict_m / self.spec.cell_m) ** 2
        bad = np.flatnonzero(sq < limit)
        if bad.shape[0] == 0:
            return None
        return float(s[inside][bad[0]])

    def map_sample(self, sample: PerceivedSample) -> NDArray[np.int64]:
        """Occupancy + EDT update; returns the newly occupied cells. A cooperative report
        (ADS-B) is no ray: it goes to the tracker only, never into the map."""
        if getattr(sample, "address", None) is not None:
            return np.empty((0, 2), dtype=np.int64)
        t0 = time.perf_counter()
        changes = self.grid.integrate(sample)
        if not changes.empty:
            self.edt.update(insert=changes.occupied, remove=changes.freed)
            self._map_updates += 1
        self.update_cost_s.append(time.perf_counter() - t0)
        return changes.occupied

    def _track_return(self, sample: PerceivedSample) -> tuple[ObstacleReturn, int, bool] | None:
        """The sample's return associated with the tracker (the one of
        :mod:`sna.avoidance.detection`): ``(return, track id, new track)``, None without a
        return. One object is one track, however many replans it causes."""
        ret = perceive_return(sample, self.config.detection)
        if ret is None:  # no return: where space is free, for the association
            self._tracks = observe_free_ray(self._tracks, sample, self.config.detection)
            return None
        self._tracks, index, new = associate(
            self._tracks, ret, self.config.detection, self._next_track_id
        )
        self._next_track_id += int(new)
        return ret, self._tracks[index].id, new

    def _forget_tracks(self, aircraft: AircraftState) -> None:
        """Tracks whose last return is ``track_memory_s`` old are dropped (once a second)."""
        if aircraft.t_s < self._next_forget_s:
            return
        self._next_forget_s = aircraft.t_s + 1.0
        keep = aircraft.t_s - self.config.track_memory_s
        self._tracks = tuple(tr for tr in self._tracks if tr.last_t_s >= keep)

    def note_trigger(self, ret: ObstacleReturn, track_id: int, aircraft: AircraftState) -> None:
        if self._trigger is None:
            cp = self.reference.closest_point((aircraft.east_m, aircraft.north_m), self._ref_hint)
            self._ref_hint = cp
            self._trigger = _Trigger(
                ret.t_s,
                ret.distance_m,
                ret.hit_enu_m,
                (aircraft.east_m, aircraft.north_m, aircraft.up_m),
                cp.curvature_1pm,
                track_id,
            )
        if track_id not in self._ta_tracks:  # one TA per object
            self._pending_events.append(Advisory(ret.t_s, AdvisoryLevel.TA, ret.distance_m))
            self._ta_tracks.add(track_id)
        self._due = True

    def close_record(self, t_s: float) -> None:
        if self._record is None:
            return
        t0, category, side, drift_deg = self._record
        self._pending_events.append(
            Manoeuvre(t0, t_s, ManoeuvreKind.REPLAN, category, side, drift_deg)
        )
        self._record = None
        self._junction_s_m = math.nan

    def _side(self, aircraft: AircraftState) -> str | None:
        """The preferred side of a replan by the curvature rule (None: either side)."""
        cfg = self.config
        if not cfg.side_by_curvature:
            return None
        cp = self.reference.closest_point((aircraft.east_m, aircraft.north_m), self._ref_hint)
        self._ref_hint = cp
        kappa = cp.curvature_1pm
        if abs(kappa) < cfg.kappa_threshold_1pm:
            return cfg.default_side.value
        return Direction.RIGHT.value if kappa > 0.0 else Direction.LEFT.value

    def replan_now(self, aircraft: AircraftState, side: str | None) -> ReplanResult:
        t0 = time.perf_counter()
        result = replan(
            self.edt.distance_cells(),
            self.spec,
            aircraft,
            self.reference,
            params=self.config.replan,
            prefer_side=side,
        )
        self.replan_cost_s.append(time.perf_counter() - t0)
        self.last_replan = result
        return result

    def accept_replan(
        self,
        result: ReplanResult,
        aircraft: AircraftState,
        *,
        detection: bool,
        distance_m: float = math.nan,
        category: Category | None = None,
    ) -> BezierPath:
        """Install a found replan: events, record, the new current path."""
        assert result.path is not None
        t = aircraft.t_s
        side = Direction.LEFT if result.max_offset_m > 0.0 else Direction.RIGHT
        trig = self._trigger
        if trig is not None:
            category = self.config.table.classify(trig.distance_m)
        self.close_record(t)
        if detection and trig is not None and category is not None:
            self._pending_events.append(
                Detection(
                    trig.t_s,
                    trig.distance_m,
                    category,
                    side,
                    trig.kappa_1pm,
                    trig.position_enu_m,
                    trig.hit_enu_m,
                    trig.track_id,
                    math.inf,
                    False,
                )
            )
        distance = trig.distance_m if trig is not None else distance_m
        self._pending_events.append(Advisory(t, AdvisoryLevel.RA, distance))
        # the record's angle: that of a symmetric detour with the same offset and length
        drift_deg = math.degrees(math.atan2(abs(result.max_offset_m), result.junction_s_m / 2.0))
        self._record = (t, category, side, drift_deg)
        self._junction_s_m = result.junction_s_m
        self.set_path(result.path)
        self._trigger = None
        self._due = False
        self.replans += 1
        return result.path

    # ------------------------------------------------------------------------- offline
    def plan_offline(self, known_occupied_cells: NDArray[np.generic]) -> BezierPath:
        """Load known obstacles (bool matrix of ``spec.shape`` ``[row=north, col=east]`` or
        ``(k, 2)`` cells ``(iy, ix)``) as saturated map cells and replan the reference path
        around them before take-off: each conflict of the path gets a detour that starts
        ``offline_back_m`` before it (farther back when that point is blocked), spliced in
        exactly (de Casteljau). Returns the planned path (also :attr:`initial_path`). A conflict
        no detour can clear is logged and left in the path."""
        known = np.asarray(known_occupied_cells)
        if known.dtype == np.bool_ and known.shape == self.spec.shape:
            matrix = known
        else:
            cells = known.astype(np.int64).reshape(-1, 2)
            if not self.spec.inside(cells).all():
                raise InputError("prior_occupied: cells outside the map")
            matrix = np.zeros(self.spec.shape, dtype=bool)
            matrix[cells[:, 0], cells[:, 1]] = True
        grid = OccupancyGrid.from_obstacle_matrix(
            matrix, self.spec.origin_enu_m, self.spec.cell_m, self.config.occupancy
        )
        if self.update_cost_s:
            raise InputError("plan_offline: the known obstacles must be loaded before take-off")
        self.grid = grid
        self.edt = IncrementalEDT.for_grid(
            self.spec, self._edt_saturation_m, self.grid.occupied.copy()
        )
        path = self.original
        speed = self.config.replan.speed_mps
        s_done = 0.0
        for _ in range(self.config.max_offline_detours):
            s_conf = self.path_conflict(path, s_done)
            if s_conf is None:
                break
            result = None
            for factor in (1.0, 1.5, 2.0, 3.0):
                s_start = max(s_conf - factor * self.config.offline_back_m, 0.0)
                state = _state_at(path, s_start, 0.0, speed)
                result = replan(
                    self.edt.distance_cells(),
                    self.spec,
                    state,
                    path,
                    params=self.config.replan,
                    prefer_side=self._side(state),
                )
                if result.found or s_start == 0.0:
                    break
            if result is None or not result.found or result.path is None:
                _log.warning(
                    "offline plan: no detour for the conflict at s = %.0f m (%s)",
                    s_conf,
                    "none" if result is None else result.status.value,
                )
                self.replan_failures += 1
                s_done = s_conf + self.spec.cell_m
                continue
            if s_start > 1e-6:
                head = head_control_points(path, s_start)
                path = BezierPath(np.vstack((head, result.path.control_points[1:])))
                s_done = s_start + result.junction_s_m
            else:
                path = result.path
                s_done = result.junction_s_m
            self.replans += 1
        self.reference = path
        self._ref_hint = None
        if path is not self.original:
            self._pending_path = path
        self.set_path(path)
        return path

    # ------------------------------------------------------------------------- Strategy
    # ------------------------------------------------- what the combined strategy uses
    def take_pending_path(self) -> BezierPath | None:
        """The path queued for the follower (the offline plan at start), handed over once."""
        path, self._pending_path = self._pending_path, None
        return path

    def take_events(self) -> tuple[Event, ...]:
        """The events queued since the last call, handed over once."""
        events = tuple(self._pending_events)
        self._pending_events.clear()
        return events

    @property
    def detour_active(self) -> bool:
        """True while a replanned detour is being flown (its record is open)."""
        return self._record is not None

    def cancel_detour(self, t_s: float) -> None:
        """Close the detour record at ``t_s`` and drop a pending replan trigger (another part
        takes the lateral control)."""
        self.close_record(t_s)
        self._due = False
        self._trigger = None

    def note_track_noticed(
        self, ret: ObstacleReturn, track_id: int, aircraft: AircraftState
    ) -> None:
        """A return of ``track_id`` whose TA was given elsewhere: remember it and trigger a
        replan on it."""
        self._ta_tracks.add(track_id)
        self.note_trigger(ret, track_id, aircraft)

    def replan_allowed(self, t_s: float) -> bool:
        """True when the rate limit of replans allows one at ``t_s``."""
        return t_s >= self._next_replan_s

    def replan_for_handover(
        self, aircraft: AircraftState, side: str | None
    ) -> tuple[ReplanResult, float]:
        """Replan now from ``aircraft`` (on ``side`` when the config picks the side by the
        path's curvature): the result and the distance to the first conflict on the reference
        path (NaN without one). Starts the replan rate limit; counts a failure."""
        cp = self.reference.closest_point((aircraft.east_m, aircraft.north_m), self._ref_hint)
        self._ref_hint = cp
        s_conf = self.path_conflict(self.reference, cp.s_m, self.config.conflict_horizon_m)
        distance = math.nan if s_conf is None else s_conf - cp.s_m
        self._next_replan_s = aircraft.t_s + self.config.min_replan_interval_s
        result = self.replan_now(aircraft, side if self.config.side_by_curvature else None)
        if not result.found:
            self.replan_failures += 1
        return result, distance

    def on_sample(self, sample: PerceivedSample, aircraft: AircraftState) -> None:
        """Map the perceived sample; a newly occupied cell near the path ahead makes a replan
        due (and raises a TA)."""
        new = self.map_sample(sample)
        tracked = self._track_return(sample)
        if (
            tracked is not None
            and new.shape[0]
            and self.near_path_ahead(self.spec.centers_enu_m(new))
        ):
            self.note_trigger(tracked[0], tracked[1], aircraft)

    def track(self, aircraft: AircraftState) -> None:
        cp = self.path.closest_point((aircraft.east_m, aircraft.north_m), self._hint)
        self._hint = cp
        self._s_a = cp.s_m
        if self._record is not None and cp.s_m >= self._junction_s_m:
            self.close_record(aircraft.t_s)

    def due_replan(self, aircraft: AircraftState) -> BezierPath | None:
        """Rate-limited replan when one is due and the path ahead still conflicts."""
        if not self._due or aircraft.t_s < self._next_replan_s:
            return None
        s_conf = self.path_conflict(self.path, self._s_a, self.config.conflict_horizon_m)
        if s_conf is None:  # the cells were freed again
            self._due = False
            self._trigger = None
            return None
        self._next_replan_s = aircraft.t_s + self.config.min_replan_interval_s
        result = self.replan_now(aircraft, self._side(aircraft))
        if not result.found:
            self.replan_failures += 1
            _log.debug("replan at t = %.2f s failed: %s", aircraft.t_s, result.status.value)
            return None
        return self.accept_replan(result, aircraft, detection=True)

    def update(self, aircraft: AircraftState) -> Decision:
        """Track the aircraft on the current path, close a passed replan record, replan when
        due (at most once per ``min_replan_interval_s``)."""
        self.track(aircraft)
        self._forget_tracks(aircraft)
        path = self._pending_path
        self._pending_path = None
        new = self.due_replan(aircraft)
        if new is not None:
            path = new
        events = tuple(self._pending_events)
        self._pending_events.clear()
        return Decision(path, 0.0, events)

    def finish(self, t_s: float) -> tuple[Event, ...]:
        """Close the open replan record at ``t_s``."""
        self.close_record(t_s)
        events = tuple(self._pending_events)
        self._pending_events.clear()
        return events


class _Mode(StrEnum):
    ADAPTED = "adapted"
    MAP = "map"


class CombinedStrategy(BaseStrategy):
    """Strategy ``combined``: the Table 2 drift first, then the replanned path once the map
    holds the obstacle (see the module docstring). ``adapted_config`` and ``map_config``
    configure the two parts; ``prior_occupied`` as for :class:`DistanceTransformStrategy`."""

    def __init__(
        self,
        original_path: BezierPath,
        spec: GridSpec,
        adapted_config: AdaptedPathConfig | None = None,
        map_config: MapStrategyConfig | None = None,
        *,
        prior_occupied: NDArray[np.generic] | None = None,
    ) -> None:
        self.map = DistanceTransformStrategy(
            original_path, spec, map_config, prior_occupied=prior_occupied
        )
        self.adapted = AdaptedPathStrategy(self.map.reference, adapted_config)
        self.mode = _Mode.ADAPTED
        self.handovers = 0
        self._drift_since_s = math.nan
        self._pending_path: BezierPath | None = self.map.take_pending_path()

    @property
    def initial_path(self) -> BezierPath:
        """The path to fly from the start (the offline plan, or the original)."""
        return self.map.initial_path

    @property
    def update_cost_s(self) -> list[float]:
        """Wall time of each map update: statistics only (see the module docstring)."""
        return self.map.update_cost_s

    @property
    def map_updates(self) -> int:
        """Samples that flipped at least one map cell."""
        return self.map.map_updates

    def danger_map(self) -> tuple[NDArray[np.float64], tuple[float, float], float] | None:
        """The normalized danger map (see :meth:`DistanceTransformStrategy.danger_map`)."""
        return self.map.danger_map()

    def on_sample(self, sample: PerceivedSample, aircraft: AircraftState) -> None:
        """Map the sample, then let the adapted manager classify it (a drift on a return that
        the flown replanned path already clears is suppressed)."""
        new = self.map.map_sample(sample)
        before = self.adapted.state
        self.adapted.on_sample(sample, aircraft)
        if sample.range_m is None:
            return  # no return: only the tracker's free space, and a miss never occupies a cell
        after = self.adapted.state
        drift = after.pending_path is not None and after.pending_path is not before.pending_path
        if self.mode is _Mode.MAP:
            if drift:
                ret = perceive_return(sample, self.map.config.detection)
                hit = None if ret is None else np.array([ret.hit_enu_m[:2]])
                if hit is not None and self.map.near_path_ahead(hit, self.map.config.threat_m):
                    # a threat to the flown path: the immediate drift takes over again
                    self.map.cancel_detour(aircraft.t_s)
                    self.mode = _Mode.ADAPTED
                else:
                    self.adapted.state = self._suppressed(before, after)
            elif new.shape[0] and self.map.near_path_ahead(self.map.spec.centers_enu_m(new)):
                ret = perceive_return(sample, self.map.config.detection)
                track_id = next((tr.id for tr in after.tracks if tr.last_t_s == sample.t_s), None)
                if ret is not None and track_id is not None:
                    # the adapted manager's track (one tracker): it gave the TA already
                    self.map.note_track_noticed(ret, track_id, aircraft)

    @staticmethod
    def _suppressed(before: AvoidanceState, after: AvoidanceState) -> AvoidanceState:
        """``after`` without its new lateral decision: the tracks and the TA / PULL_UP
        advisories stay, the drift, its RA and its detection go."""
        new_events = after.pending_events[len(before.pending_events) :]
        keep = tuple(
            e for e in new_events if isinstance(e, Advisory) and e.level is not AdvisoryLevel.RA
        )
        return replace(
            before,
            tracks=after.tracks,
            next_track_id=after.next_track_id,
            original_hint=after.original_hint,
            altitude_target_m=after.altitude_target_m,
            last_warning_s=after.last_warning_s,
            climb_start_s=after.climb_start_s,
            pending_events=before.pending_events + keep,
        )

    def _handover(self, aircraft: AircraftState) -> BezierPath | None:
        """While the adapted manager drifts: replan (rate-limited) once the drift episode is
        ``handover_delay_s`` old. The episode starts with the first drift from nominal flight or
        a rejoin; the further turns out and escalations within it do not restart it."""
        m = self.map
        st = self.adapted.state
        if st.phase is not Phase.DRIFT:
            self._drift_since_s = math.nan
            return None
        if math.isnan(self._drift_since_s):
            self._drift_since_s = st.record_start_s
        if not m.replan_allowed(aircraft.t_s):
            return None
        early = aircraft.t_s < self._drift_since_s + m.config.handover_delay_s
        if early and not st.replan_requested:  # a drift that cannot clear replans at once
            return None
        side = None if st.side is None else st.side.value
        result, distance = m.replan_for_handover(aircraft, side)
        if not result.found:
            return None
        # close the drift record, hand the lateral control to the map
        events = list(st.pending_events)
        if not math.isnan(st.record_start_s) and st.category is not None and st.side is not None:
            events.append(
                Manoeuvre(
                    st.record_start_s,
                    aircraft.t_s,
                    ManoeuvreKind.DRIFT,
                    st.category,
                    st.side,
                    math.degrees(st.drift_rad),
                )
            )
        path = m.accept_replan(
            result, aircraft, detection=False, distance_m=distance, category=st.category
        )
        self.adapted.state = replace(
            st,
            phase=Phase.NOMINAL,
            path=path,
            path_hint=None,
            manoeuvre_tracks=frozenset(),
            category=None,
            side=None,
            record_start_s=math.nan,
            junction_s_m=math.nan,
            pending_path=None,
            pending_events=tuple(events),
        )
        self.mode = _Mode.MAP
        self.handovers += 1
        self._drift_since_s = math.nan
        return path

    def update(self, aircraft: AircraftState) -> Decision:
        """The adapted manager's decision (drift, rejoin, climb), overridden by a handover to
        the replanned path or by a map replan while the map is in charge."""
        m = self.map
        path = self._pending_path
        self._pending_path = None
        if self.mode is _Mode.ADAPTED:
            new = self._handover(aircraft)
            out = self.adapted.update(aircraft)
            if new is not None:
                path = new
            elif out.path is not None:
                path = out.path
                m.set_path(out.path)
            m.track(aircraft)
        else:
            out = self.adapted.update(aircraft)
            m.track(aircraft)
            new = m.due_replan(aircraft)
            if new is not None:
                path = new
            elif not m.detour_active:
                # the replanned detour is passed: the adapted manager flies the rest
                self.mode = _Mode.ADAPTED
        events = out.events + m.take_events()
        return tuple.__new__(Decision, (path, out.altitude_offset_m, events))  # no keyword handling

    def finish(self, t_s: float) -> tuple[Event, ...]:
        """Close the open records of both parts at ``t_s``."""
        return self.adapted.finish(t_s) + self.map.finish(t_s)


# ------------------------------------------------------------------ the registry's factories


def map_grid(context: BuildContext) -> tuple[GridSpec, NDArray[np.generic] | None]:
    """The mission grid and the known-obstacle cells for offline planning (the scenario's
    ``map.obstacle_matrix``, or the obstacles flagged ``known`` rasterized; None when there are
    none). A matrix that does not load is a :class:`ScenarioError` naming the field."""
    from sna.mapping.occupancy import load_obstacle_matrix

    loaded = context.loaded
    spec = loaded.scenario.map
    if spec.obstacle_matrix is not None:
        matrix_path = Path(spec.obstacle_matrix)
        if not matrix_path.is_absolute():
            matrix_path = loaded.path.parent / matrix_path
        try:
            prior = load_obstacle_matrix(matrix_path)
        except InputError as error:
            raise ScenarioError(f"{loaded.path}: map.obstacle_matrix: {error}") from None
        ny, nx = prior.shape
        x0, y0 = spec.matrix_origin_en_m
        grid = GridSpec.from_area(x0, y0, x0 + nx * spec.cell_m, y0 + ny * spec.cell_m, spec.cell_m)
        return grid, prior
    grid = mission_grid(context.path, spec.cell_m, spec.margin_m)
    if not any(o.known for o in context.world.obstacles):
        return grid, None
    flight_up_m = loaded.scenario.path.alt_msl_m - loaded.scenario.origin.alt_msl_m
    return grid, known_obstacle_matrix(context.world, grid, flight_up_m)


def check_map(context: BuildContext) -> None:
    """Before a flight: the map's grid and obstacle matrix load."""
    map_grid(context)


def _map_config(context: BuildContext) -> MapStrategyConfig:
    scenario = context.scenario
    spec = scenario.avoidance
    return MapStrategyConfig(
        replan=ReplanParams(
            clearance_m=spec.clearance_m,
            saturation_m=scenario.map.saturation_m,
            danger_weight=scenario.map.danger_weight,
            speed_mps=scenario.path.airspeed_mps,
            bank_limit_rad=scenario.autopilot.bank_limit_rad,
        ),
        table=adapted_path_config(scenario).table,
        kappa_threshold_1pm=spec.kappa_threshold_1pm,
        default_side=Direction(spec.default_side),
    )


def build_distance_transform(context: BuildContext) -> DistanceTransformStrategy:
    """The registry's factory of strategy ``distance_transform``."""
    grid, prior = map_grid(context)
    return DistanceTransformStrategy(context.path, grid, _map_config(context), prior_occupied=prior)


def build_combined(context: BuildContext) -> CombinedStrategy:
    """The registry's factory of strategy ``combined``."""
    grid, prior = map_grid(context)
    adapted = adapted_path_config(context.scenario)
    return CombinedStrategy(context.path, grid, adapted, _map_config(context), prior_occupied=prior)
