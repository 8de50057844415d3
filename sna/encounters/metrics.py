"""DAA metrics of one run against every intruder and obstacle (issue 19), as an observer.

Per obstacle, from the truth (the aircraft's centre of gravity against the obstacle's reference
point: a sphere's centre, a cylinder's axis, a box's centre):

- ``horizontal_miss_m``: the smallest horizontal separation over the run, at ``time_of_cpa_s``
  (the closest point of approach, CPA, in the horizontal plane as in the encounter model);
  ``vertical_miss_m``: the vertical separation at that time; ``range_at_cpa_m``: the 3-D
  distance then. For a static cylinder or sphere the horizontal miss is to its surface
  (minus the radius) and the vertical one is null; for a static box both are null.
- ``nmac`` and ``lowc``: the aircraft was inside the obstacle's NMAC or well-clear volume (a
  cylinder of horizontal radius and vertical half height, :data:`VOLUME_PRESETS`) at any time;
  ``first_lowc_s`` when the well clear was first lost.
- ``first_detection_s``: the first sensor return from the obstacle; ``first_ta_s``,
  ``first_ra_s``: the run's first TA and RA at or before the CPA (the strategies' advisories
  name no object), ``ta_lead_s``, ``ra_lead_s``: how long before the CPA.
- ``min_warning_time_s``: the latency plus the quicker of the turn (at the bank limit, to a
  perpendicular course) and the climb (at the climb limit) that moves the aircraft out of the
  NMAC volume of the unmitigated geometry (the encounter model's drawn miss distances, else the
  measured ones); ``structurally_unavoidable``: the first detection came later than that
  before the CPA, or never.

NMAC, well clear, alerts and the warning time apply to moving obstacles (intruders) only: null
for static ones. Between two control steps both the aircraft and a constant-velocity obstacle
move on straight lines, so each step's minimum and volume entry are solved in closed form:
exact for straight-line encounters, whatever the step.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from sna.avoidance.adapted_path import Advisory
from sna.encounters.cpa_kernel import measure_chunk
from sna.encounters.model import DaaConfig, daa_config, draw_encounter, encounter_model
from sna.world.shapes import Box, ConstantVelocity, Static, VerticalCylinder

if TYPE_CHECKING:
    from sna.sim.loop import Flight

__all__ = [
    "EncounterObserver",
    "minimum_warning_time_s",
    "segment_entry",
    "segment_horizontal_min",
]

G_MPS2 = 9.80665
_EPS = 1e-12


def finite_or_none(value: float | None) -> float | None:
    """``result.json``'s rounding (:func:`sna.sim.result.finite_or_none`; not imported: the
    loop imports this module, and ``sna.sim`` imports the loop)."""
    if value is None or not math.isfinite(value):
        return None
    return round(float(value), 6)


_CHUNK = 1024
"""Control steps measured at once (a chunk of steps x obstacles x 3 floats)."""


def segment_horizontal_min(r0: Any, d: Any) -> tuple[np.ndarray, np.ndarray]:
    """For the relative horizontal positions ``r0 + u d`` (u in [0, 1]; arrays whose last axis
    holds east and north, or one pair each): the u of the smallest distance and that distance,
    element by element."""
    r0, d = np.asarray(r0, float), np.asarray(d, float)
    a = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]
    still = a <= _EPS
    u = np.clip(
        -(r0[..., 0] * d[..., 0] + r0[..., 1] * d[..., 1]) / np.where(still, 1.0, a), 0.0, 1.0
    )
    u = np.where(still, 0.0, u)
    return u, np.hypot(r0[..., 0] + u * d[..., 0], r0[..., 1] + u * d[..., 1])


def _interval_inside(a: float, b: float, c: float) -> tuple[float, float]:
    """Where ``a u^2 + b u + c <= 0`` (a >= 0), as (lo, hi); empty when lo > hi."""
    if a <= _EPS:
        if abs(b) <= _EPS:
            return (-math.inf, math.inf) if c <= 0.0 else (math.inf, -math.inf)
        root = -c / b
        return (-math.inf, root) if b > 0.0 else (root, math.inf)
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return math.inf, -math.inf
    root = math.sqrt(disc)
    return (-b - root) / (2.0 * a), (-b + root) / (2.0 * a)


def segment_entry(
    r0: tuple[float, float, float],
    d: tuple[float, float, float],
    radius_m: float,
    half_height_m: float,
) -> float | None:
    """The first u in [0, 1] at which ``r0 + u d`` lies inside the cylinder of ``radius_m``
    and ``half_height_m`` about the origin; None when it never does."""
    h_lo, h_hi = _interval_inside(
        d[0] * d[0] + d[1] * d[1],
        2.0 * (r0[0] * d[0] + r0[1] * d[1]),
        r0[0] * r0[0] + r0[1] * r0[1] - radius_m * radius_m,
    )
    z0, dz = r0[2], d[2]
    if abs(dz) <= _EPS:
        v_lo, v_hi = (-math.inf, math.inf) if abs(z0) <= half_height_m else (math.inf, -math.inf)
    else:
        e1, e2 = (-half_height_m - z0) / dz, (half_height_m - z0) / dz
        v_lo, v_hi = min(e1, e2), max(e1, e2)
    lo = max(h_lo, v_lo, 0.0)
    hi = min(h_hi, v_hi, 1.0)
    return lo if lo <= hi else None


def minimum_warning_time_s(
    lateral_m: float,
    vertical_m: float,
    *,
    airspeed_mps: float,
    bank_limit_rad: float,
    climb_mps: float,
    latency_s: float,
) -> float:
    """Latency plus the quicker of: a turn at the bank limit (then straight on a perpendicular
    course) that moves the aircraft ``lateral_m`` sideways, and a climb of ``vertical_m`` at
    ``climb_mps`` (first-order: no roll-in or pitch-up transient)."""
    omega = G_MPS2 * math.tan(bank_limit_rad) / airspeed_mps
    radius = airspeed_mps / omega
    if lateral_m <= 0.0 or vertical_m <= 0.0:
        return latency_s
    if lateral_m <= radius:
        t_turn = math.acos(1.0 - lateral_m / radius) / omega
    else:
        t_turn = 0.5 * math.pi / omega + (lateral_m - radius) / airspeed_mps
    t_climb = vertical_m / climb_mps if climb_mps > 0.0 else math.inf
    return latency_s + min(t_turn, t_climb)


class EncounterObserver:
    """Measures the DAA metrics of a run (module docstring) into ``result.daa`` and records the
    encounter model's draw (geometry and importance weight) in ``result.encounter``."""

    def __init__(self) -> None:
        self.advisories: list[Advisory] = []
        self.first_return_s: dict[int, float] = {}

    def on_start(self, flight: Flight) -> None:
        context = flight.context
        scenario = context.scenario
        table = scenario.encounters
        self.config: DaaConfig = encounter_model(table).daa if table else daa_config(None)
        self.draw = draw_encounter(scenario, context.seed)
        self.obstacles = tuple(context.world.obstacles)
        n = len(self.obstacles)
        self.base = np.array([o.reference_enu_m for o in self.obstacles], float).reshape(n, 3)
        self.vel = np.zeros((n, 3))
        self.t_ref = np.zeros(n)
        self.tracks: list[int] = []
        for k, o in enumerate(self.obstacles):
            if isinstance(o.motion, ConstantVelocity):
                self.vel[k], self.t_ref[k] = o.motion.vel_enu_mps, o.motion.t_ref_s
            elif not isinstance(o.motion, Static):
                self.tracks.append(k)
        self.moving = np.array([not isinstance(o.motion, Static) for o in self.obstacles], bool)
        self.static = ~self.moving
        self.slot = np.full(n, -1, np.int64)
        self.slot[self.tracks] = np.arange(len(self.tracks))
        self.movers = np.flatnonzero(self.moving).astype(np.int64)
        self.best_h = np.full(n, np.inf)
        self.t_cpa = np.full(n, np.nan)
        self.dz_cpa = np.full(n, np.nan)
        self.first_nmac = np.full(n, np.nan)
        self.first_lowc = np.full(n, np.nan)
        self.ids = {o.id for o in self.obstacles}
        self.sensors = [
            {"id": s.id, "kind": s.kind, "max_range_m": reach}
            for s in flight.sensors
            if (reach := _reach_m(s)) is not None
        ]
        self._mark(flight)

    def _track_positions(self, times_s: np.ndarray) -> np.ndarray:
        """The positions of the obstacles on tracks (neither static nor at constant velocity)
        at each of ``times_s``: shape (times, tracks, 3)."""
        positions = np.empty((len(times_s), len(self.tracks), 3))
        for s, k in enumerate(self.tracks):
            motion = self.obstacles[k].motion
            for i, t_s in enumerate(times_s.tolist()):
                positions[i, s] = self.base[k] + motion.displacement_enu_m(t_s)
        return positions

    def _mark(self, flight: Flight) -> None:
        state = flight.state
        self.last_t_s = state.t_s
        # (t, east, north, up) of every recorded step, flat (one list, one conversion a chunk)
        self.track: list[float] = [state.t_s, state.east_m, state.north_m, state.up_m]

    def _record(self, state: Any) -> None:
        """The ownship at a control step; a full chunk is measured at once."""
        t_s = state.t_s
        if t_s <= self.last_t_s:
            return
        self.last_t_s = t_s
        self.track += (t_s, state.east_m, state.north_m, state.up_m)
        if len(self.track) > 4 * _CHUNK:
            self._measure()

    def on_path(self, flight: Flight, path: Any) -> None:
        """A path swap is not measured."""

    def on_events(self, flight: Flight, events: tuple[Any, ...]) -> None:
        self.advisories += [e for e in events if isinstance(e, Advisory)]

    def on_samples(self, flight: Flight, batch: Any) -> None:
        first = self.first_return_s
        for sample in batch.samples:
            oid = sample.truth_obstacle_id
            if sample.range_m is not None and oid in self.ids and oid not in first:
                first[oid] = sample.t_s

    def on_step(self, flight: Flight) -> None:
        if flight.control_step and self.obstacles:
            self._record(flight.state)

    def on_abort(self, flight: Flight) -> None:
        """Nothing to keep."""

    def _measure(self) -> None:
        """The closed-form minimum and volume entries of every straight step recorded since the
        last measurement (the ownship between control steps, each obstacle on its motion): the
        horizontal minima of all steps and obstacles (:func:`segment_horizontal_min`'s formula
        in :func:`sna.encounters.cpa_kernel.measure_chunk`; the first smallest one counts), the
        movers' volume entries one by one where they come within reach. The last point is kept
        for the next chunk."""
        if len(self.track) < 8:
            return
        rows = np.array(self.track).reshape(-1, 4)
        times = np.ascontiguousarray(rows[:, 0])
        h, r0, d = measure_chunk(
            times,
            np.ascontiguousarray(rows[:, 1:]),
            (self.base, self.vel, self.t_ref),
            (self._track_positions(times), self.slot),
            self.static,
            (self.best_h, self.t_cpa, self.dz_cpa),
            self.movers,
        )
        self._entries(h, r0, d, times[:-1], times[1:] - times[:-1])
        self.track = self.track[-4:]

    def _entries(
        self, h: np.ndarray, r0: np.ndarray, d: np.ndarray, t0: np.ndarray, dt: np.ndarray
    ) -> None:
        """The first NMAC and LoWC entries of the movers (column ``m`` of the arrays is the
        obstacle ``self.movers[m]``), in time order."""
        cfg = self.config
        reach = max(cfg.well_clear_horizontal_m, cfg.nmac_horizontal_m)
        volumes = (
            (self.first_nmac, cfg.nmac_horizontal_m, cfg.nmac_vertical_m),
            (self.first_lowc, cfg.well_clear_horizontal_m, cfg.well_clear_vertical_m),
        )
        for m, k in enumerate(self.movers.tolist()):
            steps = np.flatnonzero(h[:, m] <= reach).tolist()
            for firsts, radius, half in volumes:
                for i in steps if math.isnan(firsts[k]) else ():
                    entry = segment_entry(
                        tuple(r0[i, m].tolist()), tuple(d[i, m].tolist()), radius, half
                    )
                    if entry is not None:
                        firsts[k] = float(t0[i] + entry * dt[i])
                        break

    def on_finish(self, flight: Flight, result: Any) -> Any:
        import dataclasses

        if self.obstacles:
            self._record(flight.state)
            self._measure()
        rows = [self._object(flight, k) for k in range(len(self.obstacles))]
        moving = [r for r in rows if r["moving"]]
        daa = {
            **self.config.to_json(),
            "sensors": self.sensors,
            "nmac": any(r["nmac"] for r in moving) if moving else None,
            "lowc": any(r["lowc"] for r in moving) if moving else None,
            "structurally_unavoidable": (
                any(r["structurally_unavoidable"] for r in moving) if moving else None
            ),
            "objects": rows,
        }
        encounter = None if self.draw is None else self.draw.to_json()
        return dataclasses.replace(result, daa=daa, encounter=encounter)

    def _nominal(self, k: int, hmd: float, vmd: float) -> tuple[float, float]:
        """The unmitigated miss distances: the drawn ones of a model intruder, else measured."""
        oid = self.obstacles[k].id
        for intruder in self.draw.intruders if self.draw is not None else ():
            if intruder.id == oid:
                g = intruder.geometry
                return abs(g["horizontal_miss_m"]), abs(g["vertical_miss_m"])
        return hmd, vmd

    def _object(self, flight: Flight, k: int) -> dict[str, Any]:
        obstacle = self.obstacles[k]
        hmd, t_cpa = float(self.best_h[k]), float(self.t_cpa[k])
        vmd = abs(float(self.dz_cpa[k]))
        row: dict[str, Any] = {
            "obstacle_id": obstacle.id,
            "moving": bool(self.moving[k]),
            "first_detection_s": finite_or_none(self.first_return_s.get(obstacle.id)),
        }
        if not self.moving[k]:
            extent = None if isinstance(obstacle, Box) else obstacle.radius_m
            return {
                **row,
                "horizontal_miss_m": None if extent is None else finite_or_none(hmd - extent),
                "vertical_miss_m": None,
                "time_of_cpa_s": finite_or_none(t_cpa),
                "range_at_cpa_m": None,
                **dict.fromkeys(_INTRUDER_ONLY),
            }
        if isinstance(obstacle, VerticalCylinder | Box):
            vmd = math.nan  # a tower's or a building's reference is not its nearest height
        return {**row, **self._intruder(flight, k, hmd, vmd, t_cpa)}

    def _intruder(
        self, flight: Flight, k: int, hmd: float, vmd: float, t_cpa: float
    ) -> dict[str, Any]:
        scenario = flight.context.scenario
        cfg = self.config
        alerts = {
            level: next((a.t_s for a in self.advisories if a.level.value == level), math.nan)
            for level in ("TA", "RA")
        }
        alerts = {lv: (t if t <= t_cpa + 1e-9 else math.nan) for lv, t in alerts.items()}
        h0, v0 = self._nominal(k, hmd, vmd)
        warning = minimum_warning_time_s(
            cfg.nmac_horizontal_m - h0,
            cfg.nmac_vertical_m - v0 if math.isfinite(v0) else 0.0,
            airspeed_mps=scenario.path.airspeed_mps,
            bank_limit_rad=scenario.autopilot.bank_limit_rad,
            climb_mps=flight.context.gains_twin_climb_max_mps(),
            latency_s=cfg.latency_s,
        )
        seen = self.first_return_s.get(self.obstacles[k].id, math.inf)
        return {
            "horizontal_miss_m": finite_or_none(hmd),
            "vertical_miss_m": finite_or_none(vmd),
            "time_of_cpa_s": finite_or_none(t_cpa),
            "range_at_cpa_m": finite_or_none(math.hypot(hmd, vmd)) if math.isfinite(vmd) else None,
            "nmac": bool(not math.isnan(self.first_nmac[k])),
            "lowc": bool(not math.isnan(self.first_lowc[k])),
            "first_nmac_s": finite_or_none(float(self.first_nmac[k])),
            "first_lowc_s": finite_or_none(float(self.first_lowc[k])),
            "first_ta_s": finite_or_none(alerts["TA"]),
            "first_ra_s": finite_or_none(alerts["RA"]),
            "ta_lead_s": finite_or_none(t_cpa - alerts["TA"]),
            "ra_lead_s": finite_or_none(t_cpa - alerts["RA"]),
            "min_warning_time_s": finite_or_none(warning),
            "structurally_unavoidable": bool(not seen <= t_cpa - warning),
        }


_INTRUDER_ONLY = (
    "nmac",
    "lowc",
    "first_nmac_s",
    "first_lowc_s",
    "first_ta_s",
    "first_ra_s",
    "ta_lead_s",
    "ra_lead_s",
    "min_warning_time_s",
    "structurally_unavoidable",
)


def _reach_m(sensor: Any) -> float | None:
    """How far a sensor sees (m): a range sensor's ``max_range_m``, a receiver's
    ``reception_range_m`` (ADS-B); None for one that sees no obstacle (navigation sensors)."""
    if sensor.mount is not None:
        return float(sensor.mount.max_range_m)
    reach = getattr(getattr(sensor, "spec", None), "reception_range_m", None)
    return None if reach is None else float(reach)
