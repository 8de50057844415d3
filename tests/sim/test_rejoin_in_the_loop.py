"""A rejoin ends back on the original path, and the aircraft flies the rejoin curve it planned
(issue 14, item 7), flown through run_scenario with both backends.

A family: a tower ahead of or beside a straight path (centre offsets 0 and ±6 m), at 15, 20
and 25 m/s, seeds varied, with and without the scan weave. An observer of the real loop keeps
the path each rejoin record swapped in (the planned rejoin curve) and the true track; each
rejoin record must end with the aircraft within 5 m of the original path (truth) and on its
course, and the flown track must stay within ``LAG_BOUND_M`` of the curve (plus the weave's own
swing about the path when it weaves). Before the fix the records ended 8-22 m off the path and
the track lagged the curve by 11-19 m (25-29 m with the weave at 25 m/s).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from sna.avoidance.adapted_path import Manoeuvre, ManoeuvreKind
from sna.guidance.scan import ScanParams, lateral_excursion_m
from sna.paths.bezier import BezierPath
from sna.scenario import LoadedScenario, load_scenario, parse_scenario
from sna.sim import Outcome, run_scenario

REPO = Path(__file__).resolve().parents[2]
END_TOLERANCE_M = 5.0
END_COURSE_DEG = 10.0
LAG_BOUND_M = 3.0
"""Largest distance (m) of the flown track from the planned rejoin curve, without a weave
(measured: at most 2.2 m kinematic, 1.6 m JSBSim; before: 5-19 m)."""
PAPER_LAG_BOUND_M = 7.0
WEAVE_FACTOR = 1.5
"""With the weave, the bound grows by this many times its open-loop lateral excursion (the
realized heading amplitude runs up to 1.1-1.3 times the command)."""

TEXT = """
schema_version = 2
name = "rejoin_family"
seed = {seed}
dynamics = "{dynamics}"
[sim]
duration_s = {duration}
[initial]
position_m = [0.0, 0.0]
alt_msl_m = 100.0
heading_deg = 90.0
airspeed_mps = {speed}
[path]
waypoints_m = [[0.0, 0.0], [1500.0, 0.0]]
alt_msl_m = 100.0
airspeed_mps = {speed}
[[sensors]]
kind = "laser"
id = "laser"
rate_hz = 10.0
boresight_elevation_deg = -0.6
[scan]
enabled = {weave}
[avoidance]
strategy = "{strategy}"
[[obstacles]]
kind = "cylinder"
id = 1
centre_en_m = [700.0, {offset}]
radius_m = {radius}
height_m = 300.0
"""


class RejoinWatch:
    """Watches the loop: the paths swapped in, each rejoin record with the true state at its
    end, and the true track at the control steps."""

    def __init__(self) -> None:
        self.paths: list[tuple[float, BezierPath]] = []
        self.track: list[tuple[float, float, float]] = []
        self.ends: list[tuple[Manoeuvre, Any]] = []

    def on_start(self, flight: Any) -> None:
        self.original = flight.path

    def on_path(self, flight: Any, path: BezierPath) -> None:
        self.paths.append((flight.state.t_s, path))

    def on_events(self, flight: Any, events: tuple[Any, ...]) -> None:
        for event in events:
            if isinstance(event, Manoeuvre) and event.kind is ManoeuvreKind.REJOIN:
                self.ends.append((event, flight.state))

    def on_samples(self, flight: Any, batch: Any) -> None:
        """Not watched."""

    def on_step(self, flight: Any) -> None:
        if flight.control_step:
            s = flight.state
            self.track.append((s.t_s, s.east_m, s.north_m))

    def on_finish(self, flight: Any, result: Any) -> Any:
        return result

    def on_abort(self, flight: Any) -> None:
        """Nothing to keep."""

    def curve(self, record: Manoeuvre) -> BezierPath:
        """The planned rejoin: the path swapped in when the record started."""
        return [p for t, p in self.paths if t <= record.t_start_s + 1e-9][-1]

    def lag_m(self, record: Manoeuvre) -> float:
        """Largest distance of the flown track from the planned curve during the record."""
        curve, hint, worst = self.curve(record), None, 0.0
        for t, e, n in self.track:
            if record.t_start_s <= t <= record.t_end_s:
                hint = curve.closest_point((e, n), hint)
                worst = max(worst, hint.distance_m)
        return worst


def fly(loaded: LoadedScenario, dynamics: str | None = None) -> tuple[Any, RejoinWatch]:
    watch = RejoinWatch()
    result = run_scenario(loaded, dynamics=dynamics, observers=(watch,))
    return result, watch


def family_run(
    dynamics: str,
    speed: float,
    offset: float,
    seed: int,
    weave: bool,
    strategy: str,
    duration_s: float | None = None,
) -> tuple[Any, RejoinWatch]:
    text = TEXT.format(
        dynamics=dynamics,
        speed=speed,
        offset=offset,
        radius=5.0 if offset == 0.0 else 8.0,
        seed=seed,
        weave="true" if weave else "false",
        strategy=strategy,
        duration=1500.0 / speed + 30.0 if duration_s is None else duration_s,
    )
    return fly(LoadedScenario(parse_scenario(text, source="r.toml"), Path("r.toml"), text))


def check_ends(result: Any, watch: RejoinWatch) -> list[float]:
    """Every rejoin record that ended in flight ends within 5 m of the original path (truth),
    on its course; returns the end offsets. ``rejoin_error_m`` is the last one's."""
    offsets = []
    starts = {m["t_start_s"] for m in result.manoeuvres if m["kind"] != "rejoin"}
    for record, state in watch.ends:
        if record.t_end_s >= result.sim_time_s:
            continue  # closed by the run's end: not a rejoin's end
        if round(record.t_end_s, 6) in starts:
            continue  # a new manoeuvre interrupted it
        cp = watch.original.closest_point((state.east_m, state.north_m))
        offsets.append(cp.distance_m)
        assert cp.distance_m <= END_TOLERANCE_M + 1e-9, (record, cp.distance_m)
        course = math.atan2(state.v_east_mps, state.v_north_mps)
        error = math.remainder(course - math.atan2(cp.tangent_east, cp.tangent_north), math.tau)
        assert abs(math.degrees(error)) <= END_COURSE_DEG, (record, math.degrees(error))
    last = result.manoeuvres[-1] if result.manoeuvres else None
    if last is not None and last["kind"] == "rejoin" and offsets:
        assert result.rejoin_error_m == pytest.approx(offsets[-1], abs=1e-6)
        assert result.rejoin_error_m <= END_TOLERANCE_M
    return offsets


FAMILY = [
    # (dynamics, speed m/s, tower centre offset m, seed, weave)
    *[
        ("kinematic", speed, offset, seed, False)
        for seed, (speed, offset) in enumerate(
            [(v, y) for v in (15.0, 20.0, 25.0) for y in (0.0, 6.0, -6.0)], start=1
        )
    ],
    ("kinematic", 15.0, -6.0, 3, True),
    ("kinematic", 20.0, 0.0, 4, True),
    ("kinematic", 25.0, 6.0, 5, True),
    ("jsbsim", 20.0, 0.0, 6, False),
    ("jsbsim", 25.0, -6.0, 7, False),
    ("jsbsim", 25.0, 6.0, 8, True),
]


@pytest.mark.parametrize(("dynamics", "speed", "offset", "seed", "weave"), FAMILY)
def test_a_rejoin_ends_on_the_path_and_the_track_follows_its_curve(
    dynamics: str, speed: float, offset: float, seed: int, weave: bool
) -> None:
    result, watch = family_run(dynamics, speed, offset, seed, weave, "adapted_path")
    assert result.outcome is Outcome.REACHED_GOAL
    assert watch.ends, "the family must rejoin for the test to mean anything"
    assert check_ends(result, watch), "a rejoin must end in flight"
    bound = LAG_BOUND_M
    if weave:
        bound += WEAVE_FACTOR * lateral_excursion_m(ScanParams(math.radians(8.0), 7.5), speed)
    for record, _ in watch.ends:
        assert watch.lag_m(record) <= bound, (record, watch.lag_m(record), bound)


@pytest.mark.parametrize("dynamics", ["kinematic", "jsbsim"])
@pytest.mark.parametrize("name", ["paper_fig5", "paper_fig7"])
def test_the_paper_scenarios_rejoin_on_the_path(name: str, dynamics: str) -> None:
    """The shipped Fig. 5 and Fig. 7 encounters (no weave): every rejoin ends within 5 m of
    the original path and the track stays near each curve (before: Fig. 7 ended 7.6-7.9 m off
    and lagged 10.4-10.8 m; Fig. 5 12.2-12.4 m off, 15-16 m). Fig. 5's rejoin starts 5.8 s into
    a 15° drift, with the aircraft still banked into it: PAPER_LAG_BOUND_M (measured 6.2 m
    kinematic, 5.3 m JSBSim; Fig. 7's 1.1 and 0.9 m)."""
    result, watch = fly(load_scenario(REPO / "scenarios" / f"{name}.toml"), dynamics)
    assert result.outcome is Outcome.REACHED_GOAL
    assert check_ends(result, watch)
    for record, _ in watch.ends:
        if record.t_end_s < result.sim_time_s:
            assert watch.lag_m(record) <= PAPER_LAG_BOUND_M, (record, watch.lag_m(record))


@pytest.mark.parametrize(("strategy", "speed"), [("bands", 20.0), ("vfh", 25.0)])
def test_the_baselines_rejoin_ends_on_the_path(strategy: str, speed: float) -> None:
    """The outside baselines' rejoin (the course hand-over) ends within 5 m of the path too,
    and the track follows its curve (which rolls out of the turn the course command left the
    aircraft in; before: bands 11.8 m off, 18.6 m of lag; vfh at 25 m/s 8.5 m, 22.5 m)."""
    result, watch = family_run("kinematic", speed, 0.0, 2, False, strategy)
    assert result.outcome is Outcome.REACHED_GOAL
    assert check_ends(result, watch)
    for record, _ in watch.ends:
        assert watch.lag_m(record) <= LAG_BOUND_M, (record, watch.lag_m(record))


@pytest.mark.parametrize("dynamics", ["kinematic", "jsbsim"])
def test_a_run_that_ends_while_rejoining_has_no_rejoin_error(dynamics: str) -> None:
    """The run times out 2 s into the rejoin: the record is closed by the run's end, the
    aircraft had not rejoined, and rejoin_error_m is null (before: the distance at the end)."""
    result, watch = family_run(dynamics, 20.0, 0.0, 3, False, "adapted_path")
    start = next(r.t_start_s for r, _ in watch.ends)
    result, _ = family_run(dynamics, 20.0, 0.0, 3, False, "adapted_path", start + 2.0)
    assert result.outcome is Outcome.TIMEOUT
    last = result.manoeuvres[-1]
    assert last["kind"] == "rejoin" and last["t_end_s"] == pytest.approx(result.sim_time_s)
    assert result.to_json()["rejoin_error_m"] is None
