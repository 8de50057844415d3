"""Encounters the loop was not tuned on (issue 14, items 1, 5 and 6), flown through the real loop
(:func:`sna.sim.run_scenario`) with both backends: small generated scenario texts that vary the
geometry, the speed and the seed.

- item 1: an obstacle is avoided only when it is in the way of the path still to be flown; one
  that the beam sees beside the path is tracked (TA) and nothing else happens;
- item 5: head-on and converging intruders at 5-25 m/s, ranged continuously for at least a
  second, are recognised as moving, with a time to go within 20 % of the truth at the first RA,
  and the TA comes before the RA;
- item 6: in clutter the deviation stays within its bound (30 deg) and one tree is one track
  (the hand-over of a drift that cannot clear is tested in test_map_strategy.py).
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import pytest

from sna.paths.bezier import BezierPath
from sna.scenario import LoadedScenario, parse_scenario
from sna.sim import Outcome, RunResult, run_scenario
from sna.world.build import build_world

DYNAMICS = ("kinematic", "jsbsim")


def fly(text: str, dynamics: str, name: str = "encounter.toml") -> RunResult:
    loaded = LoadedScenario(parse_scenario(text, source=name), Path(name), text)
    return run_scenario(loaded, dynamics=dynamics)


def header(
    *,
    seed: int,
    waypoints: list[tuple[float, float]],
    airspeed_mps: float,
    strategy: str,
    duration_s: float,
    rate_hz: float = 10.0,
    scan: bool = False,
) -> str:
    (x0, y0), (x1, y1) = waypoints[0], waypoints[1]
    heading = math.degrees(math.atan2(x1 - x0, y1 - y0))
    points = ", ".join(f"[{x:.3f}, {y:.3f}]" for x, y in waypoints)
    return f"""schema_version = 1
name = "encounter"
seed = {seed}
dynamics = "jsbsim"
[sim]
duration_s = {duration_s}
[initial]
position_m = [{x0}, {y0}]
alt_msl_m = 100.0
heading_deg = {heading:.6f}
airspeed_mps = {airspeed_mps}
[path]
waypoints_m = [{points}]
alt_msl_m = 100.0
airspeed_mps = {airspeed_mps}
[sensor]
rate_hz = {rate_hz}
[scan]
enabled = {"true" if scan else "false"}
[avoidance]
strategy = "{strategy}"
"""


def tower(oid: int, x: float, y: float, radius_m: float = 4.0) -> str:
    return f"""[[obstacles]]
kind = "cylinder"
id = {oid}
centre_en_m = [{x:.3f}, {y:.3f}]
radius_m = {radius_m}
height_m = 200.0
"""


def levels(result: RunResult, level: str) -> list[dict[str, Any]]:
    return [a for a in result.advisories if a["level"] == level]


# ------------------------------------------------------------------- item 1: what is in the way

# (waypoints, airspeed, seed): gentle turns left and right, three speeds
TURNS = [
    ([(0.0, 0.0), (400.0, 0.0), (800.0, 150.0), (1000.0, 500.0)], 20.0, 1),
    ([(0.0, 0.0), (400.0, 0.0), (800.0, -150.0), (1000.0, -500.0)], 16.0, 2),
    ([(0.0, 0.0), (450.0, 10.0), (850.0, 200.0), (1000.0, 600.0)], 24.0, 3),
]


def beside_the_turn(waypoints: list[tuple[float, float]]) -> tuple[float, float, float]:
    """Where the beam looks at s = 200 m: 350 m along the tangent; and how far that point lies
    from the path (the outside of the turn, like the old Fig. 7)."""
    path = BezierPath.from_points(waypoints)
    e, n = (float(c) for c in path.position(200.0))
    te, tn = (float(c) for c in path.tangent(200.0))
    x, y = e + 350.0 * te, n + 350.0 * tn
    return x, y, path.closest_point((x, y)).distance_m


@pytest.mark.parametrize("dynamics", DYNAMICS)
@pytest.mark.parametrize(("waypoints", "airspeed_mps", "seed"), TURNS)
def test_an_obstacle_beside_the_path_is_tracked_and_left_alone(
    dynamics: str, waypoints: list[tuple[float, float]], airspeed_mps: float, seed: int
) -> None:
    x, y, off_path_m = beside_the_turn(waypoints)
    assert off_path_m > 40.0  # the geometry: well outside the 20 m clearance
    text = header(
        seed=seed, waypoints=waypoints, airspeed_mps=airspeed_mps, strategy="adapted_path",
        duration_s=40.0,
    ) + tower(1, x, y)  # fmt: skip
    result = fly(text, dynamics)
    assert levels(result, "TA")  # seen and tracked ...
    assert not levels(result, "RA")  # ... and no resolution, no manoeuvre
    assert result.detections == () and result.manoeuvres == ()
    assert result.min_separation_m > 30.0


# (waypoints, airspeed, seed, offset of the tower from the path): straight enough for 360 m
# before the tower that the forward beam can see it (in a turn a single beam sees a point of
# the path only within sqrt(2 R / kappa): README, "Known limitations"); offsets within the
# tower radius (4 m), so that the beam on the path hits it
IN_THE_WAY = [
    ([(0.0, 0.0), (450.0, 0.0), (750.0, 2.0), (1000.0, 120.0), (1100.0, 400.0)], 20.0, 1, 0.0),
    ([(0.0, 0.0), (450.0, 0.0), (750.0, -3.0), (1000.0, -120.0), (1100.0, -400.0)], 16.0, 2, 2.5),
    ([(0.0, 0.0), (500.0, 10.0), (800.0, 15.0), (1000.0, 150.0), (1050.0, 450.0)], 24.0, 3, -3.0),
]


@pytest.mark.parametrize("dynamics", DYNAMICS)
@pytest.mark.parametrize(("waypoints", "airspeed_mps", "seed", "offset_m"), IN_THE_WAY)
def test_an_obstacle_in_the_way_is_avoided_once(
    dynamics: str,
    waypoints: list[tuple[float, float]],
    airspeed_mps: float,
    seed: int,
    offset_m: float,
) -> None:
    path = BezierPath.from_points(waypoints)
    (x, y), (nx, ny) = (
        tuple(float(c) for c in v) for v in (path.position(500.0), path.normal(500.0))
    )
    x, y = x + offset_m * nx, y + offset_m * ny
    base = dict(seed=seed, waypoints=waypoints, airspeed_mps=airspeed_mps, duration_s=40.0)
    result = fly(header(strategy="adapted_path", **base) + tower(1, x, y), dynamics)
    assert result.outcome is not Outcome.COLLISION
    assert result.min_separation_m > 10.0
    (ta,) = levels(result, "TA")
    ra = levels(result, "RA")
    assert ra and ta["t_s"] < ra[0]["t_s"]
    first = result.detections[0]
    assert first["obstacle_id"] == 1 and not first["moving"]
    assert first["category"] == "III"
    assert {d["track_id"] for d in result.detections} == {first["track_id"]}
    if dynamics == "kinematic":  # the same world flown without avoidance runs into it
        blind = fly(header(strategy="none", **base) + tower(1, x, y), dynamics)
        assert blind.outcome is Outcome.COLLISION or blind.min_separation_m < 5.0


# --------------------------------------------------------------------- item 5: movers as moving


def intruder(
    speed_mps: float, off_head_on_deg: float, y_cross_m: float, x_cross_m: float = 420.0
) -> str:
    """A sphere (radius 5 m) at the flight level whose straight track crosses the path line
    (north = ``y_cross_m``) at ``x_cross_m`` east 6 s after the start, moving at ``speed_mps``
    ``off_head_on_deg`` from head-on (0: head-on, westbound)."""
    a = math.radians(off_head_on_deg)
    ve, vn = -speed_mps * math.cos(a), speed_mps * math.sin(a)
    x0, y0 = x_cross_m - 6.0 * ve, y_cross_m - 6.0 * vn
    return f"""[[obstacles]]
kind = "sphere"
id = 1
centre_enu_m = [{x0:.3f}, {y0:.3f}, 100.0]
radius_m = 5.0
velocity_enu_mps = [{ve:.4f}, {vn:.4f}, 0.0]
"""


# (speed, angle from head-on, where it crosses the path line, airspeed, seed). The own
# airspeed stays near the paper's 20 m/s: on JSBSim the body-fixed beam points up by the trim
# pitch, which grows at lower speeds (at 18 m/s a 5 m sphere at the flight level is first hit
# at 160 m instead of 360 m); matching the twin's beam to JSBSim's is issue 14's item 3.
INTRUDERS = [
    (5.0, 0.0, 0.0, 20.0, 11),
    (15.0, 0.0, 2.0, 20.0, 12),
    (25.0, 0.0, -2.0, 21.0, 13),
    (8.0, 10.0, 0.0, 20.0, 14),
    (20.0, -6.0, 0.0, 20.0, 15),
]


@pytest.mark.parametrize("dynamics", DYNAMICS)
@pytest.mark.parametrize(("speed", "angle", "y_cross", "airspeed", "seed"), INTRUDERS)
def test_an_intruder_is_moving_with_its_time_to_go_and_ta_before_ra(
    dynamics: str, speed: float, angle: float, y_cross: float, airspeed: float, seed: int
) -> None:
    text = header(
        seed=seed, waypoints=[(0.0, 0.0), (1400.0, 0.0)], airspeed_mps=airspeed,
        strategy="adapted_path", duration_s=35.0,
    ) + intruder(speed, angle, y_cross)  # fmt: skip
    result = fly(text, dynamics)
    assert result.outcome is not Outcome.COLLISION
    assert result.min_separation_m > 10.0
    ta, ra = levels(result, "TA"), levels(result, "RA")
    assert ta and ra
    assert ta[0]["t_s"] < ra[0]["t_s"]  # first seen at ~360 m: time for both
    first = result.detections[0]
    assert first["t_s"] == ra[0]["t_s"] and first["obstacle_id"] == 1
    assert first["moving"] is True
    truth = first["time_to_go_truth_s"]
    assert truth is not None and first["time_to_go_s"] is not None
    assert abs(first["time_to_go_s"] - truth) <= 0.2 * truth
    assert first["time_to_go_s"] <= 10.0 or first["range_m"] < 150.0  # RA by time to go
    assert first["category"] == "I"


# ------------------------------------------------------------------------- item 6: clutter


def forest(seed: int, count: int, strip_m: float) -> str:
    return f"""[forest]
count = {count}
area_min_en_m = [150.0, {-strip_m}]
area_max_en_m = [900.0, {strip_m}]
radius_min_m = 2.0
radius_max_m = 5.0
height_m = 150.0
keep_clear_m = 120.0
"""


CLUTTER = [(21, 14, 120.0, 20.0), (22, 20, 150.0, 19.0), (23, 10, 80.0, 21.0)]


def one_tree_one_track(result: RunResult) -> None:
    tracks_of: dict[Any, set[int]] = defaultdict(set)
    trees_of: dict[int, set[Any]] = defaultdict(set)
    for d in result.detections:
        tracks_of[d["obstacle_id"]].add(d["track_id"])
        trees_of[d["track_id"]].add(d["obstacle_id"])
    assert all(len(v) == 1 for v in tracks_of.values()), dict(tracks_of)
    assert all(len(v) == 1 for v in trees_of.values()), dict(trees_of)


def hit_tree(text: str, result: RunResult) -> int:
    """The id of the tree nearest to where a collision ended the run (truth, for evaluation)."""
    loaded = LoadedScenario(parse_scenario(text), Path("encounter.toml"), text)
    world = build_world(loaded, loaded.scenario.seed)
    state = result.final_state
    assert state is not None
    return min(
        world.obstacles,
        key=lambda o: math.dist(o.centre_en_m, (state.east_m, state.north_m)),  # type: ignore[union-attr]
    ).id


@pytest.mark.parametrize("dynamics", DYNAMICS)
@pytest.mark.parametrize(("seed", "count", "strip_m", "airspeed"), CLUTTER)
@pytest.mark.parametrize("strategy", ["adapted_path", "distance_transform"])
def test_clutter_bounded_deviation_and_one_track_per_tree(
    dynamics: str,
    seed: int,
    count: int,
    strip_m: float,
    airspeed: float,
    strategy: str,
    request: pytest.FixtureRequest,
) -> None:
    """No runaway: every drift within 30 deg of the original course, one track per tree (and one
    tree per track). A collision may only be with a tree the loop never identified (a small
    tree the scan weave did not sweep in time: the weave's realized amplitude is issue 14's
    item 4); one it had avoided is never hit."""
    if strategy == "adapted_path" and seed == 23 and dynamics == "jsbsim":
        # a known failure, run and required to fail. Trees 1004 and 1006 (17.2 m apart, an
        # 8.6 m gap) are two tracks now (free space between them, sna.avoidance.free_space);
        # but the drift had committed to pass 1004 on the south before 1006 showed, and from
        # 117 m no drift within 30 deg clears 20 m: the best candidate threads the gap (3.8 m
        # predicted), which JSBSim flies 0.98 m from 1004. The adapted path alone has no
        # replanner to hand over to (the combined strategy has).
        request.applymarker(
            pytest.mark.xfail(
                strict=True,
                reason="the drift threads the 8.6 m gap between trees 1004 and 1006 (two tracks) "
                "and JSBSim passes 1004 at 0.98 m: no drift within the bound clears, no replanner",
            )
        )
    text = header(
        seed=seed, waypoints=[(0.0, 0.0), (1050.0, 0.0)], airspeed_mps=airspeed,
        strategy=strategy, duration_s=75.0, rate_hz=50.0, scan=True,
    ) + forest(seed, count, strip_m)  # fmt: skip
    result = fly(text, dynamics)
    drifts = [m["drift_deg"] for m in result.manoeuvres if m["kind"] == "drift"]
    assert max(drifts, default=0.0) <= 30.0 + 1e-9
    one_tree_one_track(result)
    assert result.detections  # the clutter was in the way
    if strategy != "adapted_path":
        return  # the planner's own misses (seed 22 collided before issue 14 too) are not item 6
    if result.outcome is Outcome.COLLISION:
        assert hit_tree(text, result) not in {d["obstacle_id"] for d in result.detections}
    else:
        assert result.outcome is Outcome.REACHED_GOAL


# (centre spacing across the path, stagger along it, airspeed, seed): a tree in the way and its
# neighbour beside it, 8-20 m apart (2.5-14.5 m of free gap between the trunks: clutter seed 23
# met 17.2 m and 8.6 m). The scan weave sweeps the beam from one into the other through the
# gap; with the 12 m gate alone the neighbour's first hit joined the first tree's track.
NEIGHBOURS = [
    (8.0, 0.0, 20.0, 31),
    (11.0, 3.0, 18.0, 32),
    (14.0, -2.0, 22.0, 33),
    (17.2, -1.2, 21.0, 34),
    (20.0, 4.0, 19.0, 35),
]


@pytest.mark.parametrize("dynamics", DYNAMICS)
@pytest.mark.parametrize(("spacing_m", "stagger_m", "airspeed", "seed"), NEIGHBOURS)
def test_neighbouring_trees_are_two_tracks(
    dynamics: str, spacing_m: float, stagger_m: float, airspeed: float, seed: int
) -> None:
    """Two trees side by side: one track each (one TA each: the adapted manager raises a TA
    for every new track, so a merge gives one and a split three), neither hit."""
    a = (520.0, 1.5)  # in the way
    b = (520.0 + stagger_m, a[1] - spacing_m)
    text = header(
        seed=seed, waypoints=[(0.0, 0.0), (1050.0, 0.0)], airspeed_mps=airspeed,
        strategy="adapted_path", duration_s=75.0, rate_hz=50.0, scan=True,
    ) + tower(1, *a, radius_m=3.0) + tower(2, *b, radius_m=2.5)  # fmt: skip
    result = fly(text, dynamics)
    one_tree_one_track(result)
    assert result.detections  # they were in the way
    assert len(levels(result, "TA")) == 2
    assert result.outcome is Outcome.REACHED_GOAL
