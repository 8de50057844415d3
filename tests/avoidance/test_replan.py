"""Replanning on the danger map: clearance from every mapped cell (dense, brute force),
curvature within 1/R_min, tangent start at the aircraft, exact rejoin, clear failure statuses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sna.avoidance.replan import (
    ReplanParams,
    ReplanResult,
    ReplanStatus,
    min_turn_radius_m,
    occupied_clearance_m,
    replan,
)
from sna.dynamics.interface import AircraftState
from sna.mapping.distance import euclidean_transform
from sna.mapping.occupancy import GridSpec
from sna.paths.bezier import BezierPath, head_control_points, tail_control_points

SPEC = GridSpec.from_area(-50.0, -250.0, 1250.0, 450.0, 2.0)
STRAIGHT = BezierPath.from_points([(0.0, 100.0), (400.0, 100.0), (800.0, 100.0), (1200.0, 100.0)])
CURVED = BezierPath.from_points([(0.0, 100.0), (400.0, 60.0), (800.0, 160.0), (1200.0, 100.0)])
R_MIN = min_turn_radius_m(20.0, math.radians(35.0))


def pose(e: float, n: float, course_rad: float, v: float = 20.0) -> AircraftState:
    base = dict.fromkeys(AircraftState._fields, 0.0)
    base.update(
        east_m=e,
        north_m=n,
        heading_rad=course_rad,
        v_east_mps=v * math.sin(course_rad),
        v_north_mps=v * math.cos(course_rad),
        airspeed_mps=v,
    )
    return AircraftState(**base)


def disks(spec: GridSpec, centres: list[tuple[float, float]], radius_m: float) -> np.ndarray:
    """Occupied cells: those whose centre lies within ``radius_m`` of a disk centre."""
    ny, nx = spec.shape
    yy, xx = np.mgrid[0:ny, 0:nx]
    xy = spec.centers_enu_m(np.stack([yy.ravel(), xx.ravel()], axis=1))
    occ = np.zeros(ny * nx, dtype=bool)
    for cx, cy in centres:
        occ |= np.hypot(xy[:, 0] - cx, xy[:, 1] - cy) <= radius_m
    return occ.reshape(spec.shape)


def brute_clearance_m(points: np.ndarray, occupied: np.ndarray, spec: GridSpec) -> float:
    """Slow obvious oracle: least distance from the points to every occupied cell's square."""
    iy, ix = np.nonzero(occupied)
    x0, y0 = spec.origin_enu_m
    c = spec.cell_m
    lo_x, lo_y = x0 + ix * c, y0 + iy * c
    best = math.inf
    for chunk in np.array_split(points, max(1, points.shape[0] // 200)):
        dx = np.maximum(np.maximum(lo_x[None, :] - chunk[:, :1], chunk[:, :1] - lo_x - c), 0.0)
        dy = np.maximum(np.maximum(lo_y[None, :] - chunk[:, 1:], chunk[:, 1:] - lo_y - c), 0.0)
        best = min(best, float(np.hypot(dx, dy).min()))
    return best


def detour_of(result: ReplanResult) -> BezierPath:
    """The detour part of the result's path (the segments up to the junction)."""
    assert result.path is not None
    u = float(result.path.parameter_at_s(result.junction_s_m))
    k = round(u)
    assert abs(u - k) < 1e-6  # the junction is a segment joint
    return BezierPath(result.path.control_points[: 3 * k + 1])


def check_flyable(
    result: ReplanResult,
    aircraft: AircraftState,
    original: BezierPath,
    occupied: np.ndarray,
    params: ReplanParams,
) -> None:
    """Every promise of a found replan, checked independently of the planner's own checks."""
    assert result.found and result.path is not None
    path = result.path
    detour = detour_of(result)
    # starts at the aircraft, tangent to its course
    np.testing.assert_allclose(path.start_m, (aircraft.east_m, aircraft.north_m), atol=1e-9)
    t0 = path.tangent(0.0)
    course = (math.sin(aircraft.course_rad), math.cos(aircraft.course_rad))
    assert float(np.dot(t0, course)) > 1.0 - 1e-9
    # curvature within 1/R_min everywhere on the detour (eq. (3), dense in the parameter)
    u = np.linspace(0.0, detour.segment_count, detour.segment_count * 2000 + 1)
    kappa = np.abs(detour.curvature_at_parameter(u))
    assert float(kappa.max()) <= params.curvature_fraction / params.min_turn_radius_m
    assert params.curvature_fraction <= 1.0  # so never beyond 1 / R_min
    # clearance from every mapped cell (0.25 m polyline against every occupied square)
    dense = detour.polyline(0.25)
    assert brute_clearance_m(dense, occupied, SPEC) >= result.clearance_m
    # rejoins: the junction lies on the original, tangent to it, and the rest IS the original
    s_r = result.rejoin_s_m
    junction = path.position(result.junction_s_m)
    np.testing.assert_allclose(junction, original.position(s_r), atol=1e-6)
    assert float(np.dot(path.tangent(result.junction_s_m), original.tangent(s_r))) > 1 - 1e-9
    rest = np.linspace(result.junction_s_m, path.length_m, 50)
    along = s_r + (rest - result.junction_s_m)
    np.testing.assert_allclose(path.position(rest), original.position(along), atol=1e-6)
    np.testing.assert_allclose(path.end_m, original.end_m, atol=1e-9)
    assert path.length_m - result.junction_s_m == pytest.approx(original.length_m - s_r, abs=1e-6)


def test_r_min_is_the_coordinated_turn_radius() -> None:
    assert R_MIN == pytest.approx(400.0 / (9.80665 * math.tan(math.radians(35.0))))
    assert 58.0 < R_MIN < 58.5
    assert ReplanParams().min_turn_radius_m == pytest.approx(R_MIN)


def test_an_obstacle_on_the_path_gets_a_flyable_detour_that_rejoins() -> None:
    occ = disks(SPEC, [(600.0, 100.0)], 5.0)
    aircraft = pose(250.0, 100.0, math.pi / 2)
    params = ReplanParams()
    result = replan(euclidean_transform(occ), SPEC, aircraft, STRAIGHT, params=params)
    check_flyable(result, aircraft, STRAIGHT, occ, params)
    assert result.clearance_m == 20.0
    assert result.min_clearance_m >= 20.0
    assert result.rejoin_s_m > 600.0 + 20.0  # beyond the obstacle
    # the reported clearance is the oracle's on the planner's own polyline spacing
    poly = detour_of(result).polyline(1.0)
    assert occupied_clearance_m(poly, occ, SPEC, 40.0).min() == pytest.approx(
        brute_clearance_m(poly, occ, SPEC), abs=1e-9
    )


@pytest.mark.parametrize(("side", "sign"), [("left", 1.0), ("right", -1.0)])
def test_the_preferred_side_is_kept(side: str, sign: float) -> None:
    occ = disks(SPEC, [(600.0, 100.0)], 5.0)
    aircraft = pose(250.0, 100.0, math.pi / 2)
    params = ReplanParams()
    result = replan(
        euclidean_transform(occ), SPEC, aircraft, STRAIGHT, params=params, prefer_side=side
    )
    check_flyable(result, aircraft, STRAIGHT, occ, params)
    assert sign * result.max_offset_m > 20.0
    # the virtual wall was seen by the search only: the clearance is from the real cells
    assert result.min_clearance_m < 40.0


@settings(
    max_examples=12,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
)
@given(
    curved=st.booleans(),
    obstacles=st.lists(
        st.tuples(st.floats(480.0, 760.0), st.floats(-30.0, 30.0)), min_size=1, max_size=3
    ),
    radius_m=st.floats(2.0, 8.0),
    x0=st.floats(150.0, 300.0),
    offset_m=st.floats(-10.0, 10.0),
    course_off_deg=st.floats(-15.0, 15.0),
    clearance_m=st.sampled_from([15.0, 20.0, 25.0]),
)
def test_invariants_over_random_layouts(
    curved: bool,
    obstacles: list[tuple[float, float]],
    radius_m: float,
    x0: float,
    offset_m: float,
    course_off_deg: float,
    clearance_m: float,
) -> None:
    original = CURVED if curved else STRAIGHT
    centres = []
    for x, dy in obstacles:
        cp = original.closest_point((x, 100.0))
        centres.append((cp.east_m - dy * cp.tangent_north, cp.north_m + dy * cp.tangent_east))
    occ = disks(SPEC, centres, radius_m)
    cp = original.closest_point((x0, 100.0))
    course = math.atan2(cp.tangent_east, cp.tangent_north) + math.radians(course_off_deg)
    aircraft = pose(
        cp.east_m - offset_m * cp.tangent_north, cp.north_m + offset_m * cp.tangent_east, course
    )
    params = ReplanParams(clearance_m=clearance_m, saturation_m=60.0)
    result = replan(euclidean_transform(occ), SPEC, aircraft, original, params=params)
    assert result.found, result.status  # open space on both sides: always possible
    check_flyable(result, aircraft, original, occ, params)
    assert result.clearance_m == clearance_m


def test_no_way_through_is_a_status_not_an_exception() -> None:
    occ = np.zeros(SPEC.shape, dtype=bool)
    ix = SPEC.cells_of(np.array([[600.0, 0.0]]))[0, 1]
    occ[:, ix] = True  # a wall across the whole map
    result = replan(euclidean_transform(occ), SPEC, pose(250.0, 100.0, math.pi / 2), STRAIGHT)
    assert result.status in (ReplanStatus.NO_PATH, ReplanStatus.NO_REJOIN)
    assert not result.found and result.path is None


def test_a_blocked_original_without_free_point_ahead_is_no_rejoin() -> None:
    occ = disks(SPEC, [(x, 100.0) for x in np.arange(500.0, 1250.0, 20.0)], 5.0)
    result = replan(euclidean_transform(occ), SPEC, pose(250.0, 100.0, math.pi / 2), STRAIGHT)
    assert result.status is ReplanStatus.NO_REJOIN
    assert result.path is None


def test_outside_the_map_and_next_to_an_obstacle() -> None:
    occ = disks(SPEC, [(600.0, 100.0)], 5.0)
    dist = euclidean_transform(occ)
    outside = replan(dist, SPEC, pose(-100.0, 100.0, math.pi / 2), STRAIGHT)
    assert outside.status is ReplanStatus.OUTSIDE_GRID
    touching = replan(dist, SPEC, pose(590.0, 100.0, math.pi / 2), STRAIGHT)
    assert touching.status is ReplanStatus.START_BLOCKED
    assert touching.path is None


def test_an_obstacle_seen_late_gets_an_escape_with_the_clearance_the_start_allows() -> None:
    # 16 m beside the aircraft: within the 20 m clearance, yet not touching
    occ = disks(SPEC, [(300.0, 84.0), (520.0, 100.0)], 3.0)
    aircraft = pose(300.0, 100.0, math.pi / 2)
    params = ReplanParams()
    result = replan(euclidean_transform(occ), SPEC, aircraft, STRAIGHT, params=params)
    assert result.found
    assert params.escape_clearance_m <= result.clearance_m < params.clearance_m
    check_flyable(result, aircraft, STRAIGHT, occ, params)


def test_same_inputs_same_path() -> None:
    occ = disks(SPEC, [(600.0, 100.0), (660.0, 80.0)], 5.0)
    dist = euclidean_transform(occ)
    a = replan(dist, SPEC, pose(250.0, 100.0, math.pi / 2), CURVED)
    b = replan(dist.copy(), SPEC, pose(250.0, 100.0, math.pi / 2), CURVED)
    assert a.found and b.found and a.path is not None and b.path is not None
    assert np.array_equal(a.path.control_points, b.path.control_points)


@pytest.mark.parametrize("s_m", [1.0, 123.4, 400.0, 977.7])
def test_head_and_tail_split_the_path_exactly(s_m: float) -> None:
    head = BezierPath(head_control_points(CURVED, s_m))
    tail = BezierPath(tail_control_points(CURVED, s_m))
    assert head.length_m == pytest.approx(s_m, abs=1e-6)
    assert head.length_m + tail.length_m == pytest.approx(CURVED.length_m, abs=1e-6)
    s_h = np.linspace(0.0, s_m, 40)
    np.testing.assert_allclose(head.position(s_h), CURVED.position(s_h), atol=1e-6)
    s_t = np.linspace(0.0, tail.length_m, 40)
    np.testing.assert_allclose(tail.position(s_t), CURVED.position(s_m + s_t), atol=1e-6)


def test_params_reject_nonsense() -> None:
    from sna.errors import InputError

    for kwargs in (
        {"clearance_m": -1.0},
        {"speed_mps": 0.0},
        {"bank_limit_rad": 0.0},
        {"plan_margins_m": ()},
        {"rejoin_candidates": 0},
        {"check_step_m": 10.0},
    ):
        with pytest.raises(InputError):
            ReplanParams(**kwargs)  # type: ignore[arg-type]
