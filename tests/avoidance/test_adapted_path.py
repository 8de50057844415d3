"""The adapted flight path: side from kappa, the drift and rejoin geometry, escalation, memory,
advisories and the vertical (PULL_UP) avoidance, on real Bézier paths."""

from __future__ import annotations

import itertools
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
from sna.avoidance.detection import Detection, DetectionConfig
from sna.dynamics.interface import AircraftState
from sna.errors import InputError
from sna.paths.bezier import BezierPath
from sna.sensing.laser import PerceivedSample

CFG = AdaptedPathConfig()
LEFT_TURN = BezierPath.from_points([(0.0, 0.0), (300.0, 0.0), (600.0, 200.0)])
RIGHT_TURN = BezierPath.from_points([(0.0, 0.0), (300.0, 0.0), (600.0, -200.0)])
STRAIGHT = BezierPath.from_points([(0.0, 0.0), (2000.0, 0.0)])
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


def step(state: AvoidanceState, aircraft: AircraftState, range_m: float | None = None):
    if range_m is not None:
        state = avoidance_on_sample(state, level_return(aircraft, range_m), aircraft, CFG)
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
    assert path.segment_count == 1
    assert junction == pytest.approx(path.length_m)
    assert path.end_m == pytest.approx(S_CURVE.end_m)


# ------------------------------------------------------------------------------- the manager


def events_of(kind: type, events: tuple) -> list:
    return [e for e in events if isinstance(e, kind)]


def test_first_detection_gives_ta_then_ra_and_a_5_degree_drift_right() -> None:
    state = avoidance_start(LEFT_TURN)
    s0 = 100.0
    aircraft = on_path(LEFT_TURN, s0, 5.0)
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
    assert det.position_enu_m == pytest.approx((aircraft.east_m, aircraft.north_m, 50.0))
    assert out.path is not None
    # the drift differs from the original course by +5 deg (to the right)
    original_course = float(LEFT_TURN.heading(s0))
    assert math.degrees(drift_line_course(out.path) - original_course) == pytest.approx(5.0)
    # a second update hands out nothing new
    state, again = step(state, on_path(out.path, 2.0, 5.1))
    assert again.path is None and again.events == ()


def test_escalation_iii_ii_i_keeps_the_side() -> None:
    state = avoidance_start(S_CURVE)
    # detection where kappa > 0 (x ~ 300): right
    a1 = on_path(S_CURVE, 300.0, 0.0)
    assert S_CURVE.closest_point((a1.east_m, a1.north_m)).curvature_1pm > 0.0
    state, out1 = step(state, a1, 340.0)
    # later returns come where the planned path turns right (kappa < 0), closer each time
    a2 = on_path(S_CURVE, 900.0, 1.0)
    a3 = on_path(S_CURVE, 930.0, 2.0)
    assert S_CURVE.closest_point((a2.east_m, a2.north_m)).curvature_1pm < 0.0
    state, out2 = step(state, a2, 280.0)
    state, out3 = step(state, a3, 140.0)
    dets = [events_of(Detection, o.events)[0] for o in (out1, out2, out3)]
    assert [d.category for d in dets] == [Category.III, Category.II, Category.I]
    assert {d.direction for d in dets} == {Direction.RIGHT}
    for aircraft, out, deg in ((a1, out1, 5.0), (a2, out2, 10.0), (a3, out3, 15.0)):
        assert out.path is not None
        ref = float(S_CURVE.heading(S_CURVE.closest_point((aircraft.east_m, aircraft.north_m)).s_m))
        delta = math.degrees(math.remainder(drift_line_course(out.path) - ref, 2 * math.pi))
        assert delta == pytest.approx(deg, abs=1e-6)
        assert [e.level for e in events_of(Advisory, out.events)][-1] is AdvisoryLevel.RA
    # each escalation closes the previous drift record
    records = events_of(Manoeuvre, out2.events) + events_of(Manoeuvre, out3.events)
    assert [(r.category, r.drift_deg) for r in records] == [
        (Category.III, pytest.approx(5.0)),
        (Category.II, pytest.approx(10.0)),
    ]
    # a farther return of the same obstacle (15 m back, the same hit point) while still
    # turning onto the drift line: no de-escalation, no new path
    a4 = on_path(S_CURVE, 915.0, 2.5)
    hit3 = dets[2].hit_enu_m
    state, out4 = step(state, a4, math.hypot(hit3[0] - a4.east_m, hit3[1] - a4.north_m))
    assert out4.path is None and out4.events == ()
    assert state.category is Category.I
    assert math.degrees(state.drift_rad) == pytest.approx(15.0)


def test_the_papers_fig7_states_b_and_c_give_iii_then_i_to_the_right() -> None:
    """The paper's own Fig. 7 events, replayed at its states (our flight does not reach C: see
    tests/avoidance/test_strategy.py): at B (349, 100) heading east, O1 (700, 100) at 351 m is
    category III, 5 deg right; at C (583, 55) the beam on O2 (700, 50) at 117 m is a new
    obstacle of category I: the drift escalates, still right (kappa > 0), by the Table 2
    difference (15 - 5 deg) beyond the drift course held since B, so at least 15 deg from the
    original course (which has turned left by C)."""
    fig7 = BezierPath.from_points([(100.0, 100.0), (350.0, 97.0), (700.0, 100.0), (1000.0, 700.0)])
    b = pose(12.5, 349.0, 100.0, math.pi / 2)
    state = avoidance_start(fig7)
    state, out_b = step(state, b, 351.0)
    toward_o2 = math.atan2(700.0 - 583.0, 50.0 - 55.0)  # course (from north) C -> O2
    c = pose(24.6, 583.0, 55.0, toward_o2)
    state, out_c = step(state, c, 117.0)
    det_b, det_c = (events_of(Detection, o.events)[0] for o in (out_b, out_c))
    assert (det_b.category, det_b.direction) == (Category.III, Direction.RIGHT)
    assert (det_c.category, det_c.direction) == (Category.I, Direction.RIGHT)
    assert det_b.kappa_per_m > 0.0 and det_c.kappa_per_m > 0.0
    assert det_c.range_m == pytest.approx(117.0)
    assert out_c.path is not None and state.category is Category.I
    held, escalated = drift_line_course(out_b.path), drift_line_course(out_c.path)
    ref_b = float(fig7.heading(fig7.closest_point((349.0, 100.0)).s_m))
    assert math.degrees(held - ref_b) == pytest.approx(5.0)
    assert math.degrees(escalated - held) == pytest.approx(10.0)
    ref = float(fig7.heading(fig7.closest_point((583.0, 55.0)).s_m))
    assert math.degrees(math.remainder(escalated - ref, 2 * math.pi)) >= 15.0
    assert [e.level for e in events_of(Advisory, out_c.events)][-1] is AdvisoryLevel.RA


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


def test_a_remembered_obstacle_still_ahead_once_established_turns_further_out() -> None:
    """A wall at x = 440 m (rule 3 off, so it stays an obstacle): while the aircraft turns onto
    the 5 deg drift line its returns change nothing; once established on the line (course
    within 2 deg) a return means the line still hits it: 5 + 5 deg."""
    config = AdaptedPathConfig(
        entry_leg_m=10.0, detection=DetectionConfig(wide_obstacle_m=math.inf)
    )

    def go(state: AvoidanceState, aircraft: AircraftState, range_m: float):
        state = avoidance_on_sample(state, level_return(aircraft, range_m), aircraft, config)
        return avoidance_update(state, aircraft, config)

    state, out = go(avoidance_start(STRAIGHT), on_path(STRAIGHT, 100.0, 0.0), 340.0)
    drift = out.path
    replanned_at = None
    for k in range(1, 40):
        a = on_path(drift, 2.0 * k, 0.1 * k)
        state, out = go(state, a, (440.0 - a.east_m) / math.sin(a.heading_rad))
        if out.path is not None:
            replanned_at = a
            break
    assert replanned_at is not None
    off_deg = math.degrees(replanned_at.heading_rad - math.pi / 2)
    assert 3.0 < off_deg < 5.0 + 1e-9  # established: within 2 deg of the 5 deg drift course
    assert len(state.tracks) == 1 and state.category is Category.III
    assert math.degrees(drift_line_course(out.path) - math.pi / 2) == pytest.approx(10.0)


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


def test_moving_obstacle_escalates_by_time_to_go() -> None:
    """Head-on traffic at 20 m/s, first seen at 340 m (III by distance): once its motion is
    known, tau = D / 40 m/s is below 10 s and the category becomes I."""
    state = avoidance_start(STRAIGHT)
    outs = []
    for k in range(6):
        t = 0.1 * k
        aircraft = pose(t, 20.0 * t, 0.0, math.pi / 2)
        hit_e = 360.0 - 20.0 * t
        state, out = step(state, aircraft, hit_e - aircraft.east_m)
        outs.append(out)
    dets = [d for o in outs for d in events_of(Detection, o.events)]
    assert dets[0].category is Category.III and not dets[0].moving
    escalated = dets[-1]
    assert escalated.moving
    assert escalated.category is Category.I
    assert escalated.time_to_go_s == pytest.approx(escalated.range_m / 40.0, rel=1e-6)
    levels = [a.level for o in outs for a in events_of(Advisory, o.events)]
    assert levels == [AdvisoryLevel.TA, AdvisoryLevel.RA, AdvisoryLevel.RA]


# ------------------------------------------------------------------------------------ vertical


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
        table_deg = math.degrees(CFG.table.drift_rad(record.category))
        assert record.drift_deg >= table_deg - 1e-9
        assert record.direction in (Direction.LEFT, Direction.RIGHT)
    # consecutive drift records (escalations, no rejoin between) keep the side
    for a, b in itertools.pairwise(drifts):
        if b.t_start_s == a.t_end_s:
            assert a.direction is b.direction
