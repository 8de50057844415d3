"""The P 200 autopilot at run time: the designed cascade stepped with plain floats.

Loops (gains from :mod:`sna.autopilot.gains`, structure and signs as in
:mod:`sna.autopilot.design`, which is what the margins were computed for):

- course → bank: ``φc = φ_ff + kp (χc − χ) + b``, limited to ± ``bank_limit_rad`` (default
  35°); χ is the course over ground, χc and the curvature feed-forward φ_ff come from guidance.
  The loop is proportional (see :mod:`sna.autopilot.design`); ``b`` is the engagement bias that
  makes the take-over bumpless and then decays with ``course_bias_decay_s`` (a proportional
  loop cannot hold a bias forever: in a crosswind it would become a steady cross-track error);
- bank → aileron: ``δa = PI(φc − φ) − kd p``;
- altitude and airspeed → pitch command and throttle: the total energy control of
  :mod:`sna.autopilot.tecs` (climb-rate and acceleration limits, airspeed priority when the
  throttle is at a stop), ``θc`` limited to [``pitch_min_rad``, ``pitch_max_rad``];
- pitch → elevator: ``δe = −[PI(θc − θ) − kd q]`` (positive elevator pitches nose down);
- turn coordination: ``δr = δr_trim + k_r · washout(r) + k_β β + k_ari (δa − δa_trim)`` (yaw
  damper, sideslip feedback, aileron-rudder interconnect).

Every PID has clamping anti-windup, output saturation and an output rate limit, and
:meth:`Autopilot.engage` is bumpless: each integrator is set so that the first outputs equal the
trim (the commands the aircraft flies with when the autopilot takes over).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sna.autopilot.gains import AutopilotGains, LoopGains
from sna.autopilot.pid import DerivativeMethod, Pid, PidGains, PidLimits
from sna.autopilot.tecs import Tecs, TecsLimits
from sna.dynamics.interface import AircraftState, SurfaceCommand
from sna.errors import InputError
from sna.guidance.path_follower import wrap_angle

__all__ = ["Autopilot", "AutopilotLimits"]

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_atan2 = math.atan2
_fmod = math.fmod
_new_tuple = tuple.__new__
"""Positional NamedTuple construction without the generated ``__new__``'s keyword handling."""


@dataclass(frozen=True, slots=True)
class AutopilotLimits:
    """Command limits and output rate limits (SI, radians; surfaces normalized)."""

    bank_limit_rad: float = math.radians(35.0)
    pitch_min_rad: float = math.radians(-15.0)
    pitch_max_rad: float = math.radians(20.0)
    surface_rate_per_s: float = 6.0
    """Normalized surface travel per second (full throw, -1 to 1, in 1/3 s)."""
    throttle_rate_per_s: float = 2.0
    course_bias_decay_s: float = 3.0
    """Time constant of the course loop's engagement bias."""
    tecs: TecsLimits = field(default_factory=TecsLimits)
    """Climb-rate, vertical-acceleration and acceleration limits of the energy control."""

    def __post_init__(self) -> None:
        if not 0.0 < self.bank_limit_rad < math.radians(75.0):
            raise InputError(f"bank_limit_rad must be in (0, 75°), got {self.bank_limit_rad}")
        if not self.pitch_min_rad < 0.0 < self.pitch_max_rad:
            raise InputError("pitch limits must bracket 0")
        if not (self.surface_rate_per_s > 0.0 and self.throttle_rate_per_s > 0.0):
            raise InputError("rate limits must be > 0")
        if not (math.isfinite(self.course_bias_decay_s) and self.course_bias_decay_s > 0.0):
            raise InputError("course_bias_decay_s must be > 0")


def _pid(gains: LoopGains, dt_s: float, low: float, high: float, rate: float) -> Pid:
    # kd acts on the measured body rate (``error_rate``), never on a differenced error, so the
    # derivative filter is unused: backward form with tf = 0.
    return Pid(
        PidGains(
            kp=gains.kp, ki=gains.ki, kd=gains.kd, tf_s=0.0, derivative=DerivativeMethod.BACKWARD
        ),
        dt_s,
        PidLimits(output_min=low, output_max=high, rate_max_per_s=rate),
    )


def _loop_constants(pid: Pid, *, rate_form: bool) -> tuple[float, ...]:
    """The coefficients :meth:`Pid.step` uses, for the inline cascade: ``rate_form`` (the
    derivative is ``kd · error_rate``) gives (kp, ki·T/2, kd, out_min, out_max, rate step),
    otherwise (kp, ki·T/2, a, c, out_min, out_max, rate step)."""
    head = (pid._kp, pid._ki_half_t)
    tail = (pid._out_min, pid._out_max, pid._rate_step)
    return head + ((pid._kd,) if rate_form else (pid._a, pid._c)) + tail


def _rate_form_pid(
    kp: float,
    ki_half_t: float,
    kd: float,
    out_min: float,
    out_max: float,
    rate_step: float,
    integral_prev: float,
    error_prev: float,
    out_prev: float,
    error: float,
    rate_rad_s: float,
) -> tuple[float, float, float]:
    """One :meth:`Pid.step` of a rate-form loop (see :func:`_loop_constants`) on ``error`` with
    the derivative ``-rate_rad_s`` (the measured body rate), clamping anti-windup, in the
    arithmetic order of :meth:`Pid.step`: the new (integral, error, output)."""
    integral = integral_prev + ki_half_t * (error + error_prev)
    unlimited = kp * error + integral + kd * -rate_rad_s
    out = unlimited
    if out > out_max:
        out = out_max
    elif out < out_min:
        out = out_min
    if out > out_prev + rate_step:
        out = out_prev + rate_step
    elif out < out_prev - rate_step:
        out = out_prev - rate_step
    if out != unlimited and (
        (unlimited > out and integral > integral_prev)
        or (unlimited < out and integral < integral_prev)
    ):
        integral = integral_prev
    return integral, error, out


class Autopilot:
    """The cascade with explicit float state. ``step`` is called at the control rate.

    Each loop is defined by a :class:`~sna.autopilot.pid.Pid` (gains, limits, engagement), but
    at run time the cascade steps the four loops inline on a flat list of floats: the
    arithmetic of :meth:`Pid.step` with clamping anti-windup, in the same order, so the outputs
    are bit-identical (a test checks it against the cascade of ``Pid.step`` calls) at a
    fraction of the cost of four method calls. The ``Pid`` objects keep the state of the last
    engagement only.
    """

    __slots__ = (
        "_aileron_trim",
        "_k",
        "_k_ari",
        "_k_beta",
        "_pitch",
        "_roll",
        "_rudder_trim",
        "_tecs",
        "_x",
        "bank_cmd_rad",
        "dt_s",
        "gains",
        "limits",
        "pitch_cmd_rad",
    )

    def __init__(
        self, gains: AutopilotGains, dt_s: float, limits: AutopilotLimits | None = None
    ) -> None:
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            raise InputError(f"autopilot dt_s must be > 0, got {dt_s}")
        self.gains = gains
        self.limits = AutopilotLimits() if limits is None else limits
        self.dt_s = dt_s
        lim = self.limits
        if gains.course.ki != 0.0 or gains.course.kd != 0.0:
            raise InputError("the course loop is proportional: ki and kd must be 0")
        self._roll = _pid(gains.roll, dt_s, -1.0, 1.0, lim.surface_rate_per_s)
        # the pitch PID's output is minus the elevator
        self._pitch = _pid(gains.pitch, dt_s, -1.0, 1.0, lim.surface_rate_per_s)
        self._tecs = Tecs(
            gains, dt_s, lim.tecs, lim.pitch_min_rad, lim.pitch_max_rad, lim.throttle_rate_per_s
        )
        tau = gains.yaw_damper.washout_s
        washout_a = dt_s / (tau + dt_s)  # backward-Euler low-pass inside the washout
        self._k = (
            gains.course.kp,
            math.exp(-dt_s / lim.course_bias_decay_s),  # the bias's decay per step
            lim.bank_limit_rad,
            washout_a,
            gains.yaw_damper.k_r,
            *_loop_constants(self._roll, rate_form=True),
            *_loop_constants(self._pitch, rate_form=True),
        )
        self._rudder_trim = self._aileron_trim = 0.0
        self._k_beta = gains.yaw_damper.k_beta
        self._k_ari = gains.yaw_damper.k_ari
        self.bank_cmd_rad = 0.0
        self.pitch_cmd_rad = 0.0
        # roll: integral, previous error, output; pitch the same; course bias; washout state
        self._x = [0.0] * 8

    @property
    def tecs(self) -> Tecs:
        """The energy control (its speed weight and climb-rate command, for logs and tests)."""
        return self._tecs

    def engage(
        self,
        aircraft: AircraftState,
        trim: SurfaceCommand,
        *,
        course_cmd_rad: float,
        alt_cmd_msl_m: float,
        airspeed_cmd_mps: float,
        bank_ff_rad: float = 0.0,
    ) -> None:
        """Take over bumplessly from ``trim`` with the aircraft in state ``aircraft``."""
        a = aircraft
        course_error = wrap_angle(course_cmd_rad - a.course_rad)
        self.bank_cmd_rad = a.roll_rad
        course_bias = a.roll_rad - bank_ff_rad - self._k[0] * course_error
        self._roll.engage(self.bank_cmd_rad - a.roll_rad, trim.aileron_norm)
        self.pitch_cmd_rad = a.pitch_rad
        self._pitch.engage(self.pitch_cmd_rad - a.pitch_rad, -trim.elevator_norm)
        self._tecs.engage(
            (a.v_east_mps, a.v_north_mps, a.v_up_mps), a.pitch_rad, trim.throttle_norm
        )
        self._rudder_trim = trim.rudder_norm
        self._aileron_trim = trim.aileron_norm
        r, p = self._roll, self._pitch
        self._x = [
            r.integral,
            r.prev_error,
            r.output,
            p.integral,
            p.prev_error,
            p.output,
            course_bias,
            a.r_radps,
        ]

    def step(
        self,
        aircraft: AircraftState,
        *,
        course_cmd_rad: float,
        alt_cmd_msl_m: float,
        airspeed_cmd_mps: float,
        bank_ff_rad: float = 0.0,
    ) -> SurfaceCommand:
        """One control period: guidance commands and the measured state in, surfaces out."""
        return self._step(aircraft, course_cmd_rad, alt_cmd_msl_m, airspeed_cmd_mps, bank_ff_rad)

    def _step(
        self,
        a: AircraftState,
        course_cmd_rad: float,
        alt_cmd_msl_m: float,
        airspeed_cmd_mps: float,
        bank_ff_rad: float,
    ) -> SurfaceCommand:
        """:meth:`step` with positional arguments (the pilot's hot path)."""
        (
            course_kp,
            bias_keep,
            bank_limit,
            washout_a,
            k_r,
            r_kp,
            r_ki,
            r_kd,
            r_lo,
            r_hi,
            r_rate,
            p_kp,
            p_ki,
            p_kd,
            p_lo,
            p_hi,
            p_rate,
        ) = self._k
        (r_i, r_e, r_o, p_i, p_e, p_o, bias, wash) = self._x
        # fields of AircraftState by index: 4, 5 velocity east/north, 6 up, 7 roll, 8 pitch,
        # 10-12 p, q, r, 13 airspeed, 16 alt_msl
        bias *= bias_keep
        error = course_cmd_rad - _atan2(a[4], a[5])  # a.course_rad
        # wrap_angle, inlined
        error = _fmod(error + _PI, _TWO_PI)
        if error <= 0.0:
            error += _TWO_PI
        error -= _PI
        bank = bank_ff_rad + course_kp * error + bias
        bank = -bank_limit if bank < -bank_limit else (bank_limit if bank > bank_limit else bank)
        self.bank_cmd_rad = bank

        # roll: Pid.step(bank - roll, -p), clamping anti-windup
        r_i, r_e, r_o = _rate_form_pid(
            r_kp, r_ki, r_kd, r_lo, r_hi, r_rate, r_i, r_e, r_o, bank - a[7], a[10]
        )
        aileron = r_o

        # altitude and airspeed: the energy control
        pitch_cmd, throttle = self._tecs.step(a, alt_cmd_msl_m, airspeed_cmd_mps)
        self.pitch_cmd_rad = pitch_cmd

        # pitch: -Pid.step(pitch_cmd - pitch, -q)
        p_i, p_e, p_o = _rate_form_pid(
            p_kp, p_ki, p_kd, p_lo, p_hi, p_rate, p_i, p_e, p_o, pitch_cmd - a[8], a[11]
        )
        elevator = -p_o

        # turn coordination: rudder trim + k_r · washout(r) + k_beta · β + k_ari · Δaileron
        r = a[12]
        wash += washout_a * (r - wash)
        rudder = (
            self._rudder_trim
            + k_r * (r - wash)
            + self._k_beta * a[15]
            + self._k_ari * (aileron - self._aileron_trim)
        )
        rudder = -1.0 if rudder < -1.0 else (1.0 if rudder > 1.0 else rudder)
        self._x = [r_i, r_e, r_o, p_i, p_e, p_o, bias, wash]
        return _new_tuple(SurfaceCommand, (aileron, elevator, rudder, throttle))
