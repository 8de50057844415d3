"""The autopilot flown in JSBSim: step responses, no chatter, bumpless engagement."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from sna.autopilot.gains import AutopilotGains, LoopGains, load_gains
from sna.autopilot.laws import Autopilot, AutopilotLimits
from sna.autopilot.pid import DerivativeMethod, Pid, PidGains, PidLimits
from sna.autopilot.tecs import G_MPS2
from sna.dynamics.interface import AircraftState, SurfaceCommand
from sna.dynamics.jsbsim_fdm import FdmConfig, JSBSimFDM
from sna.errors import InputError
from sna.guidance.path_follower import wrap_angle

Commands = Callable[[float], tuple[float, float, float]]  # t -> course, altitude, airspeed


def fly(airspeed_mps: float, duration_s: float, commands: Commands) -> dict[str, np.ndarray]:
    """Trim at 100 m MSL heading north, engage, fly ``commands`` at the control rate."""
    gains = load_gains()
    rate_hz = 120.0
    divider = round(rate_hz / gains.control_rate_hz)
    with JSBSimFDM(FdmConfig(payload_kg=1.0, origin_alt_msl_m=0.0, rate_hz=rate_hz)) as fdm:
        trim = fdm.trim(alt_msl_m=100.0, heading_rad=0.0, airspeed_mps=airspeed_mps)
        held = SurfaceCommand(
            trim.aileron_norm, trim.elevator_norm, trim.rudder_norm, trim.throttle_norm
        )
        autopilot = Autopilot(gains, 1.0 / gains.control_rate_hz)
        state = fdm.state()
        course, alt, speed = commands(0.0)
        autopilot.engage(
            state, held, course_cmd_rad=course, alt_cmd_msl_m=alt, airspeed_cmd_mps=speed
        )
        rows = []
        command = held
        for k in range(round(duration_s * rate_hz)):
            if k % divider == 0:
                course, alt, speed = commands(state.t_s)
                command = autopilot.step(
                    state, course_cmd_rad=course, alt_cmd_msl_m=alt, airspeed_cmd_mps=speed
                )
            state = fdm.step(command)
            rows.append(
                (state.t_s, state.course_rad, state.alt_msl_m, state.airspeed_mps, *command)
            )
    data = np.array(rows)
    names = ("t", "course", "alt", "speed", "aileron", "elevator", "rudder", "throttle")
    return {name: data[:, i] for i, name in enumerate(names)}


def overshoot_and_settling(
    t: np.ndarray, y: np.ndarray, start: float, target: float, band: float, t_step: float
) -> tuple[float, float]:
    """Overshoot beyond the target (in y's units) and the time after ``t_step`` from which y
    stays within ``band`` of the target."""
    direction = math.copysign(1.0, target - start)
    overshoot = max(0.0, float(np.max((y - target) * direction)))
    outside = np.nonzero(np.abs(y - target) > band)[0]
    settle = float(t[outside[-1]]) - t_step if outside.size else 0.0
    return overshoot, settle


def test_a_30_deg_course_step_at_20_mps() -> None:
    step = math.radians(30.0)
    run = fly(20.0, 35.0, lambda t: (step if t >= 1.0 else 0.0, 100.0, 20.0))
    over, settle = overshoot_and_settling(run["t"], np.degrees(run["course"]), 0.0, 30.0, 2.0, 1.0)
    assert over <= 0.10 * 30.0
    assert settle <= 15.0


def test_a_20_m_altitude_step() -> None:
    run = fly(20.0, 35.0, lambda t: (0.0, 120.0 if t >= 1.0 else 100.0, 20.0))
    over, settle = overshoot_and_settling(run["t"], run["alt"], 100.0, 120.0, 1.0, 1.0)
    assert over <= 2.0
    assert settle <= 20.0


def test_an_airspeed_step_from_15_to_20_mps() -> None:
    run = fly(15.3, 30.0, lambda t: (0.0, 100.0, 20.0 if t >= 1.0 else 15.3))
    _, settle = overshoot_and_settling(run["t"], run["speed"], 15.3, 20.0, 0.5, 1.0)
    assert settle <= 15.0
    assert np.max(np.abs(run["alt"] - 100.0)) < 3.0  # the altitude loop holds meanwhile


SERVO_RESOLUTION = 1e-4
"""Hysteresis of the reversal count, in normalized travel: 1e-4 of full throw is 0.002° of
elevator, far below any servo's resolution, and far above the 1e-9 float noise of the loop's
arithmetic (whose sign flips are not motion)."""


def reversals(position: np.ndarray, band: float = SERVO_RESOLUTION) -> int:
    """How often the surface changes direction by more than ``band`` (a hysteresis count)."""
    count, direction, extreme = 0, 0, float(position[0])
    for value in position[1:]:
        if direction >= 0 and value < extreme - band:
            count += direction > 0
            direction, extreme = -1, value
        elif direction <= 0 and value > extreme + band:
            count += direction < 0
            direction, extreme = 1, value
        elif direction > 0:
            extreme = max(extreme, value)
        elif direction < 0:
            extreme = min(extreme, value)
    return count


def test_reversal_count_sees_a_real_oscillation() -> None:
    t = np.arange(0.0, 10.0, 1.0 / 60.0)
    assert reversals(0.01 * np.sin(2 * math.pi * 3.0 * t)) == pytest.approx(59, abs=1)
    assert reversals(1e-9 * np.sin(2 * math.pi * 3.0 * t)) == 0


def test_no_chatter_in_steady_calm_tracking() -> None:
    """Each surface's rate changes sign less than once per second on average."""
    duration_s = 40.0
    run = fly(20.0, duration_s, lambda t: (math.radians(10.0) * (t >= 5.0), 100.0, 20.0))
    for surface in ("aileron", "elevator", "rudder", "throttle"):
        assert reversals(run[surface]) / duration_s < 1.0, surface


def test_engagement_is_bumpless() -> None:
    """At engagement on the trim point the first commands equal the trim commands."""
    gains = load_gains()
    with JSBSimFDM(FdmConfig(payload_kg=1.0, origin_alt_msl_m=0.0)) as fdm:
        trim = fdm.trim(alt_msl_m=100.0, heading_rad=0.5, airspeed_mps=18.0)
        held = SurfaceCommand(
            trim.aileron_norm, trim.elevator_norm, trim.rudder_norm, trim.throttle_norm
        )
        state = fdm.state()
        autopilot = Autopilot(gains, 1.0 / gains.control_rate_hz)
        kwargs = dict(
            course_cmd_rad=state.course_rad, alt_cmd_msl_m=state.alt_msl_m, airspeed_cmd_mps=18.0
        )
        autopilot.engage(state, held, **kwargs)
        first = autopilot.step(state, **kwargs)
    assert first.aileron_norm == pytest.approx(held.aileron_norm, abs=2e-3)
    assert first.elevator_norm == pytest.approx(held.elevator_norm, abs=2e-3)
    assert first.rudder_norm == pytest.approx(held.rudder_norm, abs=2e-3)
    assert first.throttle_norm == pytest.approx(held.throttle_norm, abs=2e-3)


def test_the_bank_command_respects_the_limit() -> None:
    gains = load_gains()
    limits = AutopilotLimits(bank_limit_rad=math.radians(20.0))
    run_limit = math.radians(20.0)
    with JSBSimFDM(FdmConfig(payload_kg=1.0, origin_alt_msl_m=0.0)) as fdm:
        trim = fdm.trim(alt_msl_m=100.0, heading_rad=0.0, airspeed_mps=20.0)
        held = SurfaceCommand(
            trim.aileron_norm, trim.elevator_norm, trim.rudder_norm, trim.throttle_norm
        )
        autopilot = Autopilot(gains, 1.0 / gains.control_rate_hz, limits)
        state = fdm.state()
        autopilot.engage(
            state, held, course_cmd_rad=0.0, alt_cmd_msl_m=100.0, airspeed_cmd_mps=20.0
        )
        banks = []
        for k in range(1200):
            if k % 2 == 0:
                command = autopilot.step(
                    state, course_cmd_rad=math.pi / 2, alt_cmd_msl_m=100.0, airspeed_cmd_mps=20.0
                )
                banks.append(autopilot.bank_cmd_rad)
            state = fdm.step(command)
    assert max(abs(b) for b in banks) == pytest.approx(run_limit)
    assert abs(state.roll_rad) < run_limit + math.radians(3.0)


def test_bad_limits_are_rejected() -> None:
    with pytest.raises(InputError, match="bank_limit_rad"):
        AutopilotLimits(bank_limit_rad=0.0)


class _PidCascade:
    """The obvious cascade: one :meth:`Pid.step` per loop (what ``Autopilot.step`` inlines)."""

    def __init__(self, gains: AutopilotGains, dt_s: float, limits: AutopilotLimits) -> None:
        def pid(loop: LoopGains, low: float, high: float, rate: float) -> Pid:
            return Pid(
                PidGains(loop.kp, loop.ki, loop.kd, 0.0, DerivativeMethod.BACKWARD),
                dt_s,
                PidLimits(output_min=low, output_max=high, rate_max_per_s=rate),
            )

        self.limits = limits
        self.course_kp = gains.course.kp
        self.keep = math.exp(-dt_s / limits.course_bias_decay_s)
        self.roll = pid(gains.roll, -1.0, 1.0, limits.surface_rate_per_s)
        self.pitch = pid(gains.pitch, -1.0, 1.0, limits.surface_rate_per_s)
        # the energy control: two PIs on the energy rate errors (see sna.autopilot.tecs)
        self.energy = pid(gains.energy, 0.0, 1.0, limits.throttle_rate_per_s)
        self.balance = pid(gains.balance, limits.pitch_min_rad, limits.pitch_max_rad, math.inf)
        self.gains, self.dt_s = gains, dt_s
        self.vdot = self.climb_cmd = 0.0
        self.velocity = (0.0, 0.0, 0.0)
        self.weight = 1.0
        self.washout_a = dt_s / (gains.yaw_damper.washout_s + dt_s)
        self.k_r = gains.yaw_damper.k_r
        self.bias = self.washout = self.rudder_trim = 0.0

    def engage(self, a: AircraftState, trim: SurfaceCommand, cmd: tuple[float, ...]) -> None:
        course, _alt, _speed, ff = cmd
        self.bias = a.roll_rad - ff - self.course_kp * wrap_angle(course - a.course_rad)
        self.roll.engage(0.0, trim.aileron_norm)
        self.pitch.engage(0.0, -trim.elevator_norm)
        self.energy.engage(0.0, trim.throttle_norm)
        self.balance.engage(0.0, a.pitch_rad)
        self.vdot, self.climb_cmd, self.weight = 0.0, a.v_up_mps, 1.0
        self.velocity = (a.v_east_mps, a.v_north_mps, a.v_up_mps)
        self.rudder_trim = trim.rudder_norm
        self.aileron_trim = trim.aileron_norm
        self.washout = a.r_radps

    def step(self, a: AircraftState, cmd: tuple[float, ...]) -> tuple[float, ...]:
        course, alt, speed, ff = cmd
        lim = self.limits.bank_limit_rad
        self.bias *= self.keep
        bank = ff + self.course_kp * wrap_angle(course - a.course_rad) + self.bias
        bank = min(max(bank, -lim), lim)
        aileron = self.roll.step(bank - a.roll_rad, -a.p_radps)
        pitch_cmd, throttle = self.tecs(a, alt, speed)
        elevator = -self.pitch.step(pitch_cmd - a.pitch_rad, -a.q_radps)
        self.washout += self.washout_a * (a.r_radps - self.washout)
        yd = self.gains.yaw_damper
        rudder = (
            self.rudder_trim
            + self.k_r * (a.r_radps - self.washout)
            + yd.k_beta * a.beta_rad
            + yd.k_ari * (aileron - self.aileron_trim)
        )
        rudder = min(max(rudder, -1.0), 1.0)
        return aileron, elevator, rudder, throttle, bank, pitch_cmd

    def tecs(self, a: AircraftState, alt: float, speed: float) -> tuple[float, float]:
        g, t, tecs = self.gains, self.dt_s, self.limits.tecs
        climb = min(
            max(g.altitude.kp * (alt - a.alt_msl_m), -tecs.sink_max_mps), tecs.climb_max_mps
        )
        step = tecs.vertical_accel_mps2 * t
        self.climb_cmd = min(max(climb, self.climb_cmd - step), self.climb_cmd + step)
        accel = g.airspeed.kp * (speed - a.airspeed_mps)
        accel = min(max(accel, -tecs.accel_max_mps2), tecs.accel_max_mps2)
        # inertial acceleration along the nose (same arithmetic order as Tecs.step)
        ve, vn, vu = self.velocity
        cp = math.cos(a.pitch_rad)
        along = (
            (a.v_east_mps - ve) * math.sin(a.heading_rad) * cp
            + (a.v_north_mps - vn) * math.cos(a.heading_rad) * cp
            + (a.v_up_mps - vu) * math.sin(a.pitch_rad)
        ) * (1.0 / t)
        self.velocity = (a.v_east_mps, a.v_north_mps, a.v_up_mps)
        self.vdot += t / (g.vdot_filter_s + t) * (along - self.vdot)
        gamma_c = self.climb_cmd / max(a.airspeed_mps, 1.0)
        e_gamma = (self.climb_cmd - a.v_up_mps) / max(a.airspeed_mps, 1.0)
        e_speed = (accel - self.vdot) / G_MPS2
        throttle = self.pi(self.energy, e_gamma + e_speed, g.energy_ff * gamma_c)
        w_step = tecs.speed_weight_rate_per_s * t
        at_stop = throttle in (0.0, 1.0)
        self.weight = max(self.weight - w_step, 0.0) if at_stop else min(self.weight + w_step, 1.0)
        e_b = self.weight * e_gamma - (2.0 - self.weight) * e_speed
        # the alpha limit caps the pitch command at theta + alpha_max - alpha
        ceiling = a.pitch_rad + tecs.alpha_max_rad - a.alpha_rad
        high = max(min(self.limits.pitch_max_rad, ceiling), self.limits.pitch_min_rad)
        pitch = self.pi(self.balance, e_b, self.weight * g.balance_ff * gamma_c, high)
        return pitch, throttle

    @staticmethod
    def pi(pid: Pid, error: float, feed_forward: float, high: float | None = None) -> float:
        """``Pid.step`` with a feed-forward added before the limits (clamping anti-windup)."""
        integral = pid.integral + pid._ki_half_t * (error + pid.prev_error)
        unlimited = pid._kp * error + integral + feed_forward
        out = min(max(unlimited, pid._out_min), pid._out_max if high is None else high)
        out = min(max(out, pid.output - pid._rate_step), pid.output + pid._rate_step)
        if out != unlimited and (
            (unlimited > out and integral > pid.integral)
            or (unlimited < out and integral < pid.integral)
        ):
            integral = pid.integral
        pid.integral, pid.prev_error, pid.output = integral, error, out
        return out


def _random_state(rng: np.random.Generator, t_s: float) -> AircraftState:
    v = rng.uniform(-30.0, 30.0, 2)
    return AircraftState(
        t_s, *rng.uniform(-500.0, 500.0, 3), *v, rng.uniform(-3.0, 3.0),
        *rng.uniform(-1.0, 1.0, 2), rng.uniform(-math.pi, math.pi),
        *rng.uniform(-2.0, 2.0, 3), rng.uniform(8.0, 30.0), 0.0, 0.0,
        rng.uniform(50.0, 150.0), 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
    )  # fmt: skip


@pytest.mark.parametrize("seed", range(4))
def test_inline_cascade_is_bit_identical_to_pid_steps(seed: int) -> None:
    # oracle for the inlined loops: random states and commands that drive every loop into its
    # output limits, rate limits and anti-windup, plus random gains (derivative on the error
    # in the altitude and airspeed loops too)
    rng = np.random.default_rng(seed)
    gains = load_gains()
    if seed % 2:
        gains = gains.replace(
            altitude=LoopGains(0.05, 0.01, 0.02), airspeed=LoopGains(0.2, 0.05, 0.03)
        )
    limits = AutopilotLimits(
        bank_limit_rad=math.radians(25.0 + 5 * seed), surface_rate_per_s=3.0 + seed
    )
    dt_s = 1.0 / gains.control_rate_hz
    fast = Autopilot(gains, dt_s, limits)
    slow = _PidCascade(gains, dt_s, limits)
    trim = SurfaceCommand(0.01, -0.05, 0.002, 0.4)
    state = _random_state(rng, 0.0)
    cmd = (0.3, 100.0, 20.0, 0.05)
    fast.engage(
        state, trim, course_cmd_rad=cmd[0], alt_cmd_msl_m=cmd[1], airspeed_cmd_mps=cmd[2],
        bank_ff_rad=cmd[3],
    )  # fmt: skip
    slow.engage(state, trim, cmd)
    limited = set()
    for k in range(1, 400):
        state = _random_state(rng, k * dt_s) if k % 40 else state
        if k % 25 == 0:
            cmd = (rng.uniform(-4.0, 4.0), rng.uniform(0.0, 300.0), rng.uniform(10.0, 30.0), 0.1)
        out = fast.step(
            state, course_cmd_rad=cmd[0], alt_cmd_msl_m=cmd[1], airspeed_cmd_mps=cmd[2],
            bank_ff_rad=cmd[3],
        )  # fmt: skip
        ref = slow.step(state, cmd)
        assert (*out, fast.bank_cmd_rad, fast.pitch_cmd_rad) == ref  # bit for bit
        limited.update(i for i, x in enumerate(ref[:4]) if abs(x) == 1.0 or x == 0.0)
    assert limited  # the limits were exercised
