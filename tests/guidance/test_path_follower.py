"""Path follower: the law on its own, and flown with the kinematic twin along Fig. 4."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sna.dynamics.interface import AircraftState
from sna.dynamics.kinematic import KinematicAircraft, KinematicCommand, KinematicParams
from sna.errors import InputError
from sna.guidance import (
    FollowerParams,
    FollowerState,
    PathFollower,
    bank_from_course,
    follower_start,
    follower_step,
    swap_path,
    wrap_angle,
)
from sna.paths import BezierPath, ClosestPoint

# The same points as tests/paths/test_bezier.py and scenarios/paper_fig4.toml (bspline).
FIG4_POINTS = ((100.0, 100.0), (400.0, 100.0), (850.0, 102.0), (1000.0, 400.0), (1000.0, 700.0))
DT_S = 0.02  # guidance and twin at 50 Hz
G = 9.80665


def at(east: float, north: float, course_rad: float, speed: float = 20.0) -> AircraftState:
    """A level aircraft state at a position flying ``course_rad`` (no wind)."""
    v = (speed * math.sin(course_rad), speed * math.cos(course_rad))
    return AircraftState(
        0.0, east, north, 100.0, *v, 0.0, 0.0, 0.0, course_rad, 0.0, 0.0, 0.0, speed,
        0.0, 0.0, 100.0, 0.0, 0.0, 0.0, 0.5, 1.0, 150.0, 0.0,
    )  # fmt: skip


class Flight:
    """The kinematic twin driven by the follower (bank_from_course inside the follower)."""

    def __init__(self, path: BezierPath, start: AircraftState, params: FollowerParams) -> None:
        self.aircraft = KinematicAircraft(
            KinematicParams(dt_s=DT_S),
            east_m=start.east_m,
            north_m=start.north_m,
            alt_msl_m=100.0,
            heading_rad=start.heading_rad,
            airspeed_mps=20.0,
        )
        self.follower = PathFollower(path, params, alt_cmd_msl_m=100.0, airspeed_cmd_mps=20.0)
        self.log: list[tuple[float, ...]] = []

    def run(self, seconds: float, swap_at_s: float | None = None, swap_to=None) -> np.ndarray:
        s = self.aircraft.state()
        for _ in range(round(seconds / DT_S)):
            if swap_at_s is not None and abs(s.t_s - swap_at_s) < DT_S / 2:
                self.follower.swap(swap_to(s))
            c = self.follower.step(s, DT_S)
            s = self.aircraft.step(KinematicCommand(c.bank_cmd_rad, 20.0, c.alt_cmd_msl_m))
            self.log.append(
                (s.t_s, c.cross_track_m, c.bank_cmd_rad, s.course_rad, c.path_course_rad,
                 c.along_track_m, float(c.end_reached), s.east_m, s.north_m)
            )  # fmt: skip
            if c.end_reached:
                break
        return np.array(self.log)


def start_off_path(path: BezierPath, offset_m: float, heading_error_deg: float) -> AircraftState:
    s0 = 100.0
    p = path.position(s0) + offset_m * path.normal(s0)
    return at(float(p[0]), float(p[1]), float(path.heading(s0)) + math.radians(heading_error_deg))


# ---------------------------------------------------------------- the law itself


def test_straight_path_command_matches_the_vector_field() -> None:
    path = BezierPath.from_points([(0.0, 0.0), (2000.0, 0.0)])  # east
    params = FollowerParams()
    state = follower_start(path, alt_cmd_msl_m=120.0, airspeed_cmd_mps=18.0)
    _, c = follower_step(state, at(500.0, 50.0, math.pi / 2), params, DT_S)  # 50 m left (north)
    expected = math.pi / 2 + params.course_inf_rad * (2 / math.pi) * math.atan(50.0 / 60.0)
    assert c.cross_track_m == pytest.approx(50.0)
    assert c.course_cmd_rad == pytest.approx(expected)  # turn right, toward the path
    assert c.along_track_m == pytest.approx(500.0)
    assert c.bank_ff_rad == 0.0
    assert c.bank_cmd_rad > 0.0  # right bank
    assert (c.alt_cmd_msl_m, c.airspeed_cmd_mps) == (120.0, 18.0)
    assert c.progress == pytest.approx(0.25)
    assert not c.end_reached


def test_curvature_feed_forward_is_the_coordinated_bank() -> None:
    radius = 300.0
    theta = np.linspace(0.0, math.pi, 13)  # counter-clockwise half circle = left turn
    # Interpolated every 15°, the middle of the arc has the circle's curvature within 1 %.
    arc = BezierPath.from_points(
        np.column_stack((radius * np.cos(theta), radius * np.sin(theta))), "interpolate"
    )
    s = 0.5 * arc.length_m
    p = arc.position(s)
    kappa = float(arc.curvature(s))
    state = follower_start(arc, alt_cmd_msl_m=100.0, airspeed_cmd_mps=20.0)
    _, c = follower_step(
        state, at(float(p[0]), float(p[1]), float(arc.heading(s))), FollowerParams(), DT_S
    )
    assert kappa > 0.0
    assert c.bank_ff_rad == pytest.approx(-math.atan(20.0**2 * kappa / G), rel=1e-6)
    assert c.bank_ff_rad == pytest.approx(-math.atan(20.0**2 / (G * radius)), rel=0.02)


def test_course_offset_input_adds_to_the_command() -> None:
    path = BezierPath.from_points([(0.0, 0.0), (0.0, 2000.0)])
    state = follower_start(path, alt_cmd_msl_m=100.0, airspeed_cmd_mps=20.0)
    _, c0 = follower_step(state, at(0.0, 300.0, 0.0), FollowerParams(), DT_S)
    _, c1 = follower_step(state, at(0.0, 300.0, 0.0), FollowerParams(), DT_S, course_offset_rad=0.2)
    assert c1.course_cmd_rad - c0.course_cmd_rad == pytest.approx(0.2)


def test_beyond_the_end_the_path_extends_along_its_end_tangent() -> None:
    path = BezierPath.from_points([(0.0, 0.0), (500.0, 0.0)])
    state = follower_start(path, alt_cmd_msl_m=100.0, airspeed_cmd_mps=20.0)
    _, c = follower_step(state, at(560.0, -8.0, math.pi / 2), FollowerParams(), DT_S)
    assert c.along_track_m == pytest.approx(560.0)
    assert c.cross_track_m == pytest.approx(-8.0)
    assert c.distance_to_go_m == pytest.approx(-60.0)
    assert c.end_reached and c.progress == 1.0
    _, c = follower_step(state, at(-40.0, 3.0, math.pi / 2), FollowerParams(), DT_S)
    assert c.along_track_m == pytest.approx(-40.0)
    assert c.cross_track_m == pytest.approx(3.0)
    assert c.progress == 0.0 and not c.end_reached


def test_follower_bank_command_is_bank_from_course() -> None:
    path = BezierPath.from_points(FIG4_POINTS)
    params = FollowerParams()
    state = follower_start(path, alt_cmd_msl_m=100.0, airspeed_cmd_mps=20.0)
    for east, north, course in [(900.0, 150.0, 0.3), (960.0, 300.0, 0.4), (300.0, 60.0, 2.0)]:
        aircraft = at(east, north, course, speed=17.0)
        _, c = follower_step(state, aircraft, params, DT_S)
        expected = bank_from_course(c.course_cmd_rad, course, c.bank_ff_rad, 17.0, params)
        assert c.bank_cmd_rad == pytest.approx(expected, abs=1e-12)
        assert c.bank_ff_rad != 0.0 or c.path_curvature_1pm == 0.0


def test_bank_from_course_limits_and_sign() -> None:
    params = FollowerParams(bank_limit_rad=math.radians(30.0))
    assert bank_from_course(1.0, 0.0, 0.0, 20.0, params) == pytest.approx(math.radians(30.0))
    assert bank_from_course(-1.0, 0.0, 0.0, 20.0, params) == pytest.approx(-math.radians(30.0))
    # wrap: from +170° to -170° is a 20° RIGHT turn, not 340° left
    b = bank_from_course(math.radians(-170), math.radians(170), 0.0, 20.0, params)
    assert b == pytest.approx(math.atan(20.0 * params.course_gain_1ps * math.radians(20) / G))


@settings(max_examples=200, deadline=None)
@given(st.floats(-1e4, 1e4, allow_nan=False))
def test_wrap_angle_range_and_identity(angle: float) -> None:
    w = wrap_angle(angle)
    assert -math.pi < w <= math.pi
    assert math.sin(w) == pytest.approx(math.sin(angle), abs=1e-9)
    assert math.cos(w) == pytest.approx(math.cos(angle), abs=1e-9)


@pytest.mark.parametrize(
    "bad",
    [
        {"course_inf_rad": 2.0},
        {"cross_track_gain_1pm": 0.0},
        {"bank_limit_rad": 0.0},
        {"swap_blend_s": -1.0},
    ],
)
def test_bad_params_are_input_errors(bad: dict[str, float]) -> None:
    with pytest.raises(InputError):
        FollowerParams(**bad)


# ---------------------------------------------------------------- flown with the twin


@pytest.mark.parametrize("offset_m", [100.0, -100.0])
@pytest.mark.parametrize("heading_error_deg", [90.0, -90.0])
def test_converges_from_100_m_and_90_deg_without_looping(
    offset_m: float, heading_error_deg: float
) -> None:
    path = BezierPath.from_points(FIG4_POINTS)
    log = Flight(path, start_off_path(path, offset_m, heading_error_deg), FollowerParams()).run(
        45.0
    )
    t, cross = log[:, 0], log[:, 1]
    course_error = np.unwrap(log[:, 3]) - np.unwrap(log[:, 4])
    course_error -= 2 * math.pi * round(course_error[0] / (2 * math.pi))
    # no loop: the course error never grows past the initial 90° (a loop sweeps 360°) ...
    assert np.max(np.abs(course_error)) <= math.radians(95.0)
    assert np.ptp(np.unwrap(log[:, 3])) < math.radians(270.0)
    # ... it converges: within 2 m after 30 s and within 1 m at the end of the run
    assert np.max(np.abs(cross[t > 30.0])) < 2.0
    assert abs(cross[-1]) < 1.0
    # it crosses the path at most once (overshoot) and by less than 10 m
    assert np.max(-np.sign(offset_m) * cross) < 10.0


def test_tracks_fig4_from_start_to_end() -> None:
    path = BezierPath.from_points(FIG4_POINTS)
    start = at(100.0, 100.0, math.pi / 2)
    log = Flight(path, start, FollowerParams()).run(120.0)
    cross, along, end = log[:, 1], log[:, 5], log[:, 6]
    assert end[-1] == 1.0
    assert along[-1] == pytest.approx(path.length_m, abs=1.0)
    assert np.all(np.diff(along) > 0.0)
    assert math.sqrt(np.mean(cross**2)) < 0.5
    assert np.max(np.abs(cross)) < 1.5
    np.testing.assert_allclose(log[-1, 7:9], (1000.0, 700.0), atol=2.0)


def _avoidance_like_path(s: AircraftState) -> BezierPath:
    """A new path from the current state: 15° right of the course, then to the Fig. 4 end."""
    h = s.course_rad + math.radians(15.0)
    p = np.array((s.east_m, s.north_m))
    return BezierPath.from_state(
        p, s.course_rad, [p + 250.0 * np.array((math.sin(h), math.cos(h))), (1000.0, 700.0)]
    )


def _shifted_path(_: AircraftState) -> BezierPath:
    """A path not tangent to the current motion: Fig. 4 shifted 60 m east and south."""
    return BezierPath.from_points(np.array(FIG4_POINTS) + np.array((60.0, -60.0)), "interpolate")


@pytest.mark.parametrize("make_path", [_avoidance_like_path, _shifted_path])
def test_path_swap_keeps_the_bank_command_continuous(make_path) -> None:
    path = BezierPath.from_points(FIG4_POINTS)
    swap_s = 40.0  # in the left turn: bank command about -8°
    flight = Flight(path, at(100.0, 100.0, math.pi / 2), FollowerParams())
    log = flight.run(120.0, swap_at_s=swap_s, swap_to=make_path)
    bank = log[:, 2]
    i = round(swap_s / DT_S)
    assert abs(bank[i - 2]) > math.radians(3.0)  # the swap happens in a turn
    assert np.max(np.abs(np.diff(bank[i - 5 : i + 5]))) <= math.radians(5.0)
    assert np.max(np.abs(np.diff(bank))) <= math.radians(5.0)
    assert flight.follower.path != path  # the swap happened
    assert log[-1, 6] == 1.0  # the new path's end is reached
    assert abs(log[-1, 1]) < 1.0


def test_without_blending_the_shifted_swap_would_jump() -> None:
    """The blend is what keeps the swap continuous (guards the test above against vacuity)."""
    path = BezierPath.from_points(FIG4_POINTS)
    flight = Flight(path, at(100.0, 100.0, math.pi / 2), FollowerParams(swap_blend_s=0.0))
    log = flight.run(60.0, swap_at_s=40.0, swap_to=_shifted_path)
    assert np.max(np.abs(np.diff(log[:, 2]))) > math.radians(5.0)


def test_pure_step_functions_do_not_mutate_their_input() -> None:
    path = BezierPath.from_points(FIG4_POINTS)
    s0 = follower_start(path, alt_cmd_msl_m=100.0, airspeed_cmd_mps=20.0)
    s1, c1 = follower_step(s0, at(120.0, 110.0, 1.5), FollowerParams(), DT_S)
    _, c1b = follower_step(s0, at(120.0, 110.0, 1.5), FollowerParams(), DT_S)
    assert c1 == c1b and s0.last is None and s1.last == c1
    swapped = swap_path(s1, BezierPath.from_points([(0.0, 0.0), (10.0, 10.0)]))
    assert swapped.swap_pending and not s1.swap_pending and s1.path is path


@pytest.mark.parametrize("wind_from_deg", range(0, 360, 45))
def test_tracks_fig4_in_a_5_mps_wind_from_any_direction(wind_from_deg: int) -> None:
    path = BezierPath.from_points(FIG4_POINTS)
    d = math.radians(wind_from_deg)
    flight = Flight(path, at(100.0, 100.0, math.pi / 2), FollowerParams())
    flight.aircraft = KinematicAircraft(
        KinematicParams(dt_s=DT_S),
        east_m=100.0,
        north_m=100.0,
        alt_msl_m=100.0,
        heading_rad=math.pi / 2,
        airspeed_mps=20.0,
        wind_enu_mps=(-5.0 * math.sin(d), -5.0 * math.cos(d), 0.0),  # blowing FROM d
    )
    log = flight.run(150.0)
    late = log[log[:, 0] > 10.0, 1]
    assert log[-1, 6] == 1.0
    assert math.sqrt(np.mean(late**2)) < 0.5
    assert np.max(np.abs(late)) < 1.5


def test_course_offset_weave_passes_through() -> None:
    """A periodic course offset (the scan weave) makes the course weave by about as much."""
    path = BezierPath.from_points(FIG4_POINTS)
    amplitude = math.radians(10.0)
    aircraft = KinematicAircraft(
        KinematicParams(dt_s=DT_S),
        east_m=100.0,
        north_m=100.0,
        alt_msl_m=100.0,
        heading_rad=math.pi / 2,
        airspeed_mps=20.0,
    )
    follower = PathFollower(path, alt_cmd_msl_m=100.0, airspeed_cmd_mps=20.0)
    s = aircraft.state()
    deviation, cross = [], []
    for _ in range(round(60.0 / DT_S)):
        offset = amplitude * math.sin(2.0 * math.pi * 0.1 * s.t_s)
        c = follower.step(s, DT_S, course_offset_rad=offset)
        s = aircraft.step(KinematicCommand(c.bank_cmd_rad, 20.0, c.alt_cmd_msl_m))
        deviation.append(wrap_angle(s.course_rad - c.path_course_rad))
        cross.append(c.cross_track_m)
    weave = np.max(np.abs(deviation[len(deviation) // 4 :]))
    assert 0.8 * amplitude < weave < 1.4 * amplitude
    assert abs(np.mean(cross)) < 1.0
    assert np.max(np.abs(cross)) < 10.0


@settings(max_examples=12, deadline=None)
@given(
    st.floats(200.0, 900.0),
    st.floats(-150.0, 150.0),
    st.floats(-120.0, 120.0),
)
def test_converges_from_random_starts_without_looping(
    s0_m: float, offset_m: float, heading_error_deg: float
) -> None:
    path = BezierPath.from_points(FIG4_POINTS)
    p = path.position(s0_m) + offset_m * path.normal(s0_m)
    start = at(
        float(p[0]), float(p[1]), float(path.heading(s0_m)) + math.radians(heading_error_deg)
    )
    log = Flight(path, start, FollowerParams()).run(60.0)
    course_error = np.unwrap(log[:, 3]) - np.unwrap(log[:, 4])
    course_error -= 2 * math.pi * round(course_error[0] / (2 * math.pi))
    # never worse than the start or the 80° approach angle (+10° overshoot): a loop sweeps 360°
    bound = max(abs(math.radians(heading_error_deg)), FollowerParams().course_inf_rad)
    assert np.max(np.abs(course_error)) <= bound + math.radians(10.0)
    tail = log[log[:, 0] > log[-1, 0] - 5.0, 1]
    if log[-1, 6] == 1.0 and log[-1, 0] < 40.0:
        return  # started near the end and reached it while still converging
    assert np.max(np.abs(tail)) < 2.0


@settings(max_examples=10, deadline=None)
@given(st.floats(3.0, 55.0), st.booleans())
def test_swap_at_any_time_keeps_bank_jumps_below_5_deg(swap_s: float, tangent: bool) -> None:
    swap_s = round(swap_s / DT_S) * DT_S
    path = BezierPath.from_points(FIG4_POINTS)
    flight = Flight(path, at(100.0, 100.0, math.pi / 2), FollowerParams())
    make = _avoidance_like_path if tangent else _shifted_path
    log = flight.run(100.0, swap_at_s=swap_s, swap_to=make)
    assert np.max(np.abs(np.diff(log[:, 2]))) <= math.radians(5.0)


def test_the_follower_shell_steps_like_the_pure_function_and_exposes_its_state() -> None:
    # PathFollower keeps a plain tuple and builds FollowerState / ClosestPoint on demand
    path = BezierPath.from_points(FIG4_POINTS)
    params = FollowerParams(bank_limit_rad=math.radians(30.0))
    follower = PathFollower(path, params, alt_cmd_msl_m=100.0, airspeed_cmd_mps=20.0)
    pure = follower_start(path, alt_cmd_msl_m=100.0, airspeed_cmd_mps=20.0)
    other = BezierPath.from_state((300.0, 120.0), 1.4, [(700.0, 300.0), (1000.0, 700.0)])
    for k in range(300):
        aircraft = at(100.0 + 2.0 * k, 95.0 + 0.1 * k, 1.5)
        if k == 150:
            follower.swap(other)
            pure = swap_path(pure, other)
        offset = 0.05 * math.sin(0.1 * k)
        command = follower.step(aircraft, DT_S, course_offset_rad=offset)
        pure, expected = follower_step(pure, aircraft, params, DT_S, course_offset_rad=offset)
        assert command == expected
        state = follower.state
        assert state == pure and type(state) is FollowerState
        assert type(state.hint) is ClosestPoint and state.last is command
    follower.state = follower_start(other, alt_cmd_msl_m=120.0, airspeed_cmd_mps=18.0)
    assert follower.path is other
    assert follower.step(at(300.0, 120.0, 1.4), DT_S).alt_cmd_msl_m == 120.0
    follower.params = FollowerParams(course_inf_rad=math.radians(60.0))
    pure = follower.state
    command = follower.step(at(310.0, 160.0, 1.4), DT_S)
    assert command == follower_step(pure, at(310.0, 160.0, 1.4), follower.params, DT_S)[1]
