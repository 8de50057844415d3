"""Bézier paths: eq. (1)–(3), the interpolating variant, arc length and closest point."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from sna.errors import InputError
from sna.paths import (
    BezierPath,
    PathConstruction,
    bspline_control_points,
    interpolating_control_points,
)

# The paper's Fig. 3 (two segments) and Fig. 4 / Fig. 7 (start (100, 100), end (1000, 700)).
# scenarios/paper_fig4.toml carries FIG4_POINTS with construction = "bspline".
FIG3_POINTS = ((100.0, 100.0), (300.0, 400.0), (600.0, 200.0))
FIG4_POINTS = ((100.0, 100.0), (400.0, 100.0), (850.0, 102.0), (1000.0, 400.0), (1000.0, 700.0))
FIG4_MIN_TURN_RADIUS_M = 150.0

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def point_sets(draw: st.DrawFn, min_points: int = 2, max_points: int = 7) -> np.ndarray:
    """2 … 7 points in a 2 km square, neighbours at least 20 m apart."""
    n = draw(st.integers(min_points, max_points))
    coord = st.floats(-1000.0, 1000.0, allow_nan=False, allow_infinity=False)
    pts = np.array(draw(st.lists(st.tuples(coord, coord), min_size=n, max_size=n)))
    assume(np.all(np.hypot(*np.diff(pts, axis=0).T) > 20.0))
    return pts


def build(points: np.ndarray, construction: PathConstruction) -> BezierPath:
    try:
        path = BezierPath.from_points(points, construction)
    except InputError:
        assume(False)
        raise
    # Near-cusps (points doubling back) make the parameter speed vanish; skip those.
    assume(path.min_turn_radius_m() > 0.5)
    return path


constructions = st.sampled_from(list(PathConstruction))


def test_eq2_control_points_of_fig3_by_hand() -> None:
    b = bspline_control_points(FIG3_POINTS)
    expected = np.array(
        [
            (100.0, 100.0),  # b0 = d0
            (500.0 / 3.0, 200.0),  # (2 d0 + d1) / 3
            (700.0 / 3.0, 300.0),  # (d0 + 2 d1) / 3
            (1900.0 / 6.0, 1900.0 / 6.0),  # (d0 + 4 d1 + d2) / 6
            (400.0, 1000.0 / 3.0),  # (2 d1 + d2) / 3
            (1500.0 / 3.0, 800.0 / 3.0),  # (d1 + 2 d2) / 3
            (600.0, 200.0),  # b_3m = d2 (printed b_2m in the paper)
        ]
    )
    np.testing.assert_allclose(b, expected, rtol=0, atol=1e-12)
    assert b.shape == (3 * 2 + 1, 2)


def test_single_segment_is_the_straight_line() -> None:
    path = BezierPath.from_points([(0.0, 0.0), (300.0, 400.0)])
    assert path.length_m == pytest.approx(500.0, rel=1e-12)
    assert path.max_abs_curvature() == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(path.position(250.0), (150.0, 200.0), atol=1e-9)


def test_heading_convention_clockwise_from_north() -> None:
    east = BezierPath.from_points([(0.0, 0.0), (100.0, 0.0)])
    north = BezierPath.from_points([(0.0, 0.0), (0.0, 100.0)])
    west = BezierPath.from_points([(0.0, 0.0), (-100.0, 0.0)])
    assert east.heading(10.0) == pytest.approx(math.pi / 2)
    assert north.heading(10.0) == pytest.approx(0.0)
    assert west.heading(10.0) == pytest.approx(-math.pi / 2)
    np.testing.assert_allclose(east.normal(10.0), (0.0, 1.0), atol=1e-12)  # left of east = north


def test_left_turn_has_positive_curvature_right_turn_negative() -> None:
    left = BezierPath.from_points([(0.0, 0.0), (500.0, 0.0), (500.0, 500.0)])  # east, then north
    right = BezierPath.from_points([(0.0, 0.0), (500.0, 0.0), (500.0, -500.0)])  # east, then south
    s = np.linspace(1.0, left.length_m - 1.0, 200)
    assert np.all(left.curvature(s) > 0.0)
    assert np.all(right.curvature(s) < 0.0)


@SETTINGS
@given(point_sets(), constructions)
def test_end_points_and_zero_end_curvature(
    points: np.ndarray, construction: PathConstruction
) -> None:
    path = build(points, construction)
    scale = 1.0 + float(np.max(np.abs(points)))
    np.testing.assert_allclose(path.position(0.0), points[0], atol=1e-9 * scale)
    np.testing.assert_allclose(path.position(path.length_m), points[-1], atol=1e-9 * scale)
    assert path.segment_count == len(points) - 1
    kappa_ends = path.curvature_at_parameter(np.array([0.0, float(path.segment_count)]))
    np.testing.assert_allclose(kappa_ends, 0.0, atol=1e-9)


@SETTINGS
@given(point_sets(min_points=3), constructions)
def test_c1_c2_continuity_at_joints(points: np.ndarray, construction: PathConstruction) -> None:
    path = build(points, construction)
    joints = np.arange(1, path.segment_count, dtype=float)
    p_l, d1_l, d2_l = path.derivatives_at_parameter(joints, side="left")
    p_r, d1_r, d2_r = path.derivatives_at_parameter(joints, side="right")
    scale = 1.0 + float(np.max(np.abs(points)))
    np.testing.assert_allclose(p_l, p_r, atol=1e-9 * scale)
    np.testing.assert_allclose(d1_l, d1_r, atol=1e-9 * scale)
    np.testing.assert_allclose(d2_l, d2_r, atol=1e-8 * scale)
    # Interior of a segment: the left and right evaluations agree trivially; at the joints they
    # come from different segments' coefficients, so the check above is not vacuous.
    b = path.control_points
    np.testing.assert_allclose(b[3:-1:3], 0.5 * (b[2:-2:3] + b[4::3]), atol=1e-9 * scale)


@SETTINGS
@given(point_sets(min_points=3), st.integers(0, 10**6))
def test_interpolating_variant_passes_through_every_waypoint(points: np.ndarray, seed: int) -> None:
    path = build(points, PathConstruction.INTERPOLATE)
    b = interpolating_control_points(points)
    scale = 1.0 + float(np.max(np.abs(points)))
    np.testing.assert_allclose(b[::3], points, atol=1e-9 * scale)  # joints on the waypoints
    for w in points:
        assert path.closest_point(w).distance_m < 1e-6 * scale


@SETTINGS
@given(point_sets(), constructions, st.floats(0.0, 1.0))
def test_curvature_sign_matches_turning_direction(
    points: np.ndarray, construction: PathConstruction, frac: float
) -> None:
    path = build(points, construction)
    ds = 0.1  # m
    s = frac * (path.length_m - ds)
    t0, t1 = path.tangent(np.array([s, s + ds]))
    turn = t0[0] * t1[1] - t0[1] * t1[0]  # sin of the tangent's counter-clockwise rotation
    kappa = float(path.curvature(s + 0.5 * ds))
    assume(abs(kappa) * ds > 1e-8)  # away from inflections
    assert math.copysign(1.0, turn) == math.copysign(1.0, kappa)
    # and the magnitude: rotation / distance ≈ |kappa|
    assert abs(math.asin(max(-1.0, min(1.0, turn))) / ds) == pytest.approx(abs(kappa), rel=0.05)


@SETTINGS
@given(point_sets(), constructions)
def test_arc_length_matches_dense_polyline(
    points: np.ndarray, construction: PathConstruction
) -> None:
    path = build(points, construction)
    u = np.linspace(0.0, path.segment_count, path.segment_count * 20000 + 1)
    pos, _, _ = path.derivatives_at_parameter(u)
    polyline_m = float(np.sum(np.hypot(*np.diff(pos, axis=0).T)))
    assert path.length_m == pytest.approx(polyline_m, rel=1e-6)
    # arc-length parametrization: s -> u -> s round trip and unit speed in s
    s = np.linspace(0.0, path.length_m, 57)
    np.testing.assert_allclose(path.s_at_parameter(path.parameter_at_s(s)), s, atol=1e-7)
    step = 0.01  # m; radius >= 0.5 m keeps the chord within 2e-5 of the arc
    chord = np.hypot(*(path.position(s[:-1] + step) - path.position(s[:-1])).T)
    np.testing.assert_allclose(chord, step, rtol=1e-4)


@SETTINGS
@given(point_sets(), constructions, st.floats(-1500.0, 1500.0), st.floats(-1500.0, 1500.0))
def test_closest_point_is_locally_and_globally_optimal(
    points: np.ndarray, construction: PathConstruction, east: float, north: float
) -> None:
    path = build(points, construction)
    cp = path.closest_point((east, north))
    q = np.array((east, north))
    # locally optimal: no nearby arc length is nearer
    nearby = np.clip(cp.s_m + np.array([-1.0, -0.1, -0.01, 0.01, 0.1, 1.0]), 0.0, path.length_m)
    d_near = np.hypot(*(path.position(nearby) - q).T)
    assert np.all(d_near >= cp.distance_m - 1e-7)
    # globally optimal (no hint): matches brute force on a dense sampling
    u = np.linspace(0.0, path.segment_count, path.segment_count * 4000 + 1)
    pos, _, _ = path.derivatives_at_parameter(u)
    brute = float(np.min(np.hypot(*(pos - q).T)))
    assert cp.distance_m <= brute + 1e-6
    # the reported frame and cross-track agree with the vectorized evaluation
    np.testing.assert_allclose((cp.east_m, cp.north_m), path.position(cp.s_m), atol=1e-4)
    n = path.normal(cp.s_m)
    # the normal is re-evaluated at cp.s_m (arc length -> parameter and back): its direction
    # agrees to ~1e-9 rad, which a point 1.5 km away turns into ~1e-6 m, hence the relative term
    assert cp.cross_track_m == pytest.approx(
        float(np.dot(q - (cp.east_m, cp.north_m), n)), rel=1e-8, abs=1e-6
    )
    assert abs(cp.cross_track_m) == pytest.approx(cp.distance_m, abs=1e-6) or cp.s_m in (
        0.0,
        pytest.approx(path.length_m),
    )


def test_closest_point_incremental_tracks_an_offset_flight() -> None:
    path = BezierPath.from_points(FIG4_POINTS)
    s_true = np.arange(0.0, path.length_m, 0.4)  # 20 m/s at 50 Hz
    pos = path.position(s_true) + 30.0 * path.normal(s_true)  # 30 m left of the path
    cp = path.closest_point(pos[0])
    for q, s in zip(pos[1:], s_true[1:], strict=True):
        cp = path.closest_point(q, cp)
        assert cp.s_m == pytest.approx(s, abs=1e-6)
        assert cp.cross_track_m == pytest.approx(30.0, abs=1e-6)


def test_closest_point_with_stale_far_hint_falls_back_to_global() -> None:
    # A hairpin: the local minimum near the stale hint is not the nearest branch.
    path = BezierPath.from_points([(0.0, 0.0), (1000.0, 0.0), (1000.0, 600.0), (0.0, 600.0)])
    q = (200.0, 560.0)  # 40 m from the return leg, ~560 m from the outbound leg
    local = path.closest_point(q, hint=10.0, far_m=1e9)  # no fallback allowed
    fallback = path.closest_point(q, hint=10.0)
    assert local.distance_m > 400.0
    assert fallback.distance_m < 60.0
    assert fallback.distance_m == pytest.approx(path.closest_point(q).distance_m)


@SETTINGS
@given(
    point_sets(min_points=1, max_points=5),
    constructions,
    st.floats(-math.pi, math.pi),
    st.floats(-200.0, 200.0),
    st.floats(-200.0, 200.0),
)
def test_from_state_starts_at_the_position_along_the_heading(
    waypoints: np.ndarray,
    construction: PathConstruction,
    heading: float,
    east: float,
    north: float,
) -> None:
    start = np.array((east, north))
    assume(float(np.hypot(*(waypoints[0] - start))) > 20.0)
    try:
        path = BezierPath.from_state(start, heading, waypoints, construction=construction)
    except InputError:
        assume(False)
        raise
    np.testing.assert_allclose(path.position(0.0), start, atol=1e-9)
    np.testing.assert_allclose(path.position(path.length_m), waypoints[-1], atol=1e-6)
    err = (float(path.heading(0.0)) - heading + math.pi) % (2.0 * math.pi) - math.pi
    assert abs(err) < 1e-9
    assert float(path.curvature(0.0)) == pytest.approx(0.0, abs=1e-9)
    if construction is PathConstruction.INTERPOLATE:
        for w in waypoints:
            assert path.closest_point(w).distance_m < 1e-6


@pytest.mark.parametrize(
    ("points", "match"),
    [
        ([(0.0, 0.0)], "at least 2"),
        ([(0.0, 0.0), (0.0, 0.0), (1.0, 1.0)], "coincide"),
        ([(0.0, 0.0), (math.nan, 1.0)], "finite"),
        ([(0.0, 0.0), (100.0, 0.0), (0.0, 0.0)], "cusp"),
        ([[0.0, 1.0, 2.0]], "pairs"),
    ],
)
def test_bad_points_are_input_errors(points: list, match: str) -> None:
    with pytest.raises(InputError, match=match):
        BezierPath.from_points(points)


def test_fig4_path_turn_radius_and_fig7_geometry() -> None:
    path = BezierPath.from_points(FIG4_POINTS, "bspline")
    np.testing.assert_allclose(path.position(0.0), (100.0, 100.0), atol=1e-9)
    np.testing.assert_allclose(path.position(path.length_m), (1000.0, 700.0), atol=1e-9)
    radius = path.min_turn_radius_m(samples_per_segment=2000)
    assert radius >= FIG4_MIN_TURN_RADIUS_M
    assert radius == pytest.approx(276.9, abs=0.5)  # the value quoted in the report
    # Fig. 7: at B = (349, 100) the path runs east along y = 100 and curves left (kappa > 0).
    cp = path.closest_point((349.0, 100.0))
    assert abs(cp.north_m - 100.0) < 0.5
    assert abs(float(path.heading(cp.s_m)) - math.pi / 2.0) < math.radians(0.5)
    assert cp.curvature_1pm > 0.0
    # the whole path is one left turn: kappa >= 0 everywhere (so the sign at B is robust)
    assert float(path.curvature(np.linspace(0.0, path.length_m, 5000)).min()) >= -1e-12


def test_path_is_immutable_value() -> None:
    path = BezierPath.from_points(FIG3_POINTS)
    with pytest.raises(ValueError, match="read-only"):
        path.control_points[0, 0] = 5.0
    with pytest.raises(AttributeError):
        path.length_m = 3.0  # type: ignore[misc]
    assert path == BezierPath(bspline_control_points(FIG3_POINTS))
    assert hash(path) == hash(BezierPath(path.control_points))


def _outcome(search: Callable[[], object]) -> object:
    """The search's answer with NaN written as None (so equal answers compare equal), or the
    type of the error it raised."""
    try:
        answer = search()
    except (ValueError, IndexError) as error:
        return type(error)
    assert isinstance(answer, tuple)
    return tuple(None if x != x else x for x in answer)


@SETTINGS
@given(
    point_sets(),
    constructions,
    st.lists(
        st.tuples(
            st.floats(-1500.0, 1500.0) | st.sampled_from([math.nan, math.inf]),
            st.floats(-1500.0, 1500.0),
            st.floats(-0.2, 1.2),
        ),
        min_size=1,
        max_size=8,
    ),
    st.sampled_from([1.0, 100.0, 1e9]),
)
def test_hinted_kernel_is_bit_identical_to_the_plain_float_search(
    points: np.ndarray,
    construction: PathConstruction,
    queries: list[tuple[float, float, float]],
    far_m: float,
) -> None:
    # oracle: the numba kernel behind closest_point(pos, hint) against the obvious plain-float
    # methods (_newton from the hint's u, the global fallback beyond far_m, _closest_at); hints
    # outside [0, m] and non-finite positions end as they always did
    path = build(points, construction)
    m = path.segment_count
    for east, north, hint_fraction in queries:
        u0 = hint_fraction * m

        def slow(east: float = east, north: float = north, u0: float = u0) -> tuple[float, ...]:
            u, d2 = path._newton(east, north, u0)
            if d2 > far_m * far_m:
                ug, d2g = path._global_u(east, north)
                if d2g < d2 * (1.0 - 1e-12):
                    u = ug
            return tuple(path._closest_at(east, north, u))

        fast = _outcome(lambda e=east, n=north, u=u0: path._track(e, n, u, far_m))
        assert fast == _outcome(slow)  # bit for bit
        if 0.0 <= hint_fraction <= 1.0 and math.isfinite(east):
            assert type(fast) is tuple and None not in fast  # the common case answered
            hint = path.closest_point((east, north), path.closest_point((east + 3.0, north)))
            assert hint == path._closest_at(east, north, hint.u)


def test_compile_kernels_compiles_the_hinted_search() -> None:
    from sna.paths.bezier import _track_kernel, compile_kernels

    compile_kernels()
    assert _track_kernel.signatures  # compiled, so the loop never waits for numba
