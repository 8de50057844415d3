"""The scan weave: its parameters, the offset's phase and smoothness, and the weave flown with
the kinematic twin (realized amplitude, bank, excursion, path length, beam coverage)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import j0

from sna.dynamics.kinematic import KinematicAircraft, KinematicCommand, KinematicParams
from sna.errors import InputError
from sna.guidance import FollowerParams, PathFollower, bank_from_course
from sna.guidance.scan import (
    AMPLITUDE_MAX_RAD,
    ScanConfigError,
    ScanParams,
    ScanWeave,
    crab_angle_rad,
    crab_compensated,
    extra_path_fraction,
    lateral_excursion_m,
    peak_bank_rad,
    peak_course_rate_radps,
    sample_spacing_rad,
    scan_course_offset_rad,
    weave_heading_gain,
)
from sna.paths import BezierPath
from sna.randomness import stream
from sna.sensing.coverage import CoverageTracker
from sna.sensing.laser import LaserConfig, LaserRangeFinder
from sna.world import GroundPlane, Raycaster, World

ON = ScanParams(enabled=True)
DT_S = 0.02  # guidance and twin at 50 Hz
G = 9.80665


# ------------------------------------------------------------------------------- parameters


def test_defaults_are_the_documented_ones_and_off() -> None:
    p = ScanParams()
    assert p.amplitude_rad == pytest.approx(math.radians(8.0))
    assert p.period_s == 7.5
    assert p.enabled is False and p.active is False
    assert all(scan_course_offset_rad(t, p) == 0.0 for t in np.linspace(0.0, 30.0, 301))


def test_default_geometry_claims_of_the_docstring() -> None:
    gain = weave_heading_gain(ON)
    assert gain == pytest.approx(0.94, abs=0.005)
    a = ON.amplitude_rad * gain
    assert math.degrees(a) == pytest.approx(7.5, abs=0.05)
    realized = ScanParams(a, ON.period_s, enabled=True)
    # reach: the corridor edges from 228 m, the central +-20 m strip from 150 m
    assert 30.0 / math.tan(a) == pytest.approx(228.0, abs=1.5)
    assert 150.0 * math.tan(a) == pytest.approx(20.0, abs=0.5)
    # spacing: no 10 Hz gap at 360 m wider than a 2 m-radius trunk; a shorter period breaks it
    assert sample_spacing_rad(realized, 10.0) * 360.0 <= 4.0
    shorter = ScanParams(math.radians(8.0), 7.0, True)
    shorter_real = ScanParams(shorter.amplitude_rad * weave_heading_gain(shorter), 7.0, True)
    assert sample_spacing_rad(shorter_real, 10.0) * 360.0 > 4.0
    # the weave's bank is about a third of the 35 deg limit; the period fits the band transit
    assert math.degrees(peak_bank_rad(realized, 20.0)) == pytest.approx(12.6, abs=0.05)
    assert ON.period_s <= (360.0 - 150.0) / 20.0
    # cost: 3.1 m excursion, 0.43 % extra path
    assert lateral_excursion_m(realized, 20.0) == pytest.approx(3.1, abs=0.05)
    assert 100.0 * extra_path_fraction(ON, a) == pytest.approx(0.43, abs=0.005)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"amplitude_rad": -0.01}, "amplitude_rad"),
        ({"amplitude_rad": AMPLITUDE_MAX_RAD + 1e-6}, "amplitude_rad"),
        ({"amplitude_rad": math.nan}, "amplitude_rad"),
        ({"amplitude_rad": True}, "amplitude_rad"),
        ({"period_s": 0.0}, "period_s"),
        ({"period_s": -3.0}, "period_s"),
        ({"period_s": math.inf}, "period_s"),
        ({"enabled": 1}, "enabled"),
    ],
)
def test_bad_parameters_name_their_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ScanConfigError, match=f"^{field}:") as info:
        ScanParams(**kwargs)
    assert isinstance(info.value, InputError)


def test_integers_become_floats() -> None:
    p = ScanParams(0, 8, True)
    assert isinstance(p.amplitude_rad, float) and isinstance(p.period_s, float)
    assert not p.active  # zero amplitude does nothing even when enabled


# ------------------------------------------------------------------------------------ phase


def test_phase_zero_at_start_right_first_then_left() -> None:
    p = ScanParams(math.radians(8.0), 6.0, True)
    start = 4.0
    assert scan_course_offset_rad(start, p, start) == 0.0
    assert scan_course_offset_rad(start - 0.1, p, start) == 0.0
    first = np.linspace(start + 0.01, start + 2.99, 50)
    second = first + 3.0
    assert all(scan_course_offset_rad(t, p, start) > 0.0 for t in first)
    assert all(scan_course_offset_rad(t, p, start) < 0.0 for t in second)
    assert scan_course_offset_rad(start + 1.5, p, start) == pytest.approx(p.amplitude_rad)
    assert scan_course_offset_rad(start + 4.5, p, start) == pytest.approx(-p.amplitude_rad)


@settings(max_examples=200, deadline=None)
@given(
    amp_deg=st.floats(0.5, 30.0),
    period=st.floats(1.0, 60.0),
    start=st.floats(-100.0, 100.0),
    t=st.floats(0.0, 500.0),
    h=st.floats(1e-4, 1.0),
)
def test_bounded_periodic_and_lipschitz(
    amp_deg: float, period: float, start: float, t: float, h: float
) -> None:
    p = ScanParams(math.radians(amp_deg), period, True)
    ts = start + t
    a = scan_course_offset_rad(ts, p, start)
    assert abs(a) <= p.amplitude_rad + 1e-15
    assert scan_course_offset_rad(ts + period, p, start) == pytest.approx(a, abs=1e-9)
    b = scan_course_offset_rad(ts + h, p, start)
    assert abs(b - a) <= peak_course_rate_radps(p) * h * (1 + 1e-9) + 1e-15


@settings(max_examples=200, deadline=None)
@given(start=st.floats(-50.0, 50.0), dt=st.floats(0.0, 100.0), period=st.floats(1.0, 40.0))
def test_stop_lands_on_the_next_zero(start: float, dt: float, period: float) -> None:
    p = ScanParams(math.radians(12.0), period, True)
    weave = ScanWeave(p, start)
    asked = start + dt
    stopped = weave.stopped_at(asked)
    assert asked - 1e-6 * period <= stopped.stop_s < asked + 0.5 * period
    # a zero of the sine: the offset just before the stop is (nearly) zero, and 0 after it
    eps = 1e-6 * period
    just_before = weave.offset_rad(stopped.stop_s - eps)
    assert abs(just_before) <= peak_course_rate_radps(p) * 2 * eps + 1e-9
    assert stopped.offset_rad(stopped.stop_s) == 0.0
    assert stopped.offset_rad(stopped.stop_s + 0.3 * period) == 0.0
    assert not stopped.is_weaving(stopped.stop_s)
    # an earlier stop is kept
    assert stopped.stopped_at(asked + 5 * period).stop_s == stopped.stop_s


def test_weave_value_checks() -> None:
    with pytest.raises(ScanConfigError, match=r"^start_s:"):
        ScanWeave(ON, math.nan)
    with pytest.raises(ScanConfigError, match=r"^stop_s:"):
        ScanWeave(ON, 5.0, 4.0)
    w = ScanWeave(ON, 2.0)
    assert w.offset_rad(4.5) == scan_course_offset_rad(4.5, ON, 2.0)
    assert w.is_weaving(4.5) and not w.is_weaving(1.0)
    assert not ScanWeave(ScanParams(), 0.0).is_weaving(3.0)


# ------------------------------------------------------------------------------- formulas


@pytest.mark.parametrize("amp_deg", [2.0, 9.0, 20.0, 30.0])
def test_extra_path_fraction_is_the_mean_of_cos_oracle(amp_deg: float) -> None:
    a = math.radians(amp_deg)
    phase = np.linspace(0.0, 2 * math.pi, 200001)[:-1]
    mean_cos = float(np.mean(np.cos(a * np.sin(phase))))
    p = ScanParams(a, 10.0, True)
    assert extra_path_fraction(p) == pytest.approx(1.0 / mean_cos - 1.0, rel=1e-9)
    assert extra_path_fraction(p) == pytest.approx(1.0 / j0(a) - 1.0, rel=1e-12)


def test_helper_formulas() -> None:
    p = ScanParams(math.radians(10.0), 8.0, True)
    w = 2 * math.pi / 8.0
    assert peak_course_rate_radps(p) == pytest.approx(math.radians(10.0) * w)
    assert sample_spacing_rad(p, 50.0) == pytest.approx(math.radians(10.0) * w / 50.0)
    assert lateral_excursion_m(p, 20.0) == pytest.approx(20.0 * math.radians(10.0) / w)
    assert math.tan(peak_bank_rad(p, 20.0)) == pytest.approx(20.0 * math.radians(10) * w / G)


def test_heading_gain_is_a_band_pass() -> None:
    gains = [weave_heading_gain(ScanParams(period_s=t)) for t in (0.5, 2, 5, 10, 14, 30, 300)]
    assert gains[0] < 0.05 and gains[-1] < 0.1
    assert max(gains) == gains[3] or max(gains) == gains[4]
    no_lag = weave_heading_gain(ScanParams(period_s=14.0), bank_tau_s=1e-12)
    assert no_lag == pytest.approx(1.0, abs=2e-3)  # exactly 1 at sqrt(k c V) without lag


# ------------------------------------------------------------------------- flown with the twin


def fly(
    scan: ScanParams,
    seconds: float,
    laser_rate_hz: float | None = None,
    crosswind_mps: float = 0.0,
    compensate: bool = False,
):
    """Straight north path from the origin (wind blowing east); returns arrays (t, east, north,
    heading, roll, bank command, course) and (optionally) the mean coverage. ``compensate``
    widens the weave by the measured crab angle at the first zero after 10 s."""
    path = BezierPath.from_points([(0.0, -100.0), (0.0, 3000.0)])
    aircraft = KinematicAircraft(
        KinematicParams(dt_s=DT_S),
        east_m=0.0,
        north_m=0.0,
        alt_msl_m=100.0,
        heading_rad=0.0,
        airspeed_mps=20.0,
        wind_enu_mps=(crosswind_mps, 0.0, 0.0),
    )
    follower = PathFollower(path, FollowerParams(), alt_cmd_msl_m=100.0, airspeed_cmd_mps=20.0)
    weave = ScanWeave(scan, 0.0)
    switch_s = weave.stopped_at(10.0).stop_s if compensate else math.inf
    if compensate:
        weave = weave.stopped_at(10.0)
    laser = tracker = None
    if laser_rate_hz is not None:
        world = World(obstacles=(), ground=GroundPlane())
        laser = LaserRangeFinder(
            LaserConfig(rate_hz=laser_rate_hz), Raycaster(world), stream(3, "laser")
        )
        tracker = CoverageTracker()
    s = aircraft.state()
    rows, coverage = [], []
    for _ in range(round(seconds / DT_S)):
        if s.t_s >= switch_s:  # at a zero of the offset: restart wider, continuously
            wider = crab_compensated(scan, crab_angle_rad(s.heading_rad, s.course_rad))
            weave = ScanWeave(wider, switch_s)
            switch_s = math.inf
        g = follower.step(s, DT_S, course_offset_rad=weave.offset_rad(s.t_s))
        bank = bank_from_course(
            g.course_cmd_rad, s.course_rad, g.bank_ff_rad, s.groundspeed_mps, follower.params
        )
        new = aircraft.step(KinematicCommand(bank, 20.0, 100.0))
        if laser is not None:
            for smp in laser.samples_between(s, new):
                tracker.add(smp.perceived)
            if new.t_s > 20.0 and round(new.t_s / DT_S) % 25 == 0:
                coverage.append(tracker.coverage(new.t_s, (new.east_m, new.north_m), 0.0))
        s = new
        rows.append((s.t_s, s.east_m, s.north_m, s.heading_rad, s.roll_rad, bank, s.course_rad))
    return np.array(rows), (float(np.mean(coverage)) if coverage else math.nan)


def test_flown_weave_matches_the_linear_response_and_its_costs() -> None:
    log, _ = fly(ON, 50.0)
    steady = log[:, 0] > 20.0  # more than two periods
    _, east, north, heading, roll, bank_cmd, _ = log[steady].T
    gain = weave_heading_gain(ON)
    realized = float(np.max(np.abs(heading)))
    assert realized == pytest.approx(gain * ON.amplitude_rad, rel=0.01)
    # it swings both ways about the tangent and keeps the path on average
    assert float(np.min(heading)) == pytest.approx(-realized, rel=0.01)
    assert abs(float(np.mean(east))) < 0.3
    real = ScanParams(realized, ON.period_s, True)
    assert float(np.max(np.abs(east))) == pytest.approx(lateral_excursion_m(real, 20.0), rel=0.05)
    flown = float(np.sum(np.hypot(np.diff(east), np.diff(north))))
    extra = flown / float(north[-1] - north[0]) - 1.0
    assert extra == pytest.approx(extra_path_fraction(ON, realized), rel=0.05)
    # bank: the predicted steady demand, well inside the 35 deg limit, and continuous
    assert float(np.max(np.abs(roll))) == pytest.approx(peak_bank_rad(real, 20.0), rel=0.05)
    assert float(np.max(np.abs(bank_cmd))) < math.radians(20.0)
    assert float(np.max(np.abs(np.diff(log[:, 5])))) < math.radians(0.3)  # per 20 ms step


def test_no_scan_flies_the_centre_line() -> None:
    log, _ = fly(ScanParams(), 20.0)
    assert float(np.max(np.abs(log[:, 1]))) < 1e-9
    assert float(np.max(np.abs(log[:, 3]))) < 1e-12


def test_the_weave_sweeps_the_corridor() -> None:
    _, still = fly(ScanParams(), 32.0, laser_rate_hz=50.0)
    _, weaving = fly(ON, 32.0, laser_rate_hz=50.0)
    # a fixed beam sweeps one cell column of 20; the weave most of the corridor
    assert still == pytest.approx(1.0 / 20.0, abs=0.01)
    assert weaving > 0.7


# -------------------------------------------------------------------------------- crosswind


def test_crab_helpers() -> None:
    assert crab_angle_rad(-0.2, 0.1) == pytest.approx(-0.3)
    assert crab_angle_rad(3.1, -3.1) == pytest.approx(6.2 - 2 * math.pi)
    assert crab_angle_rad(math.pi, 0.0) == math.pi
    wide = crab_compensated(ON, -math.radians(11.5))
    assert wide.amplitude_rad == pytest.approx(math.radians(19.5))
    assert wide.period_s == ON.period_s and wide.enabled
    assert crab_compensated(ON, math.radians(11.5)) == wide
    assert crab_compensated(ON, 1.0).amplitude_rad == AMPLITUDE_MAX_RAD
    assert not crab_compensated(ScanParams(), 0.2).active
    with pytest.raises(ScanConfigError, match=r"^crab_rad:"):
        crab_compensated(ON, math.nan)


def test_in_a_crosswind_the_beam_crabs_upwind_and_the_wider_weave_reaches_back() -> None:
    wind, crab = 4.0, math.asin(4.0 / 20.0)  # blowing east: the nose points west of north
    plain, _ = fly(ON, 45.0, crosswind_mps=wind)
    wide, _ = fly(ON, 45.0, crosswind_mps=wind, compensate=True)

    def periods(log: np.ndarray, t0: float) -> np.ndarray:  # two whole periods from t0
        return log[(log[:, 0] > t0) & (log[:, 0] <= t0 + 2 * ON.period_s)]

    p = periods(plain, 3 * ON.period_s)
    # the follower holds the path; the heading weaves about -crab and never looks east of it
    assert abs(float(np.mean(p[:, 1]))) < 0.3 and float(np.max(np.abs(p[:, 1]))) < 4.0
    assert float(np.mean(p[:, 6])) == pytest.approx(0.0, abs=0.003)
    assert float(np.mean(p[:, 3])) == pytest.approx(-crab, abs=0.01)
    assert float(np.max(p[:, 3])) < 0.0
    # widened by the crab (restarted at 11.25 s), the beam swings about as far past the track
    # as in still air, and the aircraft still keeps the path
    w = periods(wide, 11.25 + 2 * ON.period_s)
    still = ON.amplitude_rad * weave_heading_gain(ON)
    assert float(np.max(w[:, 3])) == pytest.approx(still, abs=math.radians(1.5))
    assert abs(float(np.mean(w[:, 1]))) < 1.0 and float(np.max(np.abs(w[:, 1]))) < 10.0
