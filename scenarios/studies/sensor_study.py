"""Sensor study: how well can a one-point laser protect the P 200? (issue 4, section 5)

The paper's RS 400 (Table 1) measures one point on the body x-axis. This study measures, with
the kinematic twin, the probability that the laser sees a vertical cylinder (tree, mast) placed
at a random spot in the corridor ahead early enough to avoid it, against the amplitude of the
scan weave (:mod:`sna.guidance.scan`) and the laser rate.

Setup (SI units, ENU, heading clockwise from north):

- Flight: through :func:`sna.sim.run_scenario` itself (issue 14, item 4: the table is what
  users get), a kinematic scenario (:func:`flight_scenario`: the twin with the P 200's
  parameters, its pilot, the twin's 20 Hz) at 20 m/s and 100 m, along a straight north-going
  path from (0, -100) m, every state read back from the run's log, with the scan weave as the
  loop flies it (:class:`~sna.guidance.scan.WeaveFlight`, period 7.5 s, the default, started
  at t = 0, amplitude per column). No wind.
- Obstacle: one :class:`~sna.world.shapes.VerticalCylinder` of radius r (2, 5, 10 m) and height
  150 m (taller than the flight altitude) from the ground, its axis at a cross-track offset
  uniform in +-W/2 with W = 60 m (the corridor of :mod:`sna.sensing.coverage`) and an
  along-track distance uniform in [2 V T + 400, 4 V T + 400] m ([700, 1000] m for T = 7.5 s):
  the obstacle comes within the laser's 360 m after at least two weave periods (the start
  transient has died out), and the span is two weave periods of flight, so the weave's phase
  at the encounter is uniform.
- Sensor: the real :class:`~sna.sensing.laser.LaserRangeFinder` (Table 1 defaults: 360 m, noise
  sigma 0.5 m clipped at +-1 m) on the real :class:`~sna.world.raycast.Raycaster` (cylinder and
  ground plane), samples at exact sensor times interpolated between dynamics steps.
- Detection: at least one return FROM THE CYLINDER (truth id, evaluation side) with a measured
  range >= 150 m. Why 150 m: it is the near end of the coverage band and the boundary of Table
  2's closest category, and it leaves room to turn away: at the 35 deg bank limit the P 200
  turns on a 58 m radius (``V^2 / (g tan 35 deg)``), so sidestepping the half-corridor plus the
  largest radius (40 m) takes ``sqrt(2 R d - d^2) = 55 m`` of along-track distance; with 1 s to
  roll in (20 m) and 2 s to map and replan (40 m) that is about 115 m < 150 m.
- Placements: N per cell from ``sna.randomness.stream(seed, "study")``, the SAME N placements
  (as fractions of the corridor) in every cell (common random numbers: differences between
  cells come from the scan and the rate, not from the draw). Wilson 95 % intervals per cell.

The flight does not depend on the obstacle (nothing avoids in this study), so each amplitude
is flown once and every placement's laser samples are taken along that one recorded flight
(the state pairs of the dynamics steps, handed to ``samples_between``) -- the same samples as
flying the aircraft again with the obstacle in the world.

Also measured per scan setting: the corridor coverage (:class:`~sna.sensing.coverage.
CoverageTracker`, 60 m at 150-360 m, last 10 s) of a laser over the bare ground, averaged over
the steady part of the flight, and the cost of the weave (realized heading amplitude, peak bank,
cross-track excursion, extra path length). Two side sweeps: the weave period at the default
amplitude (2 m radius), and a steady crosswind (5 m radius, 50 Hz), in which the follower holds
the path's course while the nose -- and the body-fixed beam -- crabs ``asin(w / V)`` upwind,
with the default weave widened by the crab angle (:func:`~sna.guidance.scan.crab_compensated`)
as the remedy.

Run: ``.venv/bin/python scenarios/studies/sensor_study.py`` writes ``sensor_study.md`` and
``sensor_study.png`` next to this file (about 2 minutes on one core); ``--n`` sets N.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from sna.campaign.stats import wilson_interval
from sna.dynamics.interface import AircraftState
from sna.guidance.scan import (
    ScanParams,
    crab_compensated,
)
from sna.randomness import stream
from sna.sensing.coverage import CoverageTracker
from sna.sensing.laser import LaserConfig, LaserRangeFinder
from sna.world.raycast import Raycaster
from sna.world.shapes import GroundPlane, VerticalCylinder, World

__all__ = [
    "CellResult",
    "Flight",
    "PeriodRow",
    "StudyConfig",
    "StudyResult",
    "Trial",
    "WeaveCost",
    "WindRow",
    "coverage_along",
    "detect",
    "fly",
    "headline",
    "main",
    "placements",
    "run_period_sweep",
    "run_study",
    "run_wind_sweep",
    "weave_cost",
    "wind_headline",
    "write_markdown",
    "write_png",
]

CYLINDER_ID = 1


@dataclass(frozen=True, slots=True)
class StudyConfig:
    """The study's grid and setup (module docstring); degrees only in ``amplitudes_deg``."""

    radii_m: tuple[float, ...] = (2.0, 5.0, 10.0)
    rates_hz: tuple[float, ...] = (10.0, 50.0, 200.0)
    amplitudes_deg: tuple[float, ...] = (0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0)
    period_s: float = 7.5
    n_per_cell: int = 400
    seed: int = 2011
    corridor_width_m: float = 60.0
    min_useful_range_m: float = 150.0
    early_range_m: float = 300.0
    """Second, stricter criterion: the FIRST useful return at >= 300 m, i.e. the first sighting
    falls in Table 2's category III (the mildest 5 deg drift)."""
    airspeed_mps: float = 20.0
    alt_msl_m: float = 100.0
    cylinder_height_m: float = 150.0
    dt_s: float = 0.05
    """The twin's step (``sim.kinematic_rate_hz`` = 20 Hz, the scenario default)."""
    coverage_every_s: float = 0.5
    crosswind_mps: float = 0.0
    """Wind blowing toward east, across the north-going path (m/s); the aircraft crabs into it
    by ``asin(w / V)`` and the body-fixed beam with it."""

    @property
    def groundspeed_mps(self) -> float:
        """Speed along the path in the crosswind, ``sqrt(V^2 - w^2)``."""
        return math.sqrt(self.airspeed_mps**2 - self.crosswind_mps**2)

    @property
    def along_span_m(self) -> float:
        """Span of the along-track placements: two weave periods of flight (uniform phase)."""
        return 2.0 * self.airspeed_mps * self.period_s

    @property
    def along_min_m(self) -> float:
        """Nearest placement: two weave periods of flight plus 400 m (the laser's 360 m and
        the largest radius), so the weave is steady when the obstacle comes into range."""
        return 2.0 * self.airspeed_mps * self.period_s + 400.0

    @property
    def flight_duration_s(self) -> float:
        """Long enough to pass the farthest placement's 150 m point, plus 2 s."""
        end_m = self.along_min_m + self.along_span_m - self.min_useful_range_m
        return end_m / self.groundspeed_mps + 2.0


class Flight:
    """One recorded flight: the states of every dynamics step and their positions as arrays."""

    __slots__ = ("east_m", "heading_rad", "north_m", "roll_rad", "scan", "states", "t_s")

    def __init__(self, scan: ScanParams, states: Sequence[AircraftState]) -> None:
        self.scan = scan
        self.states = list(states)
        self.t_s = np.array([s.t_s for s in self.states])
        self.east_m = np.array([s.east_m for s in self.states])
        self.north_m = np.array([s.north_m for s in self.states])
        self.heading_rad = np.array([s.heading_rad for s in self.states])
        self.roll_rad = np.array([s.roll_rad for s in self.states])


def flight_scenario(config: StudyConfig, scan: ScanParams) -> str:
    """The study's flight as a scenario file (TOML text): what a user would write to fly it."""
    far_m = config.along_min_m + config.along_span_m + 1000.0
    return f"""schema_version = 1
name = "sensor-study"
seed = {config.seed}
dynamics = "kinematic"

[sim]
duration_s = {config.flight_duration_s!r}
kinematic_rate_hz = {1.0 / config.dt_s!r}

[initial]
position_m = [0.0, 0.0]
alt_msl_m = {config.alt_msl_m!r}
heading_deg = 0.0
airspeed_mps = {config.airspeed_mps!r}

[path]
waypoints_m = [[0.0, -100.0], [0.0, {far_m!r}]]
alt_msl_m = {config.alt_msl_m!r}
airspeed_mps = {config.airspeed_mps!r}

[environment]
wind_speed_mps = {config.crosswind_mps!r}
wind_from_deg = 270.0

[scan]
enabled = {"true" if scan.enabled else "false"}
amplitude_deg = {math.degrees(scan.amplitude_rad)!r}
period_s = {scan.period_s!r}
"""


def fly(config: StudyConfig, scan: ScanParams) -> Flight:
    """Fly the straight path with ``scan`` for :attr:`StudyConfig.flight_duration_s` through
    :func:`sna.sim.run_scenario` itself (the kinematic twin, its pilot, the weave as the loop
    flies it, the start trimmed for the wind) and read every dynamics step's state back from
    the run's log (the twin's 20 Hz is within the log's 25 Hz, so none is dropped); the weave
    starts at t = 0 (zero offset, turning right first)."""
    import tempfile

    from sna.scenario import LoadedScenario, parse_scenario
    from sna.sim import run_scenario
    from sna.telemetry.mcap_log import read_messages

    text = flight_scenario(config, scan)
    loaded = LoadedScenario(
        parse_scenario(text, source="sensor_study.toml"), Path("sensor_study.toml"), text
    )
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "run.mcap"
        run_scenario(loaded, log_path=log)
        fields = AircraftState._fields
        states = [
            AircraftState(*(float(getattr(m.decoded, name)) for name in fields))
            for m in read_messages(log, ["/aircraft/state"])
        ]
    steps = round(config.flight_duration_s / config.dt_s)
    if len(states) != steps:
        raise RuntimeError(f"the log holds {len(states)} of the flight's {steps} states")
    return Flight(scan, states)


@dataclass(frozen=True, slots=True)
class WeaveCost:
    """What the weave costs over the steady part of a flight (after two periods)."""

    heading_amplitude_rad: float
    """Largest |heading - path course| (the realized weave)."""
    peak_bank_rad: float
    max_cross_track_m: float
    rms_cross_track_m: float
    extra_path_fraction: float
    """Ground-track length flown / along-track distance made good - 1."""


def weave_cost(flight: Flight, warmup_s: float) -> WeaveCost:
    """The :class:`WeaveCost` of ``flight`` after ``warmup_s``."""
    k = flight.t_s >= warmup_s
    e, n = flight.east_m[k], flight.north_m[k]
    flown = float(np.sum(np.hypot(np.diff(e), np.diff(n))))
    good = float(n[-1] - n[0])
    return WeaveCost(
        heading_amplitude_rad=float(np.max(np.abs(flight.heading_rad[k]))),
        peak_bank_rad=float(np.max(np.abs(flight.roll_rad[k]))),
        max_cross_track_m=float(np.max(np.abs(e))),
        rms_cross_track_m=float(np.sqrt(np.mean(e * e))),
        extra_path_fraction=flown / good - 1.0,
    )


def placements(config: StudyConfig) -> tuple[np.ndarray, np.ndarray]:
    """``(cross_fraction (N,), along_m (N,))``: cross-track offset as a fraction of W/2 in
    [-1, 1] (> 0 = east of the path, i.e. right) and along-track distance of the cylinder's
    axis, from ``stream(seed, "study")``."""
    rng = stream(config.seed, "study")
    n = config.n_per_cell
    draws = rng.random((n, 2))
    cross = 2.0 * draws[:, 0] - 1.0
    along = config.along_min_m + config.along_span_m * draws[:, 1]
    return cross, along


@dataclass(frozen=True, slots=True)
class Trial:
    """One placement's outcome: ``range_m`` / ``t_s`` of the first useful return (NaN if none)."""

    cross_track_m: float
    along_m: float
    detected: bool
    range_m: float
    t_s: float


def detect(
    flight: Flight,
    cross_track_m: float,
    along_m: float,
    radius_m: float,
    rate_hz: float,
    rng: np.random.Generator,
    config: StudyConfig,
) -> Trial:
    """Put one cylinder at (``cross_track_m``, ``along_m``) (ENU east, north), run the laser at
    ``rate_hz`` along ``flight`` while the cylinder can give a useful return, and report the
    first return from it with a measured range >= ``config.min_useful_range_m``.

    Window: from the first step at which the cylinder's surface is within the laser's range to
    the first step at which its axis is nearer than the minimum useful range minus the noise
    clip (every visible point of a convex cylinder is nearer than its axis, so no later return
    can count)."""
    cylinder = VerticalCylinder(
        id=CYLINDER_ID,
        centre_en_m=(cross_track_m, along_m),
        radius_m=radius_m,
        height_m=config.cylinder_height_m,
    )
    world = World(obstacles=(cylinder,), ground=GroundPlane())
    laser_config = LaserConfig(rate_hz=rate_hz)
    axis_m = np.hypot(flight.east_m - cross_track_m, flight.north_m - along_m)
    reach = np.flatnonzero(axis_m - radius_m <= laser_config.max_range_m)
    gone = np.flatnonzero(axis_m < config.min_useful_range_m - laser_config.noise_clip_m)
    if reach.size == 0:
        return Trial(cross_track_m, along_m, False, math.nan, math.nan)
    k0 = max(int(reach[0]) - 1, 0)
    k1 = int(gone[0]) if gone.size else len(flight.states) - 1
    t_first = math.ceil(flight.t_s[k0] * rate_hz - 1e-9) / rate_hz
    laser = LaserRangeFinder(LaserConfig(rate_hz=rate_hz, t_first_s=t_first), Raycaster(world), rng)
    states = flight.states
    min_range = config.min_useful_range_m
    for k in range(k0, k1):
        for smp in laser.samples_between(states[k], states[k + 1]):
            if (
                smp.truth_obstacle_id == CYLINDER_ID
                and smp.range_m is not None
                and smp.range_m >= min_range
            ):
                return Trial(cross_track_m, along_m, True, smp.range_m, smp.t_s)
    return Trial(cross_track_m, along_m, False, math.nan, math.nan)


def coverage_along(flight: Flight, rate_hz: float, config: StudyConfig, warmup_s: float) -> float:
    """Mean :class:`CoverageTracker` coverage (60 m at 150-360 m, last 10 s) of a laser at
    ``rate_hz`` over the bare ground along ``flight``, evaluated every
    ``config.coverage_every_s`` after ``warmup_s`` (the path tangent is north)."""
    world = World(obstacles=(), ground=GroundPlane())
    laser = LaserRangeFinder(
        LaserConfig(rate_hz=rate_hz, t_first_s=flight.t_s[0]),  # the log starts one step in
        Raycaster(world),
        stream(config.seed, f"study-coverage-{rate_hz:g}hz"),
    )
    tracker = CoverageTracker(width_m=config.corridor_width_m)
    every = max(1, round(config.coverage_every_s / config.dt_s))
    values = []
    states = flight.states
    for k in range(len(states) - 1):
        for smp in laser.samples_between(states[k], states[k + 1]):
            tracker.add(smp.perceived)
        s = states[k + 1]
        if s.t_s >= warmup_s + tracker.window_s and (k + 1) % every == 0:
            values.append(tracker.coverage(s.t_s, (s.east_m, s.north_m), 0.0))
    return float(np.mean(values)) if values else math.nan


@dataclass(frozen=True, slots=True)
class CellResult:
    """Detections in one cell (radius, rate, amplitude) with the Wilson 95 % interval."""

    radius_m: float
    rate_hz: float
    amplitude_deg: float
    n: int
    detected: int
    low: float
    high: float
    median_range_m: float
    trials: tuple[Trial, ...] = field(repr=False, default=())

    @property
    def p(self) -> float:
        """Detected fraction."""
        return self.detected / self.n if self.n else math.nan

    def first_seen_beyond(self, range_m: float) -> tuple[int, float, float]:
        """``(count, low, high)`` of placements whose first useful return came at
        ``>= range_m``, with the Wilson 95 % interval (needs the trials)."""
        k = sum(1 for t in self.trials if t.detected and t.range_m >= range_m)
        lo, hi = wilson_interval(k, self.n)
        return k, lo, hi


@dataclass(frozen=True, slots=True)
class StudyResult:
    """All cells, plus per amplitude the weave's cost and per (amplitude, rate) the coverage."""

    config: StudyConfig
    cells: dict[tuple[float, float, float], CellResult]
    """Keyed by ``(radius_m, rate_hz, amplitude_deg)``."""
    costs: dict[float, WeaveCost]
    """Keyed by ``amplitude_deg``."""
    coverage: dict[tuple[float, float], float]
    """Keyed by ``(amplitude_deg, rate_hz)``."""
    wall_s: float = 0.0


def run_study(config: StudyConfig, progress: Callable[[str], None] | None = None) -> StudyResult:
    """Fly every amplitude once, then run every placement of every cell (module docstring)."""
    t0 = time.perf_counter()
    cross_frac, along = placements(config)
    half = 0.5 * config.corridor_width_m
    warmup_s = 2.0 * config.period_s
    cells: dict[tuple[float, float, float], CellResult] = {}
    costs: dict[float, WeaveCost] = {}
    coverage: dict[tuple[float, float], float] = {}
    for amp in config.amplitudes_deg:
        scan = ScanParams(math.radians(amp), config.period_s, enabled=amp > 0.0)
        flight = fly(config, scan)
        costs[amp] = weave_cost(flight, warmup_s)
        for rate in config.rates_hz:
            coverage[(amp, rate)] = coverage_along(flight, rate, config, warmup_s)
            for radius in config.radii_m:
                rng = stream(config.seed, f"study-laser-{radius:g}m-{rate:g}hz-{amp:g}deg")
                trials = tuple(
                    detect(flight, float(c * half), float(a), radius, rate, rng, config)
                    for c, a in zip(cross_frac, along, strict=True)
                )
                k = sum(t.detected for t in trials)
                lo, hi = wilson_interval(k, len(trials))
                ranges = [t.range_m for t in trials if t.detected]
                cells[(radius, rate, amp)] = CellResult(
                    radius, rate, amp, len(trials), k, lo, hi,
                    float(np.median(ranges)) if ranges else math.nan, trials,
                )  # fmt: skip
            if progress is not None:
                progress(
                    f"amplitude {amp:g} deg, {rate:g} Hz: "
                    + ", ".join(
                        f"r {r:g} m p {cells[(r, rate, amp)].p:.3f}" for r in config.radii_m
                    )
                    + f", coverage {coverage[(amp, rate)]:.3f} "
                    f"({time.perf_counter() - t0:.0f} s)"
                )
    return StudyResult(config, cells, costs, coverage, time.perf_counter() - t0)


@dataclass(frozen=True, slots=True)
class PeriodRow:
    """One period of the period sweep: its cells (by rate), the weave's cost and coverage."""

    period_s: float
    cells: dict[float, CellResult]
    cost: WeaveCost
    coverage: dict[float, float]


def run_period_sweep(
    config: StudyConfig,
    periods_s: Sequence[float] = (4.0, 5.0, 7.5, 10.0, 20.0),
    amplitude_deg: float = 8.0,
    radius_m: float = 2.0,
    progress: Callable[[str], None] | None = None,
) -> list[PeriodRow]:
    """The study at one amplitude and radius for several weave periods (placements scale with
    the period, see :attr:`StudyConfig.along_min_m`)."""
    rows = []
    for period in periods_s:
        cfg = replace(config, period_s=period, amplitudes_deg=(amplitude_deg,), radii_m=(radius_m,))
        res = run_study(cfg, progress)
        rows.append(
            PeriodRow(
                period,
                {f: res.cells[(radius_m, f, amplitude_deg)] for f in cfg.rates_hz},
                res.costs[amplitude_deg],
                {f: res.coverage[(amplitude_deg, f)] for f in cfg.rates_hz},
            )
        )
    return rows


@dataclass(frozen=True, slots=True)
class WindRow:
    """One crosswind of the wind sweep: the crab angle, the cells by amplitude and the cell of
    the default weave widened by the crab (:func:`~sna.guidance.scan.crab_compensated`)."""

    crosswind_mps: float
    crab_rad: float
    cells: dict[float, CellResult]
    compensated: CellResult


def run_wind_sweep(
    config: StudyConfig,
    crosswinds_mps: Sequence[float] = (0.0, 2.0, 4.0, 6.0),
    amplitudes_deg: Sequence[float] = (0.0, 8.0, 15.0, 20.0, 30.0),
    radius_m: float = 5.0,
    rate_hz: float = 50.0,
    progress: Callable[[str], None] | None = None,
) -> list[WindRow]:
    """The study in a steady crosswind: the follower holds the path's course, so the nose (and
    the beam) points ``asin(w / V)`` upwind of the path. Besides ``amplitudes_deg`` each wind
    flies the default weave widened by its crab angle."""
    rows = []
    for wind in crosswinds_mps:
        crab = math.asin(wind / config.airspeed_mps)
        widened = crab_compensated(ScanParams(enabled=True), crab)
        widened_deg = round(math.degrees(widened.amplitude_rad), 6)
        amps = tuple(dict.fromkeys((*amplitudes_deg, widened_deg)))
        cfg = replace(
            config,
            crosswind_mps=wind,
            amplitudes_deg=amps,
            radii_m=(radius_m,),
            rates_hz=(rate_hz,),
        )
        res = run_study(cfg, progress)
        rows.append(
            WindRow(
                wind,
                crab,
                {a: res.cells[(radius_m, rate_hz, a)] for a in amplitudes_deg},
                res.cells[(radius_m, rate_hz, widened_deg)],
            )
        )
    return rows


# --------------------------------------------------------------------------------- outputs


def _cell_text(c: CellResult) -> str:
    return f"{c.p:.2f} [{c.low:.2f}, {c.high:.2f}]"


def _early_text(c: CellResult, range_m: float) -> str:
    k, lo, hi = c.first_seen_beyond(range_m)
    return f"{k / c.n:.2f} [{lo:.2f}, {hi:.2f}]"


def headline(result: StudyResult, radius_m: float = 5.0, rate_hz: float = 50.0) -> str:
    """The headline: no-scan vs the default weave (and the best amplitude) for one radius and
    rate, and the weakest cell of the default weave."""
    cfg = result.config
    cells = result.cells
    if (radius_m, rate_hz, 0.0) not in cells:
        radius_m, rate_hz = cfg.radii_m[len(cfg.radii_m) // 2], cfg.rates_hz[-1]
    base = cells.get((radius_m, rate_hz, 0.0))
    scanned = [cells[(radius_m, rate_hz, a)] for a in cfg.amplitudes_deg if a > 0.0]
    if base is None or not scanned:
        return ""
    best = max(scanned, key=lambda c: c.p)  # the smallest amplitude among equals
    default_deg = round(math.degrees(ScanParams().amplitude_rad), 6)
    default = cells.get((radius_m, rate_hz, default_deg))
    geometric = radius_m / (0.5 * cfg.corridor_width_m)

    def counted(c: CellResult) -> str:
        return f"{_cell_text(c)} ({c.detected}/{c.n})"

    text = (
        f"Without a scan a {radius_m:g} m-radius cylinder at a random offset in a "
        f"{cfg.corridor_width_m:g} m corridor is seen at >= {cfg.min_useful_range_m:g} m with "
        f"p = {counted(base)} (geometry: r / (W/2) = {geometric:.2f})"
    )
    if default is not None:
        text += f"; with the default ±{default_deg:g}° weave at {rate_hz:g} Hz p = "
        text += counted(default)
    if default is None or best.p > default.p:
        text += f"; the best, ±{best.amplitude_deg:g}° at {rate_hz:g} Hz, p = {counted(best)}"
    text += "."
    if default is not None:
        early = cfg.early_range_m
        text += (
            f" First sighting already at >= {early:g} m: p = {_early_text(base, early)} "
            f"without, {_early_text(default, early)} with the default weave."
        )
    at_default = [c for k, c in cells.items() if k[2] == default_deg]
    if at_default:
        worst = min(at_default, key=lambda c: c.p)
        text += (
            f" Weakest cell of the default weave: radius {worst.radius_m:g} m at "
            f"{worst.rate_hz:g} Hz, p = {counted(worst)}."
        )
    return text


def wind_headline(winds: Sequence[WindRow], crosswind_mps: float = 4.0) -> str:
    """One sentence on the crosswind: the default weave plain and widened by the crab."""
    default_deg = round(math.degrees(ScanParams().amplitude_rad), 6)
    for row in winds:
        if row.crosswind_mps == crosswind_mps and default_deg in row.cells:
            c, comp = row.cells[default_deg], row.compensated
            return (
                f"In a {crosswind_mps:g} m/s crosswind (crab {math.degrees(row.crab_rad):.1f}°, "
                f"radius {c.radius_m:g} m, {c.rate_hz:g} Hz) the default weave sees it with "
                f"p = {_cell_text(c)} only; widened by the crab to ±{comp.amplitude_deg:.1f}° "
                f"p = {_cell_text(comp)}."
            )
    return ""


def write_markdown(
    result: StudyResult,
    path: Path,
    periods: Sequence[PeriodRow] = (),
    winds: Sequence[WindRow] = (),
) -> None:
    """The table (rows radius x rate, columns amplitude, entries p [lo, hi]), the cost and
    coverage table and (if given) the period and crosswind sweeps, as markdown."""
    cfg = result.config
    amps = cfg.amplitudes_deg
    lines = [
        "# Sensor study: detecting a cylinder with the one-point laser",
        "",
        "Generated by `scenarios/studies/sensor_study.py` (do not edit by hand). Kinematic twin "
        f"at {cfg.airspeed_mps:g} m/s and {cfg.alt_msl_m:g} m on a straight path, "
        "flown through `sna.sim.run_scenario` itself (the twin's pilot and the scan weave as "
        f"the loop flies it, period {cfg.period_s:g} s: what `sna run` gives); real "
        "`Raycaster` and `LaserRangeFinder` (360 m, "
        "noise sigma 0.5 m clipped at +-1 m). A vertical cylinder "
        f"{cfg.cylinder_height_m:g} m tall at a cross-track offset uniform in "
        f"+-{0.5 * cfg.corridor_width_m:g} m (W = {cfg.corridor_width_m:g} m) and "
        f"{cfg.along_min_m:g}-{cfg.along_min_m + cfg.along_span_m:g} m along track. "
        f"**Detected** = at least one return from it with a measured range >= "
        f"{cfg.min_useful_range_m:g} m. N = {cfg.n_per_cell} placements per cell (the same "
        f'placements in every cell), seed {cfg.seed} (`stream(seed, "study")`); '
        "entries p [Wilson 95 % interval].",
        "",
        "## Detection probability",
        "",
        "| radius | rate | " + " | ".join(f"±{a:g}°" for a in amps) + " |",
        "|---|---|" + "---|" * len(amps),
    ]
    for r in cfg.radii_m:
        for f in cfg.rates_hz:
            row = [_cell_text(result.cells[(r, f, a)]) for a in amps]
            lines.append(f"| {r:g} m | {f:g} Hz | " + " | ".join(row) + " |")
    lines += [
        "",
        f"First useful return already at >= {cfg.early_range_m:g} m (the first sighting falls in "
        "Table 2's category III, the mildest 5° drift); same trials:",
        "",
        "| radius | rate | " + " | ".join(f"±{a:g}°" for a in amps) + " |",
        "|---|---|" + "---|" * len(amps),
    ]
    for r in cfg.radii_m:
        for f in cfg.rates_hz:
            row = [_early_text(result.cells[(r, f, a)], cfg.early_range_m) for a in amps]
            lines.append(f"| {r:g} m | {f:g} Hz | " + " | ".join(row) + " |")
    lines += [
        "",
        "Median range of the first useful return (m), detected placements only:",
        "",
        "| radius | rate | " + " | ".join(f"±{a:g}°" for a in amps) + " |",
        "|---|---|" + "---|" * len(amps),
    ]
    for r in cfg.radii_m:
        for f in cfg.rates_hz:
            row = [
                "–" if math.isnan(m := result.cells[(r, f, a)].median_range_m) else f"{m:.0f}"
                for a in amps
            ]
            lines.append(f"| {r:g} m | {f:g} Hz | " + " | ".join(row) + " |")
    lines += [
        "",
        "## Coverage and cost of the weave",
        "",
        f"Coverage: mean `CoverageTracker` fraction of the {cfg.corridor_width_m:g} m corridor "
        "at 150-360 m ahead swept in the last 10 s (laser over bare ground, steady part of the "
        "flight). Cost over the steady part: realized heading amplitude (largest |heading - "
        "path course|; the commanded amplitude in brackets), peak bank, cross-track excursion "
        "(max / rms), "
        "extra ground-track length per distance made good.",
        "",
        "| amplitude | "
        + " | ".join(f"coverage {f:g} Hz" for f in cfg.rates_hz)
        + " | heading amp. (cmd.) | peak bank | cross-track max / rms | extra path |",
        "|---|" + "---|" * (len(cfg.rates_hz) + 4),
    ]
    for a in amps:
        c = result.costs[a]
        pred = a
        cov = " | ".join(f"{result.coverage[(a, f)]:.3f}" for f in cfg.rates_hz)
        lines.append(
            f"| ±{a:g}° | {cov} | {math.degrees(c.heading_amplitude_rad):.1f}° ({pred:.1f}°) | "
            f"{math.degrees(c.peak_bank_rad):.1f}° | {c.max_cross_track_m:.1f} / "
            f"{c.rms_cross_track_m:.1f} m | {100.0 * c.extra_path_fraction:.2f} % |"
        )
    if periods:
        row0 = periods[0]
        c0 = next(iter(row0.cells.values()))
        lines += [
            "",
            f"## Period sweep (±{c0.amplitude_deg:g}° commanded, radius {c0.radius_m:g} m)",
            "",
            "Placements along track scale with the period (two periods of warm-up and of span).",
            "",
            "| period | "
            + " | ".join(f"p {f:g} Hz" for f in cfg.rates_hz)
            + " | "
            + " | ".join(f"first >= {cfg.early_range_m:g} m, {f:g} Hz" for f in cfg.rates_hz)
            + " | "
            + " | ".join(f"coverage {f:g} Hz" for f in cfg.rates_hz)
            + " | heading amp. | peak bank | cross-track max | extra path |",
            "|---|" + "---|" * (3 * len(cfg.rates_hz) + 4),
        ]
        for row in periods:
            ps = " | ".join(_cell_text(row.cells[f]) for f in cfg.rates_hz)
            ps += " | " + " | ".join(
                _early_text(row.cells[f], cfg.early_range_m) for f in cfg.rates_hz
            )
            cov = " | ".join(f"{row.coverage[f]:.3f}" for f in cfg.rates_hz)
            c = row.cost
            lines.append(
                f"| {row.period_s:g} s | {ps} | {cov} | "
                f"{math.degrees(c.heading_amplitude_rad):.1f}° | "
                f"{math.degrees(c.peak_bank_rad):.1f}° | {c.max_cross_track_m:.1f} m | "
                f"{100.0 * c.extra_path_fraction:.2f} % |"
            )
    if winds:
        c0 = next(iter(winds[0].cells.values()))
        w_amps = list(winds[0].cells)
        lines += [
            "",
            f"## Crosswind (radius {c0.radius_m:g} m, {c0.rate_hz:g} Hz)",
            "",
            "A steady wind across the path: the follower holds the path's course, the nose and "
            "the body-fixed beam point upwind by the crab angle asin(w / V). Entries: a return "
            f"at >= {cfg.min_useful_range_m:g} m / first return at >= {cfg.early_range_m:g} m.",
            "",
            "| crosswind | crab | "
            + " | ".join(f"±{a:g}°" for a in w_amps)
            + " | default + crab |",
            "|---|---|" + "---|" * (len(w_amps) + 1),
        ]
        for row in winds:
            entries = [
                f"{_cell_text(row.cells[a])} / {_early_text(row.cells[a], cfg.early_range_m)}"
                for a in w_amps
            ]
            comp = row.compensated
            entries.append(
                f"±{comp.amplitude_deg:.1f}°: {_cell_text(comp)} / "
                f"{_early_text(comp, cfg.early_range_m)}"
            )
            lines.append(
                f"| {row.crosswind_mps:g} m/s | {math.degrees(row.crab_rad):.1f}° | "
                + " | ".join(entries)
                + " |"
            )
    text = headline(result)
    if winds:
        text += " " + wind_headline(winds)
    lines += [
        "",
        "## Headline",
        "",
        text,
        "",
        f"Wall time of the main grid: {result.wall_s:.0f} s on one core.",
        "",
    ]
    path.write_text("\n".join(lines), encoding="utf-8")


def write_png(result: StudyResult, path: Path) -> None:
    """Detection probability vs amplitude, a line per rate (Wilson bars), a panel per radius;
    top row: a return at >= the minimum useful range, bottom row: the first return already at
    >= the early range. The dotted line is the no-scan geometry r / (W/2)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cfg = result.config
    amps = np.array(cfg.amplitudes_deg)
    n_r = len(cfg.radii_m)
    fig, axes = plt.subplots(2, n_r, figsize=(4.2 * n_r, 7.0), sharey=True, squeeze=False)
    rows = (
        (f"P(a return at >= {cfg.min_useful_range_m:g} m)", None),
        (f"P(first return at >= {cfg.early_range_m:g} m)", cfg.early_range_m),
    )
    for (label, early), ax_row in zip(rows, axes, strict=True):
        for ax, r in zip(ax_row, cfg.radii_m, strict=True):
            for f in cfg.rates_hz:
                cells = [result.cells[(r, f, a)] for a in cfg.amplitudes_deg]
                if early is None:
                    stats = [(c.p, c.low, c.high) for c in cells]
                else:
                    stats = [
                        (k / c.n, lo, hi)
                        for c in cells
                        for k, lo, hi in (c.first_seen_beyond(early),)
                    ]
                p = np.array([s[0] for s in stats])
                err = np.array([[s[0] - s[1] for s in stats], [s[2] - s[0] for s in stats]])
                ax.errorbar(amps, p, yerr=err, marker="o", ms=4, capsize=3, label=f"{f:g} Hz")
            ax.axhline(min(1.0, r / (0.5 * cfg.corridor_width_m)), color="0.5", ls=":", lw=1)
            ax.set_title(f"cylinder radius {r:g} m", fontsize=10)
            ax.set_ylim(0.0, 1.02)
            ax.grid(alpha=0.3)
        ax_row[0].set_ylabel(label)
    for ax in axes[-1]:
        ax.set_xlabel("scan amplitude (deg, commanded)")
    axes[0][0].legend(title="laser rate", loc="lower right")
    fig.suptitle(
        f"One-point laser, {cfg.corridor_width_m:g} m corridor, weave period {cfg.period_s:g} s, "
        f"N = {cfg.n_per_cell} per point (Wilson 95 %)",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the study and write the table and the plot; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=StudyConfig().n_per_cell, help="placements/cell")
    parser.add_argument("--seed", type=int, default=StudyConfig().seed)
    parser.add_argument("--out-dir", type=Path, default=Path(__file__).resolve().parent)
    args = parser.parse_args(argv)
    config = StudyConfig(n_per_cell=args.n, seed=args.seed)

    def say(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    result = run_study(config, progress=say)
    periods = run_period_sweep(config, progress=say)
    winds = run_wind_sweep(config, progress=say)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    write_markdown(result, args.out_dir / "sensor_study.md", periods, winds)
    write_png(result, args.out_dir / "sensor_study.png")
    print(headline(result), wind_headline(winds))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
