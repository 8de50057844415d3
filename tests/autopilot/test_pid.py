"""The discrete PID: exact against python-control's Tustin discretization, and its limits."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from sna.autopilot import AntiWindup, DerivativeMethod, Pid, PidGains, PidLimits
from sna.errors import InputError
from sna.randomness import stream

DT_S = 0.02


def continuous_pid(g: PidGains) -> control.TransferFunction:
    s = control.tf("s")
    law = g.kp + 0 * s
    if g.ki:
        law = law + g.ki / s
    if g.kd:
        law = law + g.kd * s / (g.tf_s * s + 1)
    return law


def run(pid: Pid, errors: np.ndarray) -> np.ndarray:
    return np.array([pid.step(float(e)) for e in errors])


@pytest.mark.parametrize(
    "gains",
    [
        PidGains(kp=1.3),
        PidGains(kp=0.8, ki=0.35),
        PidGains(kp=2.0, ki=0.5, kd=0.3, tf_s=0.05),
        PidGains(kp=0.0, ki=0.0, kd=1.1, tf_s=0.2),
    ],
)
def test_unsaturated_output_equals_control_tustin_discretization(gains: PidGains) -> None:
    errors = stream(7, "pid-test").normal(size=400)
    errors[:50] = 1.0  # a step at the start
    reference = control.sample_system(continuous_pid(gains), DT_S, "tustin")
    t = np.arange(errors.size) * DT_S
    expected = control.forced_response(reference, t, errors).outputs
    got = run(Pid(gains, DT_S), errors)
    np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-10)
    assert np.max(np.abs(got)) > 0.5  # the comparison is not between two zero signals


def test_backward_difference_derivative_equals_control_backward_diff() -> None:
    gains = PidGains(kp=0.0, kd=0.7, tf_s=0.1, derivative=DerivativeMethod.BACKWARD)
    errors = stream(8, "pid-test").normal(size=300)
    s = control.tf("s")
    reference = control.sample_system(0.7 * s / (0.1 * s + 1), DT_S, "backward_diff")
    expected = control.forced_response(reference, np.arange(300) * DT_S, errors).outputs
    np.testing.assert_allclose(run(Pid(gains, DT_S), errors), expected, rtol=1e-10, atol=1e-10)


def test_backward_difference_allows_an_unfiltered_derivative() -> None:
    pid = Pid(PidGains(kp=0.0, kd=0.5, derivative=DerivativeMethod.BACKWARD), DT_S)
    out = run(pid, np.array([0.0, 1.0, 1.0, 3.0]))
    np.testing.assert_allclose(out, [0.0, 0.5 / DT_S, 0.0, 1.0 / DT_S])


def test_measured_error_rate_replaces_the_filtered_difference() -> None:
    pid = Pid(PidGains(kp=2.0, kd=0.25, tf_s=0.05), DT_S)
    assert pid.step(1.0, error_rate=-4.0) == pytest.approx(2.0 * 1.0 + 0.25 * -4.0)


def test_output_saturation_and_clamping_anti_windup() -> None:
    gains = PidGains(kp=0.5, ki=2.0)
    limits = PidLimits(output_min=-1.0, output_max=1.0, anti_windup=AntiWindup.CLAMPING)
    errors = np.concatenate((np.full(500, 3.0), np.full(200, -0.5)))
    clamped = run(Pid(gains, DT_S, limits), errors)
    wound = run(Pid(gains, DT_S, PidLimits(-1.0, 1.0, anti_windup=AntiWindup.NONE)), errors)
    assert np.all(np.abs(clamped) <= 1.0) and np.all(np.abs(wound) <= 1.0)
    assert clamped[499] == 1.0
    # After the error flips, the clamped loop leaves the limit at once; the wound-up one lags.
    leave_clamped = int(np.argmax(clamped[500:] < 1.0))
    leave_wound = int(np.argmax(wound[500:] < 1.0)) if np.any(wound[500:] < 1.0) else 200
    assert leave_clamped <= 1
    assert leave_wound > 100


def test_back_calculation_keeps_the_integrator_near_the_limit() -> None:
    gains = PidGains(kp=0.5, ki=2.0)
    limits = PidLimits(-1.0, 1.0, anti_windup=AntiWindup.BACK_CALCULATION, tracking_time_s=0.2)
    pid = Pid(gains, DT_S, limits)
    run(pid, np.full(1000, 3.0))
    # discrete steady state of back-calculation: the integrator gain per step ki T e equals the
    # tracking correction T/Tt (u_unlimited - u_limit), so kp e + I - u_limit = ki e (Tt - T)
    excess = pid.gains.kp * 3.0 + pid.integral - 1.0
    assert excess == pytest.approx(2.0 * 3.0 * (0.2 - DT_S), rel=1e-9)
    unprotected = Pid(gains, DT_S, PidLimits(-1.0, 1.0, anti_windup=AntiWindup.NONE))
    run(unprotected, np.full(1000, 3.0))
    assert unprotected.integral > 100.0


def test_rate_limit_bounds_every_change() -> None:
    limits = PidLimits(rate_max_per_s=0.5)
    pid = Pid(PidGains(kp=1.0), DT_S, limits)
    out = run(pid, np.concatenate((np.full(150, 1.0), np.full(250, -1.0))))
    steps = np.diff(np.concatenate(([0.0], out)))
    assert np.max(np.abs(steps)) <= 0.5 * DT_S + 1e-15
    assert out[99] == pytest.approx(1.0)  # 1.0 reached after 1.0 / (0.5 * 0.02) = 100 steps
    assert out[98] < 1.0
    assert out[-1] == pytest.approx(-1.0)


def test_bumpless_engagement() -> None:
    gains = PidGains(kp=0.8, ki=0.4, kd=0.1, tf_s=0.05)
    pid = Pid(gains, DT_S, PidLimits(-0.3, 0.3))
    assert pid.engage(error=0.2, output=0.1) == 0.1
    first = pid.step(0.2)
    assert first == pytest.approx(0.1 + 0.4 * DT_S * 0.2, abs=1e-15)  # only the integrator moves
    assert pid.engage(error=0.0, output=5.0) == 0.3  # engagement respects the output range


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: PidGains(kp=1.0, kd=0.1), "tf_s > 0"),
        (lambda: PidGains(kp=math.nan), "finite"),
        (lambda: PidGains(kp=1.0, tf_s=-1.0), "tf_s"),
        (lambda: PidLimits(output_min=1.0, output_max=1.0), "output_min"),
        (lambda: PidLimits(rate_max_per_s=0.0), "rate_max"),
        (lambda: Pid(PidGains(kp=1.0), 0.0), "dt_s"),
    ],
)
def test_invalid_configuration_is_an_input_error(make, match: str) -> None:
    with pytest.raises(InputError, match=match):
        make()
