"""Terrain avoidance with an on-board terrain database, TAWS-like (issue 14, item 2).

The laser's first returns from a slope look like an obstacle ahead, and a climb held for a
fixed time runs out on the slope. With the terrain known on board (as a TAWS carries its
database: prior knowledge, like the obstacles flagged ``known``), terrain is told from
obstacles and the vertical manoeuvre follows the terrain itself:

- Returns: a laser return whose hit point lies within ``return_tolerance_m`` above the
  database's surface (terrain or ground) is terrain; it never reaches the lateral strategy, so
  terrain never causes a sideways drift. Everything else (a tree, a mast standing on the
  slope) goes to the strategy as before.
- Climb: every ``update_s`` the guard samples the database along the path being flown, from
  ``behind_m`` behind the aircraft to ``lookahead_m`` ahead, across a corridor of
  ``corridor_half_width_m`` each side. With ``need(s) = terrain(s) + clearance_m - mission
  height`` the altitude offset the climb must hold NOW is

      offset = max over s of  need(s) - gamma_plan * max(s - s_aircraft, 0)

  (``gamma_plan = plan_climb_rate_mps / groundspeed``): the lowest altitude from which a climb
  at the planned rate still clears every point ahead by ``clearance_m``. It rises at most at
  ``climb_performance_mps``, falls at ``descent_rate_mps``, and is held as long as terrain
  ahead needs it, not for a fixed time: past the crest it follows the falling terrain down.
- Climb performance (stated): the P 200 at 20 m/s with full throttle climbs steadily at
  4.2 m/s (12 deg, 5 kg) to 4.7 m/s (13.5 deg, 4.5 kg); 3.8 / 3.4 m/s at 22 m/s (JSBSim trims;
  the kinematic twin's ``climb_max_mps`` = 4.19 m/s). The guard plans with 3 m/s
  (``plan_climb_rate_mps``) and judges feasibility with 3.8 m/s (``climb_performance_mps``).
- Turn-away: when even ``climb_performance_mps`` from the present altitude cannot clear some
  point ahead (``need(s) - offset_now > gamma_perf (s - s_aircraft) + feasibility_margin_m``),
  or the need exceeds ``max_offset_m``, the guard turns away instead: a reversal on a
  ``turn_radius_m`` semicircle to the right and back along the reciprocal of the present
  course (the mission is given up; the climb target keeps being held along the new path).

Events: a ``PULL_UP`` advisory when a climb starts (range: the distance along the path to the
point that needs it), a ``climb`` manoeuvre record when the offset is back to zero, a
``turn_away`` record when the guard turns away (``direction`` right).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from sna.avoidance.adapted_path import Advisory, Event, Manoeuvre, ManoeuvreKind
from sna.avoidance.categories import AdvisoryLevel, Direction
from sna.dynamics.interface import AircraftState
from sna.errors import InputError
from sna.paths.bezier import BezierPath
from sna.sensing.laser import PerceivedSample
from sna.world.shapes import World

if TYPE_CHECKING:
    from sna.avoidance.strategy import DangerMap, Strategy

__all__ = [
    "TerrainDatabase",
    "TerrainGuard",
    "TerrainGuardConfig",
    "TerrainGuardedStrategy",
    "TerrainHeights",
    "turn_away_path",
]


class TerrainHeights(Protocol):
    """What the guard reads terrain from: a database, or the terrain remembered from returns
    (:class:`sna.avoidance.terrain_returns.TerrainMemory`)."""

    def heights_m(self, east_m: np.ndarray, north_m: np.ndarray) -> np.ndarray: ...

    def height_m(self, east_m: float, north_m: float) -> float: ...


class TerrainDatabase:
    """The on-board terrain: the surface height (ENU up, m) of the world's terrain and ground
    plane, whichever is higher; ``-inf`` where neither is known."""

    __slots__ = ("_ground_m", "_terrain")

    def __init__(self, world: World) -> None:
        self._terrain = world.terrain
        self._ground_m = -math.inf if world.ground is None else world.ground.height_m

    @property
    def empty(self) -> bool:
        """True when the world has neither terrain nor ground."""
        return self._terrain is None and self._ground_m == -math.inf

    def heights_m(self, east_m: np.ndarray, north_m: np.ndarray) -> np.ndarray:
        """Surface heights at the points (arrays of one shape)."""
        ground = np.full(np.shape(east_m), self._ground_m)
        if self._terrain is None:
            return ground
        terrain = self._terrain.heights_at(east_m, north_m)
        return np.fmax(ground, terrain)  # NaN (off the terrain's footprint) gives the ground

    def height_m(self, east_m: float, north_m: float) -> float:
        """Surface height at one point."""
        return float(self.heights_m(np.array([east_m]), np.array([north_m]))[0])


@dataclass(frozen=True, slots=True)
class TerrainGuardConfig:
    """Tuning of the terrain guard (SI units; module docstring)."""

    clearance_m: float = 30.0
    corridor_half_width_m: float = 20.0
    lookahead_m: float = 1200.0
    behind_m: float = 40.0
    step_m: float = 10.0
    plan_climb_rate_mps: float = 3.0
    climb_performance_mps: float = 3.8
    descent_rate_mps: float = 2.0
    max_offset_m: float = 150.0
    feasibility_margin_m: float = 5.0
    return_tolerance_m: float = 3.0
    turn_radius_m: float = 80.0
    update_s: float = 0.2

    def __post_init__(self) -> None:
        for name in self.__slots__:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f"terrain guard {name}: must be > 0, got {value!r}")
        if self.plan_climb_rate_mps > self.climb_performance_mps:
            raise InputError("terrain guard plan_climb_rate_mps: must be <= climb_performance")


def turn_away_path(
    position_en_m: tuple[float, float],
    course_rad: float,
    radius_m: float,
    side: Direction = Direction.RIGHT,
    back_m: float = 3000.0,
) -> BezierPath:
    """A reversal to ``side`` starting at once: a semicircle of ``radius_m`` (it reaches
    ``radius_m`` ahead), then back along the reciprocal course for ``back_m`` (ENU metres,
    course clockwise from north).

    Built from its control points: two quarter-circle cubics (legs ``0.5523 radius``, radial
    error below 0.03 %) and a straight; an interpolating spline through points on the circle
    and one 3 km away looped back and forth near the end of the semicircle."""
    t = np.array((math.sin(course_rad), math.cos(course_rad)))
    right = np.array((t[1], -t[0])) * (1.0 if side is Direction.RIGHT else -1.0)
    start = np.array(position_en_m, dtype=np.float64)
    centre = start + radius_m * right  # the turn starts at once: it reaches radius_m ahead
    top = centre + radius_m * t
    end = centre + radius_m * right
    leg = 4.0 / 3.0 * math.tan(math.pi / 8.0) * radius_m
    rows = [
        start,
        start + leg * t,
        top - leg * right,
        top,
        top + leg * right,
        end + leg * t,
        end,
        end - (back_m / 3.0) * t,
        end - (2.0 * back_m / 3.0) * t,
        end - back_m * t,
    ]
    return BezierPath(np.array(rows))


class TerrainGuard:
    """The guard's mutable state for one run (module docstring)."""

    __slots__ = (
        "_climb_start_s",
        "_last_s",
        "_last_t",
        "_need_range_m",
        "config",
        "database",
        "mission_up_m",
        "offset_m",
        "target_m",
        "turned_away",
    )

    def __init__(
        self, database: TerrainHeights, mission_up_m: float, config: TerrainGuardConfig
    ) -> None:
        self.database = database
        self.mission_up_m = float(mission_up_m)
        self.config = config
        self.offset_m = 0.0
        self.target_m = 0.0
        self.turned_away = False
        self._last_s = -math.inf
        self._last_t = math.nan
        self._climb_start_s = math.nan
        self._need_range_m = math.nan

    def is_terrain(self, sample: PerceivedSample) -> bool:
        """True when the sample's hit point lies on the database's surface (within the
        tolerance above it, or below it)."""
        r = sample.range_m
        if r is None:
            return False
        ox, oy, oz = sample.origin_enu_m
        dx, dy, dz = sample.direction_enu
        e, n, u = ox + r * dx, oy + r * dy, oz + r * dz
        return u <= self.database.height_m(e, n) + self.config.return_tolerance_m

    def _profile(self, aircraft: AircraftState, path: BezierPath) -> tuple[np.ndarray, np.ndarray]:
        """(distance ahead of the aircraft along ``path`` (m), need (m)) at the samples."""
        c = self.config
        s_ac = path.closest_point((aircraft.east_m, aircraft.north_m)).s_m
        s = np.arange(s_ac - c.behind_m, s_ac + c.lookahead_m + 0.5 * c.step_m, c.step_m)
        inside = np.clip(s, 0.0, path.length_m)
        pos = path.position(inside)
        tan = path.tangent(inside)
        beyond = (s - inside)[:, None]
        pos = pos + beyond * tan  # the end tangents extend the path (as the follower does)
        normal = np.column_stack((-tan[:, 1], tan[:, 0]))
        heights = np.max(
            [
                self.database.heights_m(p[:, 0], p[:, 1])
                for p in (
                    pos,
                    pos + c.corridor_half_width_m * normal,
                    pos - c.corridor_half_width_m * normal,
                )
            ],
            axis=0,
        )
        return s - s_ac, heights + c.clearance_m - self.mission_up_m

    def _turn_away(
        self, aircraft: AircraftState, now_m: float, vg: float
    ) -> tuple[Direction, BezierPath]:
        """The reversal (right or left) whose terrain is the easier to clear: the smaller
        largest shortfall of the climb performance along it."""
        gamma = self.config.climb_performance_mps / vg
        best: tuple[float, Direction, BezierPath] | None = None
        for side in (Direction.RIGHT, Direction.LEFT):
            path = turn_away_path(
                (aircraft.east_m, aircraft.north_m),
                aircraft.course_rad,
                self.config.turn_radius_m,
                side,
            )
            ahead, need = self._profile(aircraft, path)
            short = float(np.max(need - now_m - gamma * np.maximum(ahead, 0.0)))
            if best is None or short < best[0]:
                best = (short, side, path)
        assert best is not None
        return best[1], best[2]

    def update(
        self, aircraft: AircraftState, path: BezierPath
    ) -> tuple[float, BezierPath | None, tuple[Event, ...]]:
        """``(altitude offset (m), a turn-away path or None, events)`` at the aircraft's state
        while it follows ``path``."""
        c = self.config
        t = aircraft.t_s
        events: list[Event] = []
        turn: BezierPath | None = None
        dt = t - self._last_s
        if dt >= c.update_s - 1e-9:
            self._last_s = t
            ahead, need = self._profile(aircraft, path)
            vg = max(aircraft.groundspeed_mps, 5.0)
            gone = np.maximum(ahead, 0.0)
            required = need - (c.plan_climb_rate_mps / vg) * gone
            k = int(np.argmax(required))
            self.target_m = min(max(float(required[k]), 0.0), c.max_offset_m)
            now_m = aircraft.up_m - self.mission_up_m
            short = need - now_m - (c.climb_performance_mps / vg) * gone
            if not self.turned_away and (
                float(np.max(short)) > c.feasibility_margin_m
                or float(np.max(need)) > c.max_offset_m
            ):
                self.turned_away = True
                side, turn = self._turn_away(aircraft, now_m, vg)
                events.append(Manoeuvre(t, t, ManoeuvreKind.TURN_AWAY, None, side, 0.0))
            if self.target_m > 0.0 and math.isnan(self._climb_start_s):
                self._climb_start_s = t
                events.append(Advisory(t, AdvisoryLevel.PULL_UP, float(max(ahead[k], 0.0))))
        step = 0.0 if math.isnan(self._last_t) else max(t - self._last_t, 0.0)
        self._last_t = t
        if self.offset_m < self.target_m:
            self.offset_m = min(self.target_m, self.offset_m + c.climb_performance_mps * step)
        elif self.offset_m > self.target_m:
            self.offset_m = max(self.target_m, self.offset_m - c.descent_rate_mps * step)
        if self.offset_m == 0.0 and self.target_m == 0.0 and not math.isnan(self._climb_start_s):
            start, self._climb_start_s = self._climb_start_s, math.nan
            events.append(Manoeuvre(start, t, ManoeuvreKind.CLIMB, None, Direction.UP, 0.0))
        return self.offset_m, turn, tuple(events)

    def finish(self, t_s: float) -> tuple[Event, ...]:
        """Close an open climb record at ``t_s``."""
        if math.isnan(self._climb_start_s):
            return ()
        start, self._climb_start_s = self._climb_start_s, math.nan
        return (Manoeuvre(start, t_s, ManoeuvreKind.CLIMB, None, Direction.UP, 0.0),)


class TerrainGuardedStrategy:
    """A lateral strategy with the terrain guard on top: terrain returns never reach it, its
    altitude offset is raised to the guard's, and once the guard turns away its paths are
    ignored (the turn-away is flown). Its offline plan and its map are the inner strategy's
    (through the :class:`~sna.avoidance.strategy.Strategy` protocol's public members)."""

    def __init__(self, inner: Strategy, guard: TerrainGuard, path: BezierPath) -> None:
        self.inner = inner
        self.guard = guard
        self.path = inner.initial_path or path

    @property
    def initial_path(self) -> BezierPath | None:
        return self.inner.initial_path

    @property
    def map_updates(self) -> int:
        return self.inner.map_updates

    def danger_map(self) -> DangerMap | None:
        return self.inner.danger_map()

    def on_sample(self, sample: PerceivedSample, aircraft: AircraftState) -> None:
        """Terrain returns stop here; the others go to the inner strategy."""
        if not self.guard.is_terrain(sample):
            self.inner.on_sample(sample, aircraft)

    def update(self, aircraft: AircraftState) -> Any:
        """The inner decision, with the guard's altitude offset and turn-away."""
        from sna.avoidance.strategy import Decision

        decision = self.inner.update(aircraft)
        new_path = None if self.guard.turned_away else decision.path
        if new_path is not None:
            self.path = new_path
        offset, turn, events = self.guard.update(aircraft, self.path)
        if turn is not None:
            self.path = new_path = turn
        return Decision(new_path, max(decision.altitude_offset_m, offset), decision.events + events)

    def finish(self, t_s: float) -> tuple[Event, ...]:
        """Close the inner strategy's and the guard's open records."""
        return tuple(self.inner.finish(t_s)) + self.guard.finish(t_s)
