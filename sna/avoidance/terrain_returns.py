"""Terrain told from obstacles by the returns' geometry, without a terrain database (issue 14,
item 2).

With no terrain known on board, only the aircraft's own state and the laser returns (beam
origin, direction, measured range: never the ray caster's truth of what was hit) can tell a
ridge from a tower. A single beam fixed along the nose cannot tell them apart in level flight:
flying at constant height towards a slope or a wall, the hit point stands still in both cases.
What tells them apart is beam motion:

- Vertical (the probe): pitched up, the beam climbs a wall at one horizontal distance but runs
  UP a slope, the hit point moving away as it rises (``da/du = 1 / tan(slope)``). So an
  unexplained surface ahead is taken for terrain until its returns say otherwise: the climb
  over it starts at its first return (GPWS's "when in doubt, climb", the safe answer for a slope
  and a few metres for a tower), and once the returns span ``probe_span_m`` in height the
  least-squares ``da/du`` of the hit points (``a`` the horizontal distance along the first line
  of sight, ``u`` the height) decides: a surface inclined less than ``max_inclination_rad`` is
  terrain, a steeper one (a mast, a wall, a building) an obstacle.
- Lateral (the scan weave): a surface whose returns spread wider than ``wide_m`` across the line
  of sight is terrain; a narrow one loses its returns as the beam swings off it. A surface
  whose returns stop while the beam's azimuth moved by more than ``lost_azimuth_rad`` is an
  obstacle the beam swung off; one whose returns stop while the beam only rose lies below the
  beam now: terrain (a low crest), cleared vertically.

An obstacle's returns (those buffered while it was undecided, then all later ones) go to the
lateral strategy, which avoids it sideways as before; terrain returns never reach it.

Terrain memory: the hit points of terrain (and, while undecided, of the surfaces being probed)
are kept on a grid of ``cell_m`` cells, each holding the highest return seen in it (and in its
eight neighbours: the corridor of the beam's line). The terrain guard of
:mod:`sna.avoidance.terrain` reads it as it reads a database: the climb target is the highest
remembered return ahead along the path plus the clearance, held until the aircraft is past it,
and the feasibility test is the guard's (the stated climb performance against the remembered
terrain; turn away when it cannot be cleared). Here the guard plans with an immediate climb
(``plan_climb_rate_mps`` near zero): the memory is a lower bound of the terrain, whose higher
parts the beam sees only while the aircraft climbs.

The memory is a lower bound of the terrain: the hits stop below the crest (the beam runs out of
range up the slope, or climbs over it), and a level beam never sees the terrain just below the
flight level. So the guard is pessimistic here (:class:`ReturnsTerrainConfig`): its clearance
holds an allowance for the unseen rise (``unseen_rise_m``), the climb is held until the highest
return is a laser range behind (``hold_behind_m``), it turns away with almost no margin for the
altitude loop's lag (``feasibility_margin_m``), on the tightest reversal the bank limit allows,
and it holds the climb offset through the reversal (``reversal_rad``). With no lateral sight the
reversal's side is the guard's tie (right): towards the nearer side of an oblique ridge it keeps
less clearance (measured: 15.0 and 18.8 m for two ridges of the tested family, 4.7 m when
starting 163 m from the slope).

What physics allows (measured in ``tests/sim/test_terrain.py``): the 360 m laser first ranges a
slope where it crosses the flight level, 360 m before that point; a crest ``H`` above the flight
level lies ``w sqrt(ln(crest / flight level))`` behind it (Gaussian ridge of half-width ``w``).
In a climb at the full rate the beam points along the flight path, so a return from the slope
while climbing at the full rate says that the flight path meets the terrain within 360 m:
infeasible, and the guard turns away.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, Any

import numpy as np

from sna.avoidance.terrain import TerrainGuard, TerrainGuardedStrategy
from sna.dynamics.interface import AircraftState
from sna.errors import InputError
from sna.paths.bezier import BezierPath
from sna.sensing.laser import PerceivedSample

if TYPE_CHECKING:
    from sna.avoidance.strategy import Strategy

__all__ = [
    "ReturnsTerrainConfig",
    "SurfaceKind",
    "TerrainFromReturnsStrategy",
    "TerrainMemory",
    "surface_kind",
]


class SurfaceKind(StrEnum):
    """What a surface seen by the beam is taken for."""

    PENDING = "pending"
    TERRAIN = "terrain"
    OBSTACLE = "obstacle"


@dataclass(frozen=True, slots=True)
class ReturnsTerrainConfig:
    """How returns are grouped into surfaces and the surfaces classified (SI units, radians;
    module docstring)."""

    cell_m: float = 10.0
    gate_m: float = 25.0
    """A return joins the surface whose latest hit lies this close (horizontally)."""
    probe_span_m: float = 4.0
    """Height span of a surface's hits before its inclination decides."""
    min_hits: int = 5
    max_inclination_rad: float = math.radians(60.0)
    """A surface inclined less than this is terrain (the family's slopes: at most 30 deg)."""
    wide_m: float = 30.0
    """A surface whose hits spread wider than this across the line of sight is terrain."""
    lost_after_s: float = 0.5
    lost_azimuth_rad: float = math.radians(0.5)
    max_pending_s: float = 4.0
    """An undecided surface is handed to the lateral strategy after this long (an obstacle)."""
    ground_height_m: float = 10.0
    """Hits at most this far above the ground reference (ENU up 0) are terrain (ground)."""
    depression_rad: float = math.radians(5.0)
    """A beam pointing down at least this much gives terrain returns (what lies below)."""
    forget_behind_m: float = 400.0
    unseen_rise_m: float = 15.0
    """Added to the terrain guard's clearance: the rise of the terrain the returns do not show
    yet (the hits stop below the crest: the beam runs out of range or climbs over it)."""
    hold_behind_m: float = 360.0
    """The climb is held until the highest return is this far behind (the laser's range: a
    level beam never sees the terrain just below the flight level ahead)."""
    feasibility_margin_m: float = 2.0
    """The guard's feasibility margin: turn away as soon as the climb the aircraft can fly
    leaves less than the clearance (plus the allowance) over a return."""
    reversal_rad: float = math.radians(150.0)
    """After a turn-away the climb offset is held (never lowered) until the course has turned
    this far: the terrain seen lies off the reversal's corridor, not behind it."""

    def __post_init__(self) -> None:
        for name in self.__slots__:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f"terrain from returns {name}: must be > 0, got {value!r}")


def surface_kind(
    hits: np.ndarray, los_en: tuple[float, float], config: ReturnsTerrainConfig
) -> SurfaceKind:
    """The kind of a surface from its hit points ``hits`` (rows east, north, up; ENU m) and
    the horizontal unit line of sight ``los_en`` of its first return: terrain when the hits
    spread wider than ``wide_m`` across the line of sight, or span ``probe_span_m`` in height
    with ``da/du`` (least squares, ``a`` along the line of sight) above
    ``1 / tan(max_inclination_rad)``; an obstacle when they span that height more steeply;
    else still pending."""
    if hits.shape[0] < config.min_hits:
        return SurfaceKind.PENDING
    le, ln = los_en
    along = hits[:, 0] * le + hits[:, 1] * ln
    across = -hits[:, 0] * ln + hits[:, 1] * le
    if float(np.ptp(across)) > config.wide_m:
        return SurfaceKind.TERRAIN
    up = hits[:, 2]
    if float(np.ptp(up)) < config.probe_span_m:
        return SurfaceKind.PENDING
    du = up - up.mean()
    slope = float(np.dot(du, along - along.mean()) / np.dot(du, du))  # da/du
    if slope > 1.0 / math.tan(config.max_inclination_rad):
        return SurfaceKind.TERRAIN
    return SurfaceKind.OBSTACLE


class TerrainMemory:
    """The terrain remembered from returns: per ``cell_m`` cell the highest hit seen in it or
    in a neighbouring cell (ENU up, m), ``-inf`` where nothing was seen. Offers the
    ``heights_m`` / ``height_m`` of :class:`~sna.avoidance.terrain.TerrainDatabase`, so the
    terrain guard reads it as a database; ``overlay`` holds the surfaces still being probed."""

    __slots__ = ("_cells", "cell_m", "overlay")

    def __init__(self, cell_m: float) -> None:
        self.cell_m = float(cell_m)
        self._cells: dict[tuple[int, int], float] = {}
        self.overlay: dict[tuple[int, int], float] = {}

    @property
    def empty(self) -> bool:
        """True while nothing is remembered."""
        return not self._cells and not self.overlay

    def add(self, east_m: float, north_m: float, up_m: float, overlay: bool = False) -> None:
        """Remember a hit (in the overlay: a surface still being probed)."""
        cells = self.overlay if overlay else self._cells
        i0, j0 = math.floor(east_m / self.cell_m), math.floor(north_m / self.cell_m)
        for i in (i0 - 1, i0, i0 + 1):
            for j in (j0 - 1, j0, j0 + 1):
                if cells.get((i, j), -math.inf) < up_m:
                    cells[(i, j)] = up_m

    def forget_behind(
        self, east_m: float, north_m: float, course_rad: float, behind_m: float
    ) -> None:
        """Drop the cells lying more than ``behind_m`` behind the position along the course."""
        te, tn = math.sin(course_rad), math.cos(course_rad)
        c = self.cell_m
        keep = {
            k: v
            for k, v in self._cells.items()
            if ((k[0] + 0.5) * c - east_m) * te + ((k[1] + 0.5) * c - north_m) * tn >= -behind_m
        }
        self._cells = keep

    def heights_m(self, east_m: np.ndarray, north_m: np.ndarray) -> np.ndarray:
        """Remembered heights at the points (arrays of one shape)."""
        e = np.asarray(east_m, dtype=np.float64)
        n = np.asarray(north_m, dtype=np.float64)
        out = np.full(e.shape, -math.inf)
        if self.empty:
            return out
        ii = np.floor(e / self.cell_m).astype(np.int64).ravel()
        jj = np.floor(n / self.cell_m).astype(np.int64).ravel()
        flat = out.reshape(-1)
        for k, key in enumerate(zip(ii.tolist(), jj.tolist(), strict=True)):
            h = max(self._cells.get(key, -math.inf), self.overlay.get(key, -math.inf))
            flat[k] = h
        return out

    def height_m(self, east_m: float, north_m: float) -> float:
        """Remembered height at one point."""
        return float(self.heights_m(np.array([east_m]), np.array([north_m]))[0])


class _Surface:
    """A surface being seen: its hits (t, east, north, up), the line of sight of its first
    return, its kind, and the returns buffered while it is undecided."""

    __slots__ = (
        "buffered",
        "first_t_s",
        "hits",
        "kind",
        "last_azimuth_rad",
        "last_t_s",
        "los",
        "on_track",
    )

    def __init__(self, t_s: float, los: tuple[float, float]) -> None:
        self.hits: list[tuple[float, float, float]] = []
        self.on_track: list[tuple[float, float]] = []
        """Each hit moved onto the aircraft's course line at the same distance ahead."""
        self.buffered: list[tuple[PerceivedSample, AircraftState]] = []
        self.kind = SurfaceKind.PENDING
        self.los = los
        self.first_t_s = t_s
        self.last_t_s = t_s
        self.last_azimuth_rad = math.atan2(los[0], los[1])


class TerrainFromReturnsStrategy(TerrainGuardedStrategy):
    """A lateral strategy under the terrain guard, the guard reading the terrain remembered
    from returns (:class:`TerrainMemory`) instead of a database; returns are told terrain or
    obstacle by their geometry (module docstring): terrain and undecided surfaces stay here,
    obstacles go to the inner strategy."""

    def __init__(
        self,
        inner: Strategy,
        guard: TerrainGuard,
        path: BezierPath,
        memory: TerrainMemory,
        config: ReturnsTerrainConfig,
    ) -> None:
        super().__init__(inner, guard, path)
        self.memory = memory
        self.config = config
        self._surfaces: list[_Surface] = []
        self._turn: tuple[float, float] | None = None
        """(course at the turn-away (rad), the offset held (m)) while the reversal is flown."""

    def on_sample(self, sample: PerceivedSample, aircraft: AircraftState) -> None:
        """Route one sample: to the terrain memory, to a surface being probed, or (an
        obstacle's, or no return) to the inner strategy."""
        dx, dy, dz = (float(c) for c in sample.direction_enu)
        self._resolve_lost(sample.t_s, math.atan2(dx, dy))
        r = sample.range_m
        if r is None:
            self.inner.on_sample(sample, aircraft)
            return
        ox, oy, oz = (float(c) for c in sample.origin_enu_m)
        e, n, u = ox + r * dx, oy + r * dy, oz + r * dz
        track = _on_track(e, n, aircraft)
        c = self.config
        if u <= c.ground_height_m or -dz >= math.sin(c.depression_rad):
            self._remember(e, n, u, track)
            return
        surface = self._nearest(e, n)
        if surface is None:
            h = math.hypot(dx, dy)
            surface = _Surface(sample.t_s, (dx / h, dy / h) if h > 1e-9 else (0.0, 1.0))
            self._surfaces.append(surface)
        surface.last_t_s = sample.t_s
        surface.last_azimuth_rad = math.atan2(dx, dy)
        surface.hits.append((e, n, u))
        surface.on_track.append(track)
        if surface.kind is SurfaceKind.TERRAIN:
            self._remember(e, n, u, track)
        elif surface.kind is SurfaceKind.OBSTACLE:
            self.inner.on_sample(sample, aircraft)
        else:
            surface.buffered.append((sample, aircraft))
            self._remember(e, n, u, track, overlay=True)
            kind = surface_kind(np.array(surface.hits), surface.los, c)
            if kind is SurfaceKind.PENDING and sample.t_s - surface.first_t_s > c.max_pending_s:
                kind = SurfaceKind.OBSTACLE
            if kind is not SurfaceKind.PENDING:
                self._decide(surface, kind)

    def update(self, aircraft: AircraftState) -> Any:
        """The guarded decision (the guard reads the memory); surfaces far behind forgotten."""
        c = self.config
        self._surfaces = [
            s
            for s in self._surfaces
            if s.kind is SurfaceKind.PENDING or _ahead_m(s.hits[-1], aircraft) > -c.forget_behind_m
        ]
        self.memory.forget_behind(
            aircraft.east_m, aircraft.north_m, aircraft.course_rad, c.forget_behind_m
        )
        turn = self._turn
        if turn is not None:
            if abs(math.remainder(aircraft.course_rad - turn[0], 2.0 * math.pi)) < c.reversal_rad:
                self.guard.offset_m = max(self.guard.offset_m, turn[1])
            else:
                self._turn = None
        was_turned = self.guard.turned_away
        decision = super().update(aircraft)
        if self.guard.turned_away and not was_turned:
            self._turn = (aircraft.course_rad, self.guard.offset_m)
        return decision

    def _nearest(self, east_m: float, north_m: float) -> _Surface | None:
        best, best_d = None, self.config.gate_m
        for s in self._surfaces:
            le, ln, _ = s.hits[-1]
            d = math.hypot(east_m - le, north_m - ln)
            if d <= best_d:
                best, best_d = s, d
        return best

    def _resolve_lost(self, t_s: float, azimuth_rad: float) -> None:
        """An undecided surface without a return for ``lost_after_s``: an obstacle when the
        beam swung off it, terrain when the beam only rose above it."""
        c = self.config
        for s in self._surfaces:
            if s.kind is SurfaceKind.PENDING and t_s - s.last_t_s > c.lost_after_s:
                swung = abs(math.remainder(azimuth_rad - s.last_azimuth_rad, 2.0 * math.pi))
                self._decide(
                    s, SurfaceKind.OBSTACLE if swung > c.lost_azimuth_rad else SurfaceKind.TERRAIN
                )

    def _decide(self, surface: _Surface, kind: SurfaceKind) -> None:
        """Settle an undecided surface: terrain keeps its hits in the memory, an obstacle's
        buffered returns go to the inner strategy (in their order, with their poses)."""
        surface.kind = kind
        buffered, surface.buffered = surface.buffered, []
        if kind is SurfaceKind.TERRAIN:
            for (e, n, u), track in zip(surface.hits, surface.on_track, strict=True):
                self._remember(e, n, u, track)
        else:
            for sample, aircraft in buffered:
                self.inner.on_sample(sample, aircraft)
        self._rebuild_overlay()

    def _rebuild_overlay(self) -> None:
        self.memory.overlay = {}
        for s in self._surfaces:
            if s.kind is SurfaceKind.PENDING:
                for (e, n, u), track in zip(s.hits, s.on_track, strict=True):
                    self._remember(e, n, u, track, overlay=True)

    def _remember(
        self, e: float, n: float, u: float, track: tuple[float, float], overlay: bool = False
    ) -> None:
        """A terrain hit into the memory where it lies and where the aircraft's course meets
        its distance ahead: the beam looks along the nose, which in a crosswind crabs off the
        track (10° at 3 m/s across 19 m/s: 60 m off at 350 m), so the terrain the beam saw would
        otherwise stand beside the path the guard checks, and the cells under the path stay
        unseen. Terrain is extended, so what lies ahead on the beam is taken to lie ahead on the
        track too (a hill beside the path then costs a climb, never a collision)."""
        self.memory.add(e, n, u, overlay)
        self.memory.add(track[0], track[1], u, overlay)


def _on_track(east_m: float, north_m: float, aircraft: AircraftState) -> tuple[float, float]:
    """The point of the aircraft's course line as far ahead as (``east_m``, ``north_m``)."""
    c = aircraft.course_rad
    te, tn = math.sin(c), math.cos(c)
    ahead = (east_m - aircraft.east_m) * te + (north_m - aircraft.north_m) * tn
    return aircraft.east_m + ahead * te, aircraft.north_m + ahead * tn


def _ahead_m(hit: tuple[float, float, float], aircraft: AircraftState) -> float:
    """How far the hit lies ahead of the aircraft along its course (m)."""
    c = aircraft.course_rad
    return (hit[0] - aircraft.east_m) * math.sin(c) + (hit[1] - aircraft.north_m) * math.cos(c)
