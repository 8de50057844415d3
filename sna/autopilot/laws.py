"""The P 200 autopilot at run time: the designed cascade stepped with plain floats.

Loops (gains from :mod:`sna.autopilot.gains`, structure and signs as in
:mod:`sna.autopilot.design`, which is what the margins were computed for):

- course → bank: ``φc = φ_ff + kp (χc − χ) + b``, limited to ± ``bank_limit_rad`` (default
  35°); χ is the course over ground, χc and the curvature feed-forward φ_ff come from guidance.
  The loop is proportional (see :mod:`sna.autopilot.design`); ``b`` is the engagement bias that
  makes the take-over bumpless and then decays with ``course_bias_decay_s`` (a proportional
  loop cannot hold a bias forever: in a crosswind it would become a steady cross-track error);
- bank → aileron: ``δa = PI(φc − φ) − kd p``;
- altitude → pitch: ``θc = PI(hc − h)``, limited to [``pitch_min_rad``, ``pitch_max_rad``];
- pitch → elevator: ``δe = −[PI(θc − θ) − kd q]`` (positive elevator pitches nose down);
- airspeed → throttle: ``δt = PI(Vc − V)`` in [0, 1];
- yaw damper: ``δr = δr_trim + k_r · washout(r)``.

Every PID has clamping anti-windup, output saturation and an output rate limit, and
:meth:`Autopilot.engage` is bumpless: each integrator is set so that the first outputs equal the
trim (the commands the aircraft flies with when the autopilot takes over).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sna.autopilot.gains import AutopilotGains, LoopGains
from sna.autopilot.pid import DerivativeMethod, Pid, PidGains, PidLimits
from sna.dynamics.interface import AircraftState, SurfaceCommand
from sna.errors import InputError
from sna.guidance.path_follower import wrap_angle

__all__ = ["Autopilot", "AutopilotLimits"]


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


class Autopilot:
    """The cascade with explicit float state. ``step`` is called at the control rate."""

    __slots__ = (
        "_airspeed",
        "_altitude",
        "_bias_keep",
        "_course_bias",
        "_course_kp",
        "_k_r",
        "_pitch",
        "_roll",
        "_rudder_trim",
        "_washout_a",
        "_washout_x",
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
        self._course_kp = gains.course.kp
        self._course_bias = 0.0
        self._bias_keep = math.exp(-dt_s / lim.course_bias_decay_s)
        self._roll = _pid(gains.roll, dt_s, -1.0, 1.0, lim.surface_rate_per_s)
        self._altitude = _pid(gains.altitude, dt_s, lim.pitch_min_rad, lim.pitch_max_rad, math.inf)
        # the pitch PID's output is minus the elevator
        self._pitch = _pid(gains.pitch, dt_s, -1.0, 1.0, lim.surface_rate_per_s)
        self._airspeed = _pid(gains.airspeed, dt_s, 0.0, 1.0, lim.throttle_rate_per_s)
        tau = gains.yaw_damper.washout_s
        self._washout_a = dt_s / (tau + dt_s)  # backward-Euler low-pass inside the washout
        self._k_r = gains.yaw_damper.k_r
        self._washout_x = 0.0
        self._rudder_trim = 0.0
        self.bank_cmd_rad = 0.0
        self.pitch_cmd_rad = 0.0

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
        self._course_bias = a.roll_rad - bank_ff_rad - self._course_kp * course_error
        self._roll.engage(self.bank_cmd_rad - a.roll_rad, trim.aileron_norm)
        self.pitch_cmd_rad = a.pitch_rad
        self._altitude.engage(alt_cmd_msl_m - a.alt_msl_m, a.pitch_rad)
        self._pitch.engage(self.pitch_cmd_rad - a.pitch_rad, -trim.elevator_norm)
        self._airspeed.engage(airspeed_cmd_mps - a.airspeed_mps, trim.throttle_norm)
        self._rudder_trim = trim.rudder_norm
        self._washout_x = a.r_radps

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
        a = aircraft
        bank_limit = self.limits.bank_limit_rad
        self._course_bias *= self._bias_keep
        course_error = wrap_angle(course_cmd_rad - a.course_rad)
        bank = bank_ff_rad + self._course_kp * course_error + self._course_bias
        bank = -bank_limit if bank < -bank_limit else (bank_limit if bank > bank_limit else bank)
        self.bank_cmd_rad = bank
        aileron = self._roll.step(bank - a.roll_rad, -a.p_radps)

        pitch_cmd = self._altitude.step(alt_cmd_msl_m - a.alt_msl_m)
        self.pitch_cmd_rad = pitch_cmd
        elevator = -self._pitch.step(pitch_cmd - a.pitch_rad, -a.q_radps)

        throttle = self._airspeed.step(airspeed_cmd_mps - a.airspeed_mps)

        r = a.r_radps
        self._washout_x += self._washout_a * (r - self._washout_x)
        rudder = self._rudder_trim + self._k_r * (r - self._washout_x)
        rudder = -1.0 if rudder < -1.0 else (1.0 if rudder > 1.0 else rudder)
        return SurfaceCommand(aileron, elevator, rudder, throttle)
