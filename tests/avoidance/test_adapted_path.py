"""The adapted flight path: side from kappa, the drift and rejoin geometry, escalation, memory,
advisories and the vertical (PULL_UP) avoidance, on real Bézier paths."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sna.avoidance.adapted_path import (
    AdaptedPathConfig,
    Advisory,
    AvoidanceState,
    Manoeuvre,
    ManoeuvreKind,
    Phase,
    avoidance_finish,
    avoidance_on_sample,
    avoidance_start,
    avoidance_update,
    drift_course_rad,
    drift_path,
    rejoin_path,
    side_from_curvature,
)
from sna.avoidance.categories import AdvisoryLevel, Category, Direction
from sna.avoidance.detection import Detection
from sna.dynamics.interface import AircraftState
from sna.errors import InputError
from sna.paths.bezier import BezierPath
from sna.sensing.laser import PerceivedSample

CFG = AdaptedPathConfig()
LEFT_TURN = BezierPath.from_points([(0.0, 0.0), (300.0, 0.0), (600.0, 200.0)])
RIGHT_TURN = BezierPath.from_points([(0.0, 0.0), (300.0, 0.0), (600.0, -200.0)])
STRAIGHT = BezierPath.from_points([(0.0, 0.0), (2000.0, 0.0)])
GENTLE_LEFT = BezierPath.from_points([(0.0, 0.0), (500.0, 0.0), (1000.0, 40.0)])
"""A left turn gentle enough that what lies 351 m along the nose at s = 100 m is on the path
(4 m from it): in the way."""
S_CURVE = BezierPath.from_points(
    [(0.0, 0.0), (400.0, 0.0), (800.0, 150.0), (1200.0, 0.0), (1600.0, 0.0)], "interpolate"
)


def pose(
    t_s: float,
    east_m: float,
    north_m: float,
    course_rad: float,
    *,
    up_m: float = 50.0,
    v_mps: float = 20.0,
    pitch_rad: float = 0.0,
) -> AircraftState:
    base = dict.fromkeys(AircraftState._fields, 0.0)
    base.update(
        t_s=t_s,
        east_m=east_m,
        north_m=north_m,
        up_m=up_m,
        heading_rad=course_rad,
        pitch_rad=pitch_rad,
        v_east_mps=v_mps * math.cos(pitch_rad) * math.sin(course_rad),
        v_north_mps=v_mps * math.cos(pitch_rad) * math.cos(course_rad),
        v_up_mps=v_mps * math.sin(pitch_rad),
        airspeed_mps=v_mps,
        alt_msl_m=up_m,
        battery_soc=1.0,
    )
    return AircraftState(**base)


def on_path(path: BezierPath, s_m: float, t_s: float, **kw: float) -> AircraftState:
    e, n = path.position(s_m)
    return pose(t_s, float(e), float(n), float(path.heading(s_m)), **kw)


def level_return(state: AircraftState, range_m: float | None) -> PerceivedSample:
    """The beam along the aircraft's nose (level), with ``range_m`` (None: no return)."""
    h, p = state.heading_rad, state.pitch_rad
    d = (math.cos(p) * math.sin(h), math.cos(p) * math.cos(h), math.sin(p))
    return PerceivedSample(state.t_s, (state.east_m, state.north_m, state.up_m), d, range_m)


def drift_line_course(path: BezierPath) -> float:
    """Course of the drift path's straight part (its second segment)."""
    return float(path.heading(path.length_m - 1.0))


def step(
    state: AvoidanceState,
    aircraft: AircraftState,
    range_m: float | None = None,
    history_s: float = 0.9,
):
    """One update at ``aircraft``; with ``range_m``, a static object at that range along the
    nose, ranged every 0.1 s over the ``history_s`` before (from the aircraft's positions back
    along its course): a return decides only once the track's motion is known (issue 14)."""
    if range_m is not None:
        h = aircraft.heading_rad
        hit = (aircraft.east_m + range_m * math.sin(h), aircraft.north_m + range_m * math.cos(h))
        v = math.hypot(aircraft.v_east_mps, aircraft.v_north_mps)
        for k in range(round(history_s / 0.1), -1, -1):
            back = v * 0.1 * k
            earlier = aircraft._replace(
                t_s=round(aircraft.t_s - 0.1 * k, 9),
                east_m=aircraft.east_m - back * math.sin(h),
                north_m=aircraft.north_m - back * math.cos(h),
            )
            r = math.hypot(hit[0] - earlier.east_m, hit[1] - earlier.north_m)
            state = avoidance_on_sample(state, level_return(earlier, r), earlier, CFG)
    return avoidance_update(state, aircraft, CFG)


# ------------------------------------------------------------------------------ side and geometry


def test_side_is_the_outside_of_the_planned_turn() -> None:
    kappa_left = LEFT_TURN.closest_point((250.0, 20.0)).curvature_1pm
    kappa_right = RIGHT_TURN.closest_point((250.0, -20.0)).curvature_1pm
    assert kappa_left > 0.0 > kappa_right
    assert side_from_curvature(kappa_left, CFG) is Direction.RIGHT
    assert side_from_curvature(kappa_right, CFG) is Direction.LEFT


def test_default_side_below_the_curvature_threshold() -> None:
    kappa = STRAIGHT.closest_point((500.0, 3.0)).curvature_1pm
    assert kappa == 0.0
    assert side_from_curvature(kappa, CFG) is Direction.RIGHT
    left_default = AdaptedPathConfig(default_side=Direction.LEFT)
    assert side_from_curvature(kappa, left_default) is Direction.LEFT
    # a real but gentle left turn, below a raised threshold
    kappa_left = LEFT_TURN.closest_point((250.0, 20.0)).curvature_1pm
    coarse = AdaptedPathConfig(kappa_threshold_1pm=2.0 * kappa_left, default_side="left")
    assert side_from_curvature(kappa_left, coarse) is Direction.LEFT
    with pytest.raises(InputError):
        AdaptedPathConfig(default_side=Direction.UP)


def test_drift_course_adds_to_the_right_and_wraps() -> None:
    five = math.radians(5.0)
    assert drift_course_rad(math.pi / 2, Direction.RIGHT, five) == pytest.approx(math.radians(95.0))
    assert drift_course_rad(math.pi / 2, Direction.LEFT, five) == pytest.approx(math.radians(85.0))
    assert drift_course_rad(math.radians(178.0), Direction.RIGHT, five) == pytest.approx(
        math.radians(-177.0)
    )


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-math.pi, math.pi),
    st.sampled_from([-15.0, -10.0, -5.0, 5.0, 10.0, 15.0, 25.0]),
    st.floats(50.0, 600.0),
)
def test_drift_path_starts_tangent_and_holds_the_drift_course(
    course: float, turn_deg: float, length_m: float
) -> None:
    target = course + math.radians(turn_deg)
    path = drift_path((123.0, -45.0), course, target, length_m, CFG)
    assert path.position(0.0) == pytest.approx((123.0, -45.0), abs=1e-9)
    assert path.tangent(0.0) == pytest.approx((math.sin(course), math.cos(course)), abs=1e-9)
    # the straight part (second segment) flies exactly the target course
    s_join = float(path.s_at_parameter(1.0))
    s = np.linspace(s_join, path.length_m, 20)
    headings = path.heading(s)
    assert np.allclose(np.cos(headings - target), 1.0, atol=1e-12)
    # G2 at the join: zero curvature on both sides; never tighter than the turn radius
    _, d1l, d2l = path.derivatives_at_parameter(1.0, side="left")
    assert abs(d1l[0] * d2l[1] - d1l[1] * d2l[0]) < 1e-9 * np.hypot(*d1l) ** 3
    assert path.max_abs_curvature() * CFG.min_turn_radius_m < 1.0


def rejoin_case(offset_m: float, course_err_deg: float, ahead_m: float, s0_m: float):
    s0 = s0_m
    p = S_CURVE.position(s0) + offset_m * S_CURVE.normal(s0)
    course = float(S_CURVE.heading(s0)) + math.radians(course_err_deg)
    path, junction = rejoin_path((float(p[0]), float(p[1])), course, S_CURVE, s0 + ahead_m)
    return p, course, path, junction, s0 + ahead_m


@settings(max_examples=40, deadline=None)
@given(
    st.floats(-60.0, 60.0),
    st.floats(-20.0, 20.0),
    st.floats(150.0, 400.0),
    st.floats(50.0, 900.0),
)
def test_rejoin_starts_tangent_and_ends_on_the_original_path_tangent(
    offset_m: float, course_err_deg: float, ahead_m: float, s0_m: float
) -> None:
    p, course, path, junction, s_r = rejoin_case(offset_m, course_err_deg, ahead_m, s0_m)
    assert path.position(0.0) == pytest.approx(p, abs=1e-9)
    assert path.tangent(0.0) == pytest.approx((math.sin(course), math.cos(course)), abs=1e-9)
    # zero curvature where it leaves (G2 with a drift line: no bank jump at the swap) and where
    # it meets the original
    assert float(path.curvature_at_parameter(0.0)) == pytest.approx(0.0, abs=1e-12)
    _, d1, d2 = path.derivatives_at_parameter(3.0, side="left")
    assert abs(d1[0] * d2[1] - d1[1] * d2[0]) < 1e-9 * np.hypot(*d1) ** 3
    assert path.position(junction) == pytest.approx(S_CURVE.position(s_r), abs=1e-6)
    assert path.tangent(junction) == pytest.approx(S_CURVE.tangent(s_r), abs=1e-6)
    # after the junction the path IS the original path (exact split)
    for s in np.linspace(junction, path.length_m, 15):
        q = path.position(float(s))
        assert S_CURVE.closest_point(q).distance_m < 1e-6
    assert path.end_m == pytest.approx(S_CURVE.end_m)
    assert path.length_m - junction == pytest.approx(S_CURVE.length_m - s_r, abs=1e-6)


def test_rejoin_beyond_the_end_goes_to_the_end_point() -> None:
    path, junction = rejoin_path((1500.0, 30.0), math.pi / 2, S_CURVE, S_CURVE.length_m + 500.0)
    assert path.segment_count == 3  # the rejoin curve alone: nothing of the original remains
    assert junction == pytest.approx(path.length_m)
    assert path.end_m == pytest.approx(S_CURVE.end_m)


# ------------------------------------------------------------------------------- the manager


def events_of(kind: type, events: tuple) -> list:
    return [e for e in events if isinstance(e, kind)]


def test_first_detection_gives_ta_then_ra_and_a_5_degree_drift_right() -> None:
    state = avoidance_start(GENTLE_LEFT)
    s0 = 100.0
    aircraft = on_path(GENTLE_LEFT, s0, 5.0)
    state, out = step(state, aircraft, 351.0)
    assert state.phase is Phase.DRIFT
    levels = [e.level for e in events_of(Advisory, out.events)]
    assert levels == [AdvisoryLevel.TA, AdvisoryLevel.RA]
    assert out.events.index(events_of(Advisory, out.events)[0]) < out.events.index(
        events_of(Advisory, out.events)[1]
    )
    (det,) = events_of(Detection, out.events)
    assert det.category is Category.III
    assert det.direction is Direction.RIGHT
    assert det.kappa_per_m > 0.0
    assert det.range_m == pytest.approx(351.0)
    # the TA came with the first return, 0.9 s (the time to learn the motion) before the RA
    ta, ra = events_of(Advisory, out.events)
    assert ra.t_s - ta.t_s == pytest.approx(0.9) and ta.range_m == pytest.approx(369.0)
    assert not det.moving and det.time_to_go_s == math.inf
    assert det.position_enu_m == pytest.approx((aircraft.east_m, aircraft.north_m, 50.0))
    assert out.path is not None
    # the drift differs from the original course by +5 deg (to the right)
    original_course = float(GENTLE_LEFT.heading(s0))
    assert math.degrees(drift_line_course(out.path) - original_course) == pytest.approx(5.0)
    # a second update hands out nothing new
    state, again = step(state, on_path(out.path, 2.0, 5.1))
    assert again.path is None and again.events == ()


def test_escalation_iii_ii_i_on_obstacles_in_the_way_of_the_drift() -> None:
    """Each new obstacle lies on the path being flown (the drift line): III (5 deg), then II,
    then I; the deviation grows, stays on the side that is clear and never passes the bound."""
    state = avoidance_start(STRAIGHT)
    a1 = on_path(STRAIGHT, 100.0, 10.0)
    state, out1 = step(state, a1, 340.0)
    drift1 = out1.path
    a2 = on_path(drift1, 120.0, 20.0)
    state, out2 = step(state, a2, 280.0)
    drift2 = out2.path
    a3 = on_path(drift2, 100.0, 30.0)
    state, out3 = step(state, a3, 140.0, history_s=0.0)  # I: nearer than 150 m, at once
    dets = [events_of(Detection, o.events)[0] for o in (out1, out2, out3)]
    assert [d.category for d in dets] == [Category.III, Category.II, Category.I]
    deviations = [math.degrees(drift_line_course(o.path) - math.pi / 2) for o in (out1, out2, out3)]
    assert deviations[0] == pytest.approx(5.0)
    assert deviations[0] < abs(deviations[1]) < abs(deviations[2]) <= 30.0 + 1e-9
    assert [e.level for e in events_of(Advisory, out3.events)][-1] is AdvisoryLevel.RA
    # each escalation closes the previous drift record
    records = events_of(Manoeuvre, out2.events) + events_of(Manoeuvre, out3.events)
    assert [r.category for r in records] == [Category.III, Category.II]
    # the same obstacle again from the drift it caused: no new RA, no new path
    a4 = on_path(out3.path, 6.0, 30.3)
    hit3 = dets[2].hit_enu_m
    state, out4 = step(
        state, a4, math.hypot(hit3[0] - a4.east_m, hit3[1] - a4.north_m), history_s=0.0
    )
    assert out4.path is None and not events_of(Advisory, out4.events)
    assert state.category is Category.I


def test_an_obstacle_beside_the_path_is_tracked_but_not_avoided() -> None:
    """Item 1 of issue 14: a static object 40 m beside the path ahead (outside the 20 m
    clearance) gives a TA and a track, no RA, no detection, no path; the same object on the
    path gives the drift."""
    for offset_m, avoided in ((40.0, False), (60.0, False), (8.0, True), (0.0, True)):
        state = avoidance_start(STRAIGHT)
        aircraft = on_path(STRAIGHT, 100.0, 5.0)
        bearing = math.atan2(300.0, -offset_m)  # east 300 m, offset_m to the right
        state, out = step(state, aircraft._replace(heading_rad=bearing), 300.0)
        levels = [a.level for a in events_of(Advisory, out.events)]
        assert levels[0] is AdvisoryLevel.TA and len(state.tracks) == 1
        assert (out.path is not None) is avoided
        assert (AdvisoryLevel.RA in levels) is avoided
        assert bool(events_of(Detection, out.events)) is avoided


def test_the_papers_fig7_states_b_and_c_on_the_fixed_path() -> None:
    """The paper's Fig. 7 states on scenarios/paper_fig7.toml's path (issue 14: it runs into
    O1): at B (349, 100) heading east, O1 (700, 100) at 351 m is category III, 5 deg right. At
    the paper's C (583, 55) the beam on O2 (700, 50) at 117 m: O2 lies 23 m from our 5 deg drift
    line (which passes between the towers), outside the clearance, so it is tracked (TA) and
    the drift is not escalated (the paper's C needs ~11 deg of mean deviation from B)."""
    fig7 = BezierPath.from_points(
        [(100.0, 100.0), (440.0, 99.0), (760.0, 102.0), (1000.0, 100.0), (1000.0, 700.0)]
    )
    b = pose(12.5, 349.0, 100.0, math.pi / 2)
    state = avoidance_start(fig7)
    state, out_b = step(state, b, 351.0)
    (det_b,) = events_of(Detection, out_b.events)
    assert (det_b.category, det_b.direction) == (Category.III, Direction.RIGHT)
    assert det_b.kappa_per_m > 0.0
    held = drift_line_course(out_b.path)
    ref_b = float(fig7.heading(fig7.closest_point((349.0, 100.0)).s_m))
    assert math.degrees(held - ref_b) == pytest.approx(5.0)
    c_on_drift = out_b.path.closest_point((583.0, 55.0))
    c = on_path(out_b.path, c_on_drift.s_m, 24.6)
    toward_o2 = math.atan2(700.0 - c.east_m, 50.0 - c.north_m)
    r = math.hypot(700.0 - c.east_m, 50.0 - c.north_m) - 5.0
    state, out_c = step(state, c._replace(heading_rad=toward_o2), r)
    assert [e.level for e in events_of(Advisory, out_c.events)] == [AdvisoryLevel.TA]
    assert out_c.path is None and state.category is Category.III


def test_an_obstacle_on_the_drift_line_turns_further_out_by_its_angle() -> None:
    """A NEW obstacle of no more severe category straight ahead on the drift line: the drift
    turns further out by its own Table 2 angle (a more severe one would escalate instead)."""
    state = avoidance_start(STRAIGHT)
    state, out1 = step(state, on_path(STRAIGHT, 100.0, 0.0), 340.0)  # III: 5 deg right
    drift = out1.path
    a2 = on_path(drift, float(drift.s_at_parameter(1.0)) + 20.0, 8.0)
    assert math.degrees(a2.heading_rad - math.pi / 2) == pytest.approx(5.0)
    state, out2 = step(state, a2, 320.0)  # another obstacle, III, dead ahead on the line
    assert out2.path is not None
    assert math.degrees(drift_line_course(out2.path) - math.pi / 2) == pytest.approx(10.0)
    (det,) = events_of(Detection, out2.events)
    assert det.category is Category.III and det.direction is Direction.RIGHT
    (record,) = events_of(Manoeuvre, out2.events)
    assert (record.category, record.drift_deg) == (Category.III, pytest.approx(5.0))
    # the record of the new drift holds the total deviation from the original course
    state, events = avoidance_finish(state, 9.0)
    (last,) = events
    assert (last.category, last.drift_deg) == (Category.III, pytest.approx(10.0))


def test_a_drift_that_cannot_clear_is_bounded_and_asks_for_a_replan() -> None:
    """A row of posts 15 m apart across the path, 60 m either side, 120 m ahead (remembered, one
    in the way of every drift up to the bound): no drift beyond max_drift_rad (30 deg by
    default), the one of the largest clearance is flown and the state asks for replanning."""
    state = avoidance_start(STRAIGHT)
    aircraft = on_path(STRAIGHT, 100.0, 5.0)
    for k, offset in enumerate(range(-60, 61, 15)):
        bearing = math.atan2(120.0, -float(offset))
        t = 5.0 - 0.05 * (9 - k)
        state, _ = step(state, aircraft._replace(t_s=t, heading_rad=bearing), 120.0, 0.0)
    state, _ = step(state, aircraft, 120.0, history_s=0.0)
    assert state.phase is Phase.DRIFT and state.replan_requested
    assert 15.0 - 1e-9 <= math.degrees(state.drift_rad) <= 30.0 + 1e-9
    config = AdaptedPathConfig(max_drift_rad=math.radians(20.0))
    assert config.max_drift_rad == pytest.approx(math.radians(20.0))
    with pytest.raises(InputError, match="max_drift_rad"):
        AdaptedPathConfig(max_drift_rad=math.radians(80.0))


def fly_along(state: AvoidanceState, path: BezierPath, s0: float, t0: float, seconds: float):
    """Move a stand-in aircraft at 20 m/s along the flown path (swapping in new paths), no
    returns; yields (state, aircraft, out) every 0.1 s."""
    s, t = s0, t0
    for _ in range(round(seconds / 0.1)):
        aircraft = on_path(path, s, t)
        state, out = avoidance_update(state, aircraft, CFG)
        yield state, aircraft, out
        if out.path is not None:
            path, s = out.path, 0.0
        s += 2.0
        t = round(t + 0.1, 9)


def test_memory_holds_the_drift_until_the_obstacle_is_passed_then_rejoins() -> None:
    state = avoidance_start(STRAIGHT)
    a0 = on_path(STRAIGHT, 300.0, 0.0)
    state, out = step(state, a0, 300.0)  # obstacle surface at (600, 0): category III
    assert out.path is not None and state.phase is Phase.DRIFT
    phases = []
    rejoin_at = None
    for now, aircraft, decided in fly_along(state, out.path, 0.0, 0.1, 40.0):
        phases.append(now.phase)
        if decided.path is not None and rejoin_at is None:
            rejoin_at = aircraft
    # no return after the first one, yet the drift went on until the obstacle was behind:
    # the rejoin came on the first 2 m step that put (600, 0) pass_behind_m behind
    assert rejoin_at is not None
    c = (math.sin(rejoin_at.heading_rad), math.cos(rejoin_at.heading_rad))
    along = (600.0 - rejoin_at.east_m) * c[0] + (0.0 - rejoin_at.north_m) * c[1]
    assert -CFG.pass_behind_m - 2.0 <= along < -CFG.pass_behind_m
    assert rejoin_at.north_m < -20.0  # drifted right (south) of the eastbound path
    assert phases[-1] is Phase.NOMINAL
    assert Phase.REJOIN in phases


def test_a_missing_return_is_not_clear() -> None:
    state = avoidance_start(STRAIGHT)
    state, out = step(state, on_path(STRAIGHT, 300.0, 0.0), 300.0)
    path = out.path
    # 200 m later: many samples without a return, the obstacle still 100 m ahead
    for k in range(100):
        aircraft = on_path(path, 2.0 * k, 0.1 * k)
        state = avoidance_on_sample(state, level_return(aircraft, None), aircraft, CFG)
        state, out = avoidance_update(state, aircraft, CFG)
        assert out.path is None
    assert state.phase is Phase.DRIFT


def test_finish_closes_the_open_drift() -> None:
    state = avoidance_start(STRAIGHT)
    state, _ = step(state, on_path(STRAIGHT, 300.0, 3.0), 200.0)
    state, events = avoidance_finish(state, 9.0)
    assert events == (Manoeuvre(3.0, 9.0, ManoeuvreKind.DRIFT, Category.II, Direction.RIGHT, 10.0),)


def test_moving_obstacle_gets_ta_then_an_ra_by_time_to_go() -> None:
    """Head-on traffic at 20 m/s, first seen at 360 m: TA at once; the RA waits until its motion
    is known (0.9 s of returns), then moving, tau = D / 40 m/s (below 10 s): category I."""
    state = avoidance_start(STRAIGHT)
    outs = []
    for k in range(12):
        t = 0.1 * k
        aircraft = pose(t, 20.0 * t, 0.0, math.pi / 2)
        hit_e = 360.0 - 20.0 * t
        state, out = step(state, aircraft, hit_e - aircraft.east_m, history_s=0.0)
        outs.append(out)
    dets = [d for o in outs for d in events_of(Detection, o.events)]
    first = dets[0]
    assert first.moving and first.category is Category.I
    assert first.t_s == pytest.approx(0.9)
    assert first.time_to_go_s == pytest.approx(first.range_m / 40.0, rel=1e-6)
    levels = [(a.t_s, a.level) for o in outs for a in events_of(Advisory, o.events)]
    assert [lv for _, lv in levels] == [AdvisoryLevel.TA, AdvisoryLevel.RA]
    assert levels[0][0] < levels[1][0]


def ground_return(aircraft: AircraftState) -> PerceivedSample:
    """The beam along the (pitched-down) nose onto the ground plane z = 0."""
    h, p = aircraft.heading_rad, aircraft.pitch_rad
    d = (math.cos(p) * math.sin(h), math.cos(p) * math.cos(h), math.sin(p))
    r = aircraft.up_m / -d[2]
    return PerceivedSample(aircraft.t_s, (aircraft.east_m, aircraft.north_m, aircraft.up_m), d, r)


def test_ground_ahead_beyond_the_time_threshold_gives_no_warning() -> None:
    # 8 deg down from 50 m: the ground 359 m ahead, 18 s away at 20 m/s
    aircraft = pose(0.0, 0.0, 0.0, math.pi / 2, pitch_rad=math.radians(-8.0))
    state = avoidance_on_sample(avoidance_start(STRAIGHT), ground_return(aircraft), aircraft, CFG)
    state, out = avoidance_update(state, aircraft, CFG)
    assert out.events == () and out.path is None and out.altitude_offset_m == 0.0
    assert state.phase is Phase.NOMINAL and state.tracks == ()


def test_ground_ahead_within_the_threshold_pulls_up_and_never_drifts() -> None:
    state = avoidance_start(STRAIGHT)
    offsets, all_events = [], []
    t = 0.0
    for k in range(40):  # 4 s of warnings: a 10 deg dive at 30 m, the ground 173 m ahead
        t = 0.1 * k
        aircraft = pose(t, 20.0 * t, 0.0, math.pi / 2, up_m=30.0, pitch_rad=math.radians(-10.0))
        state = avoidance_on_sample(state, ground_return(aircraft), aircraft, CFG)
        state, out = avoidance_update(state, aircraft, CFG)
        assert out.path is None
        offsets.append(out.altitude_offset_m)
        all_events.extend(out.events)
    # 173 m at 20 m/s along the beam: 8.6 s < 10 s; one advisory per warning episode
    pull_ups = [e for e in all_events if isinstance(e, Advisory)]
    assert [e.level for e in pull_ups] == [AdvisoryLevel.PULL_UP]
    assert pull_ups[0].range_m == pytest.approx(30.0 / math.sin(math.radians(10.0)))
    assert not events_of(Detection, tuple(all_events))
    assert state.phase is Phase.NOMINAL
    # the offset climbs at the configured rate
    assert offsets[0] == 0.0
    assert np.diff(offsets) == pytest.approx(np.full(39, CFG.climb_rate_mps * 0.1))
    # level flight again: the climb goes on to its target during the hold, then the offset
    # comes back down at the descent rate
    records = []
    for k in range(1, 700):
        aircraft = pose(t + 0.1 * k, 0.0, 0.0, math.pi / 2)
        state, out = avoidance_update(state, aircraft, CFG)
        offsets.append(out.altitude_offset_m)
        records.extend(events_of(Manoeuvre, out.events))
    peak = max(offsets)
    assert peak == pytest.approx(offsets[39] + CFG.pull_up_step_m, abs=0.31)
    assert state.altitude_offset_m == 0.0
    (climb,) = records
    assert climb.kind is ManoeuvreKind.CLIMB and climb.direction is Direction.UP
    assert climb.category is None
    assert climb.t_start_s == 0.0
    expected_end = t + CFG.pull_up_hold_s + peak / CFG.descent_rate_mps
    assert climb.t_end_s == pytest.approx(expected_end, abs=0.25)


def test_wide_returns_are_terrain_like() -> None:
    """A wall across the path keeps returning as the beam moves sideways: once its hits spread
    wider than ``wide_obstacle_m`` its returns feed the climb, not the drift."""
    state = avoidance_start(STRAIGHT)
    pulled = []
    for k in range(60):
        t = 0.1 * k
        aircraft = pose(t, 20.0 * t, -1.0 * k, math.pi / 2)
        sample = PerceivedSample(t, (aircraft.east_m, aircraft.north_m, 50.0), (1.0, 0, 0), 0.0)
        sample = sample._replace(range_m=300.0 - aircraft.east_m)  # a wall at x = 300
        state = avoidance_on_sample(state, sample, aircraft, CFG)
        state, out = avoidance_update(state, aircraft, CFG)
        pulled.extend(e for e in out.events if isinstance(e, Advisory))
    levels = [e.level for e in pulled]
    assert levels[:2] == [AdvisoryLevel.TA, AdvisoryLevel.RA]
    assert AdvisoryLevel.PULL_UP in levels
    assert state.altitude_target_m > 0.0


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.one_of(st.none(), st.floats(20.0, 360.0)),
            st.booleans(),  # True: the beam points 10 deg down (a terrain return)
        ),
        min_size=5,
        max_size=80,
    )
)
def test_manager_invariants_over_random_return_sequences(
    returns: list[tuple[float | None, bool]],
) -> None:
    """Whatever the returns: TA comes first, a drift keeps its side, a drift's deviation is at
    least its category's Table 2 angle, terrain returns never give a detection or a path."""
    state = avoidance_start(LEFT_TURN)
    path, s = LEFT_TURN, 0.0
    events: list = []
    terrain_times, paths_at = set(), []
    for k, (range_m, down) in enumerate(returns):
        t = 0.1 * k
        aircraft = on_path(path, s, t, pitch_rad=math.radians(-10.0) if down else 0.0)
        if range_m is not None and down:
            terrain_times.add(t)
        state = avoidance_on_sample(state, level_return(aircraft, range_m), aircraft, CFG)
        state, out = avoidance_update(state, aircraft, CFG)
        events.extend(out.events)
        if out.path is not None:
            # a path at a terrain sample is a rejoin or answers an obstacle return (one lost
            # before its motion was known is decided later), never the terrain return
            decided = any(isinstance(e, Detection) and e.t_s != t for e in out.events)
            if not decided and state.phase is not Phase.REJOIN:
                paths_at.append(t)
            path, s = out.path, 0.0
        s += 2.0
    _, tail = avoidance_finish(state, 0.1 * len(returns))
    events.extend(tail)
    advisories = [e for e in events if isinstance(e, Advisory)]
    lateral = [a for a in advisories if a.level is not AdvisoryLevel.PULL_UP]
    if lateral:
        assert lateral[0].level is AdvisoryLevel.TA
    dets = [e for e in events if isinstance(e, Detection)]
    assert not any(d.t_s in terrain_times for d in dets)
    assert not any(t in terrain_times for t in paths_at)
    drifts = [e for e in events if isinstance(e, Manoeuvre) and e.kind is ManoeuvreKind.DRIFT]
    for record in drifts:
        table_deg = min(math.degrees(CFG.table.drift_rad(record.category)), 30.0)
        assert record.drift_deg >= table_deg - 1e-9
        assert record.direction in (Direction.LEFT, Direction.RIGHT)
    # the deviation is bounded (issue 14)
    for record in drifts:
        assert record.drift_deg <= math.degrees(CFG.max_drift_rad) + 1e-9


@pytest.mark.parametrize("curvature_1pm", [-1.0 / 60.0, -1.0 / 300.0, 1.0 / 120.0])
def test_rejoin_of_a_turning_aircraft_starts_with_its_turn_and_rolls_out(
    curvature_1pm: float,
) -> None:
    """An aircraft still banked into a turn: the rejoin first continues that turn at its
    curvature and rolls out over LEAD_IN_S (zero curvature, G2 into the rejoin curve)."""
    from sna.avoidance.rejoin import LEAD_IN_S

    p = S_CURVE.position(300.0) + 20.0 * S_CURVE.normal(300.0)
    course = float(S_CURVE.heading(300.0))
    path, junction = rejoin_path(
        (float(p[0]), float(p[1])), course, S_CURVE, 600.0, curvature_1pm, 20.0
    )
    assert path.segment_count - S_CURVE.segment_count >= 3  # lead-in + curve (+ remainder)
    assert float(path.curvature_at_parameter(0.0)) == pytest.approx(curvature_1pm, rel=1e-6)
    assert float(path.s_at_parameter(1.0)) == pytest.approx(20.0 * LEAD_IN_S, rel=0.05)
    for u in (1.0, 4.0):  # straight where the lead-in ends and where the curve meets the path
        _, d1, d2 = path.derivatives_at_parameter(u, side="left")
        assert abs(d1[0] * d2[1] - d1[1] * d2[0]) < 1e-9 * np.hypot(*d1) ** 3
    assert path.position(junction) == pytest.approx(S_CURVE.position(600.0), abs=1e-6)
