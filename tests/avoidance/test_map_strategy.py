"""The map strategies flown with the real raycaster and laser: the map fills from perceived
samples, a replan swaps in a path that keeps the clearance from the mapped obstacle and rejoins;
the combined strategy drifts first; nothing happens in an empty world; same samples, same
paths."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from sna.avoidance.adapted_path import AdaptedPathConfig, Manoeuvre, ManoeuvreKind
from sna.avoidance.categories import AdvisoryLevel, Category, Direction
from sna.avoidance.detection import Detection
from sna.avoidance.map_strategy import (
    CombinedStrategy,
    DistanceTransformStrategy,
    MapManoeuvreKind,
    MapStrategyConfig,
    known_obstacle_matrix,
    mission_grid,
)
from sna.avoidance.replan import ReplanParams
from sna.avoidance.strategy import Advisory, Strategy, events_to_json
from sna.dynamics.interface import AircraftState
from sna.mapping.occupancy import GridSpec
from sna.paths.bezier import BezierPath
from sna.randomness import stream
from sna.sensing.laser import LaserConfig, LaserRangeFinder, PerceivedSample
from sna.world.raycast import Raycaster
from sna.world.shapes import VerticalCylinder, World

ORIGINAL = BezierPath.from_points([(0.0, 100.0), (400.0, 100.0), (800.0, 100.0), (1200.0, 100.0)])
SPEC = GridSpec.from_area(-50.0, -200.0, 1250.0, 400.0, 2.0)
TREE = (600.0, 100.0)
CLEARANCE_M = 20.0


def pose(t_s: float, e: float, n: float, course: float, v: float = 20.0) -> AircraftState:
    base = dict.fromkeys(AircraftState._fields, 0.0)
    base.update(
        t_s=t_s,
        east_m=e,
        north_m=n,
        up_m=50.0,
        heading_rad=course,
        v_east_mps=v * math.sin(course),
        v_north_mps=v * math.cos(course),
        airspeed_mps=v,
        alt_msl_m=50.0,
        battery_soc=1.0,
    )
    return AircraftState(**base)


@dataclass
class Flight:
    track: np.ndarray
    events: list = field(default_factory=list)
    paths: list = field(default_factory=list)
    samples: list = field(default_factory=list)  # (perceived sample, pose)

    def manoeuvres(self, kind: str) -> list[Manoeuvre]:
        return [e for e in self.events if isinstance(e, Manoeuvre) and e.kind == kind]


def fly(
    world: World,
    strategy: Strategy,
    *,
    t_end_s: float = 70.0,
    rate_hz: float = 10.0,
    finish: bool = True,
) -> Flight:
    """Stand-in flight along the current path at 20 m/s (the beam along the path tangent, as a
    perfect follower would fly), one laser sample and one update per sensor period; the
    strategy's ``finish`` at the end unless ``finish`` is False."""
    laser = LaserRangeFinder(LaserConfig(rate_hz=rate_hz), Raycaster(world), stream(7, "laser"))
    path, s = ORIGINAL, 0.0
    flight = Flight(np.empty((0, 3)))
    rows = []
    for k in range(round(t_end_s * rate_hz) + 1):
        t = k / rate_hz
        e, n = (float(c) for c in path.position(min(s, path.length_m)))
        te, tn = (float(c) for c in path.tangent(min(s, path.length_m)))
        if s > path.length_m:
            e, n = e + (s - path.length_m) * te, n + (s - path.length_m) * tn
        state = pose(t, e, n, math.atan2(te, tn))
        sample = laser.sample(state).perceived
        flight.samples.append((sample, state))
        strategy.on_sample(sample, state)
        decision = strategy.update(state)
        flight.events.extend(decision.events)
        rows.append((t, e, n))
        if decision.path is not None:
            path, s = decision.path, 0.0
            flight.paths.append((t, decision.path))
        if math.dist((e, n), ORIGINAL.end_m) <= 10.0:
            break
        s += 20.0 / rate_hz
    if finish:
        flight.events.extend(strategy.finish(rows[-1][0]))
    flight.track = np.array(rows)
    return flight


def brute_clearance_m(points: np.ndarray, occupied: np.ndarray) -> float:
    """Least distance from the points to every occupied cell's square (slow, obvious)."""
    iy, ix = np.nonzero(occupied)
    x0, y0 = SPEC.origin_enu_m
    c = SPEC.cell_m
    lo_x, lo_y = x0 + ix * c, y0 + iy * c
    dx = np.maximum(np.maximum(lo_x[None, :] - points[:, :1], points[:, :1] - lo_x - c), 0.0)
    dy = np.maximum(np.maximum(lo_y[None, :] - points[:, 1:], points[:, 1:] - lo_y - c), 0.0)
    return float(np.hypot(dx, dy).min())


def tree_world(*centres: tuple[float, float]) -> World:
    return World(
        obstacles=tuple(VerticalCylinder(i + 1, c, 5.0, 120.0) for i, c in enumerate(centres))
    )


@pytest.fixture(scope="module")
def dt_flight() -> tuple[Flight, DistanceTransformStrategy]:
    strategy = DistanceTransformStrategy(ORIGINAL, SPEC)
    return fly(tree_world(TREE), strategy), strategy


def test_the_map_fills_from_perceived_returns_of_the_tree(dt_flight) -> None:
    flight, strategy = dt_flight
    occ = strategy.grid.occupied
    assert occ.sum() >= 1
    assert np.array_equal(strategy.edt.occupied, occ)  # the EDT follows the grid
    xy = SPEC.centers_enu_m(np.argwhere(occ))
    # every occupied cell is at the tree's surface (range noise +-1 m, 2 m cells)
    assert np.all(np.abs(np.hypot(xy[:, 0] - TREE[0], xy[:, 1] - TREE[1]) - 5.0) < 4.0)
    assert len(strategy.update_cost_s) == len(flight.samples)  # one cost entry per sample
    assert 1 <= strategy.map_updates <= len(flight.samples)
    norm, origin, cell = strategy.danger_map()
    assert norm.shape == SPEC.shape and origin == SPEC.origin_enu_m and cell == SPEC.cell_m
    assert np.all(norm[occ] == 0.0) and norm.max() == 1.0 and norm.min() >= 0.0


def test_a_replan_keeps_the_clearance_from_the_mapped_tree_and_rejoins(dt_flight) -> None:
    flight, strategy = dt_flight
    replans = flight.manoeuvres("replan")
    assert len(replans) >= 1 and len(flight.paths) == len(replans)
    first = replans[0]
    assert first.kind is MapManoeuvreKind.REPLAN
    assert first.t_end_s > first.t_start_s  # ended when the junction was passed
    t_swap, path = flight.paths[0]
    assert t_swap == pytest.approx(first.t_start_s)
    result = strategy.last_replan
    assert result is not None and result.found
    occ = strategy.grid.occupied
    # the flown detour keeps the clearance from every mapped cell (dense check, all cells)
    detour = path.polyline(0.5)[: math.ceil(result.junction_s_m / 0.5)]
    assert brute_clearance_m(detour, occ) >= CLEARANCE_M
    # curvature within 1/R_min, tangent start
    u = np.linspace(0.0, 3.0 * path.segment_count, 20001) / 3.0
    s_u = path.s_at_parameter(u)
    kappa = np.abs(path.curvature_at_parameter(u))[s_u <= result.junction_s_m]
    assert float(kappa.max()) <= 1.0 / ReplanParams().min_turn_radius_m
    # rejoined: the flight ends back on the original path, at its end
    assert ORIGINAL.closest_point(flight.track[-1, 1:]).distance_m < 1e-6
    assert math.dist(flight.track[-1, 1:], ORIGINAL.end_m) <= 10.0
    # and the aircraft never came near the real tree
    d = np.hypot(flight.track[:, 1] - TREE[0], flight.track[:, 2] - TREE[1]) - 5.0
    assert float(d.min()) > CLEARANCE_M - 2.0


def test_the_replan_events_are_the_adapted_paths_structures(dt_flight) -> None:
    flight, _ = dt_flight
    det = [e for e in flight.events if isinstance(e, Detection)]
    adv = [e for e in flight.events if isinstance(e, Advisory)]
    assert det and det[0].range_m > 300.0 and det[0].category is Category.III
    assert det[0].direction is Direction.RIGHT  # straight path: the default side (right)
    assert flight.manoeuvres("replan")[0].direction is Direction.RIGHT
    assert flight.manoeuvres("replan")[0].category is Category.III
    assert [a.level for a in adv][:2] == [AdvisoryLevel.TA, AdvisoryLevel.RA]
    out = json.loads(json.dumps(events_to_json(flight.events)))
    assert out["manoeuvres"][0]["kind"] == "replan"
    assert out["detections"][0]["category"] == "III"


def test_combined_drifts_first_and_hands_over_to_the_replanned_path() -> None:
    strategy = CombinedStrategy(ORIGINAL, SPEC)
    flight = fly(tree_world(TREE), strategy)
    drifts = flight.manoeuvres("drift")
    replans = flight.manoeuvres("replan")
    assert drifts and replans
    assert drifts[0].kind is ManoeuvreKind.DRIFT
    assert drifts[0].t_start_s < replans[0].t_start_s
    # the drift lasted the handover delay, then the planner's path took over
    delay = MapStrategyConfig().handover_delay_s
    assert replans[0].t_start_s == pytest.approx(drifts[0].t_start_s + delay, abs=0.11)
    assert drifts[0].t_end_s == pytest.approx(replans[0].t_start_s)
    assert replans[0].direction is drifts[0].direction  # the side is kept
    assert not flight.manoeuvres("rejoin")  # the replanned path rejoined, not the drift
    assert len(drifts) == 1
    assert strategy.handovers == 1
    d = np.hypot(flight.track[:, 1] - TREE[0], flight.track[:, 2] - TREE[1]) - 5.0
    assert float(d.min()) > CLEARANCE_M - 2.0
    assert ORIGINAL.closest_point(flight.track[-1, 1:]).distance_m < 1e-6


def test_combined_hands_a_drift_that_cannot_clear_to_the_planner_at_once() -> None:
    """Issue 14, item 6: with a deviation bound too small to clear the tree (1 deg: no drift
    keeps 20 m from it), the drift asks for replanning and the hand-over comes at once, not
    after the handover delay; the bound is never passed."""
    adapted = AdaptedPathConfig(max_drift_rad=math.radians(1.0), deviation_step_rad=0.01)
    strategy = CombinedStrategy(ORIGINAL, SPEC, adapted)
    flight = fly(tree_world(TREE), strategy)
    drifts = flight.manoeuvres("drift")
    replans = flight.manoeuvres("replan")
    assert drifts and replans
    assert all(d.drift_deg <= 1.0 + 1e-9 for d in drifts)
    delay = MapStrategyConfig().handover_delay_s
    assert replans[0].t_start_s - drifts[0].t_start_s < 0.5 * delay
    d = np.hypot(flight.track[:, 1] - TREE[0], flight.track[:, 2] - TREE[1]) - 5.0
    assert float(d.min()) > CLEARANCE_M - 2.0


def test_combined_after_the_handover_drifts_only_for_a_threat_to_the_flown_path() -> None:
    strategy = CombinedStrategy(ORIGINAL, SPEC)
    flight = fly(tree_world(TREE), strategy, t_end_s=20.0, finish=False)
    assert strategy.handovers == 1 and strategy.mode == "map"
    path = flight.paths[-1][1]
    state = flight.samples[-1][1]
    t = state.t_s + 0.1
    here = np.array((state.east_m, state.north_m))
    # a return of the mapped tree (the flown path clears it): no drift
    to_tree = np.array(TREE) - here
    rng = float(np.hypot(*to_tree)) - 5.0
    u = to_tree / np.hypot(*to_tree)
    seen = PerceivedSample(t, (*here, 50.0), (float(u[0]), float(u[1]), 0.0), rng)
    strategy.on_sample(seen, state._replace(t_s=t))
    decision = strategy.update(state._replace(t_s=t))
    assert decision.path is None and strategy.mode == "map"
    assert not [e for e in decision.events if isinstance(e, (Detection, Manoeuvre))]
    # returns from right on the flown path ahead, 0.9 s of them (the motion known: static),
    # while the map may not replan (its rate limit): the immediate drift takes over again
    strategy.map._next_replan_s = t + 10.0
    s_here = path.closest_point(here).s_m
    ahead = path.position(s_here + 200.0)
    to_hit = ahead - here
    u = to_hit / np.hypot(*to_hit)
    events = []
    for _ in range(10):
        t += 0.1
        threat = PerceivedSample(t, (*here, 50.0), (float(u[0]), float(u[1]), 0.0), 200.0)
        strategy.on_sample(threat, state._replace(t_s=t))
        decision = strategy.update(state._replace(t_s=t))
        events.extend(decision.events)
        if decision.path is not None:
            break
    assert decision.path is not None and strategy.mode == "adapted"
    kinds = [e.kind for e in events if isinstance(e, Manoeuvre)]
    assert kinds == ["replan"]  # the replan record closed where the drift begins
    assert [e for e in events if isinstance(e, Detection)]


@pytest.mark.parametrize("kind", ["distance_transform", "combined"])
def test_no_avoidance_in_an_empty_world(kind: str) -> None:
    strategy: Strategy = (
        DistanceTransformStrategy(ORIGINAL, SPEC)
        if kind == "distance_transform"
        else CombinedStrategy(ORIGINAL, SPEC)
    )
    flight = fly(World(), strategy)
    assert flight.events == [] and flight.paths == []
    assert float(np.abs(flight.track[:, 2] - 100.0).max()) < 1e-9
    assert strategy.danger_map()[0].min() == 1.0  # type: ignore[attr-defined]


def test_a_tree_beside_the_path_is_mapped_but_not_avoided() -> None:
    """Fig. 7's lesson: the beam sees what is ahead in a turn, the map knows it is clear."""
    path = BezierPath.from_points([(0.0, 100.0), (400.0, 100.0), (700.0, 160.0), (900.0, 400.0)])
    strategy = DistanceTransformStrategy(path, SPEC)
    laser = LaserRangeFinder(LaserConfig(), Raycaster(tree_world((744.0, 170.0))), stream(3, "l"))
    for k in range(300):
        s = 2.0 * k
        e, n = (float(c) for c in path.position(s))
        te, tn = (float(c) for c in path.tangent(s))
        state = pose(k / 10.0, e, n, math.atan2(te, tn))
        strategy.on_sample(laser.sample(state).perceived, state)
        assert strategy.update(state).path is None
    occ = SPEC.centers_enu_m(np.argwhere(strategy.grid.occupied))
    assert occ.shape[0] >= 1  # the tree was seen and mapped ...
    assert float(np.hypot(occ[:, 0] - 744.0, occ[:, 1] - 170.0).max()) < 9.0
    assert strategy.replans == 0  # ... and left alone: the path passes 50 m from it


def test_same_samples_same_paths() -> None:
    a = fly(tree_world(TREE, (700.0, 60.0)), DistanceTransformStrategy(ORIGINAL, SPEC))
    replay = DistanceTransformStrategy(ORIGINAL, SPEC)
    paths, events = [], []
    for sample, state in a.samples:
        replay.on_sample(sample, state)
        decision = replay.update(state)
        events.extend(decision.events)
        if decision.path is not None:
            paths.append(decision.path)
    events.extend(replay.finish(a.samples[-1][1].t_s))
    assert len(paths) == len(a.paths) >= 1
    for p, (_, q) in zip(paths, a.paths, strict=True):
        assert np.array_equal(p.control_points, q.control_points)
    assert events == a.events


def test_offline_plan_around_a_known_tree_needs_no_replan_in_flight() -> None:
    known = np.zeros(SPEC.shape, dtype=bool)
    yy, xx = np.mgrid[0 : SPEC.shape[0], 0 : SPEC.shape[1]]
    xy = SPEC.centers_enu_m(np.stack([yy.ravel(), xx.ravel()], axis=1))
    known.ravel()[np.hypot(xy[:, 0] - TREE[0], xy[:, 1] - TREE[1]) <= 5.0] = True
    strategy = DistanceTransformStrategy(ORIGINAL, SPEC, prior_occupied=known)
    planned = strategy.initial_path
    assert planned is not ORIGINAL and strategy.replans == 1
    assert brute_clearance_m(planned.polyline(0.5), known) >= CLEARANCE_M
    np.testing.assert_allclose(planned.start_m, ORIGINAL.start_m)
    np.testing.assert_allclose(planned.end_m, ORIGINAL.end_m)
    flight = fly(tree_world(TREE), strategy)
    assert len(flight.paths) == 1 and flight.paths[0][0] == 0.0  # handed out at the first update
    assert flight.paths[0][1] is planned
    assert flight.manoeuvres("replan") == []  # the tree was never in the way
    d = np.hypot(flight.track[:, 1] - TREE[0], flight.track[:, 2] - TREE[1]) - 5.0
    assert float(d.min()) > CLEARANCE_M
    # the same with (iy, ix) cells
    cells = DistanceTransformStrategy(ORIGINAL, SPEC, prior_occupied=np.argwhere(known))
    assert np.array_equal(cells.initial_path.control_points, planned.control_points)


def test_with_the_kinematic_twin_and_the_path_follower() -> None:
    """The loop as the simulation wires it: kinematic twin at 120 Hz, the follower (blended
    swaps), the laser's exact sample times with interpolated poses."""
    from sna.dynamics.kinematic import KinematicAircraft, KinematicCommand, KinematicParams
    from sna.guidance.path_follower import PathFollower
    from sna.sensing.laser import interpolate_pose

    world = tree_world(TREE, (820.0, 85.0))
    aircraft = KinematicAircraft(
        KinematicParams(),
        east_m=0.0,
        north_m=100.0,
        alt_msl_m=50.0,
        heading_rad=math.pi / 2,
        airspeed_mps=20.0,
    )
    follower = PathFollower(ORIGINAL, alt_cmd_msl_m=50.0, airspeed_cmd_mps=20.0)
    laser = LaserRangeFinder(LaserConfig(rate_hz=10.0), Raycaster(world), stream(1, "laser"))
    strategy = DistanceTransformStrategy(ORIGINAL, SPEC)
    state = aircraft.state()
    xy, events = [], []
    for _ in range(round(70.0 / aircraft.dt_s)):
        command = follower.step(state, aircraft.dt_s)
        before = state
        state = aircraft.step(KinematicCommand(command.bank_cmd_rad, 20.0, 50.0))
        for sample in laser.samples_between(before, state):
            strategy.on_sample(sample.perceived, interpolate_pose(before, state, sample.t_s))
        decision = strategy.update(state)
        events.extend(decision.events)
        if decision.path is not None:
            follower.swap(decision.path)
        xy.append((state.east_m, state.north_m))
        if math.dist(xy[-1], ORIGINAL.end_m) <= 15.0:
            break
    events.extend(strategy.finish(state.t_s))
    track = np.array(xy)
    assert math.dist(xy[-1], ORIGINAL.end_m) <= 15.0
    assert strategy.replans >= 2  # one per tree
    for obstacle in world.obstacles:
        cx, cy = obstacle.centre_en_m
        assert float(np.min(np.hypot(track[:, 0] - cx, track[:, 1] - cy))) - 5.0 > 15.0
    assert ORIGINAL.closest_point(xy[-1]).distance_m < 3.0  # back on the original


def test_mission_grid_covers_the_path_with_its_margin() -> None:
    spec = mission_grid(ORIGINAL, cell_m=2.0, margin_m=300.0)
    x0, x1, y0, y1 = spec.extent_enu_m
    assert (x0, y0) == (-300.0, -200.0) and x1 >= 1500.0 and y1 >= 400.0
    assert x1 - 1500.0 < 2.0 and y1 - 400.0 < 2.0 and spec.cell_m == 2.0
    assert spec.inside(spec.cells_of(ORIGINAL.polyline(1.0))).all()


def test_known_obstacle_matrix_rasterizes_only_known_obstacles_at_flight_level() -> None:
    world = World(
        obstacles=(
            VerticalCylinder(1, TREE, 5.0, 120.0, known=True),
            VerticalCylinder(2, (300.0, 100.0), 5.0, 120.0),  # not known
            VerticalCylinder(3, (900.0, 100.0), 5.0, 20.0, known=True),  # below 50 m
        )
    )
    known = known_obstacle_matrix(world, SPEC, 50.0)
    xy = SPEC.centers_enu_m(np.argwhere(known))
    d = np.hypot(xy[:, 0] - TREE[0], xy[:, 1] - TREE[1])
    assert known.sum() > 20 and float(d.max()) <= 5.0 + SPEC.cell_m / math.sqrt(2.0)
    # every cell whose centre is inside the trunk is marked
    every = SPEC.centers_enu_m(np.argwhere(np.ones(SPEC.shape, dtype=bool)))
    inside = np.hypot(every[:, 0] - TREE[0], every[:, 1] - TREE[1]) <= 5.0
    assert known.ravel()[inside].all()
    strategy = DistanceTransformStrategy(ORIGINAL, SPEC, prior_occupied=known)
    assert strategy.initial_path is not ORIGINAL  # planned around the known tree only
    assert brute_clearance_m(strategy.initial_path.polyline(0.5), known) >= CLEARANCE_M
