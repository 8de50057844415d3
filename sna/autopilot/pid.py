"""A discrete PID controller stepped with plain floats (issue 3, section 3).

The continuous law is ``C(s) = kp + ki / s + kd s / (tf_s s + 1)`` on the error ``e``. It is
discretized at the control period ``dt_s`` with Tustin (``s = 2/T (z-1)/(z+1)``) for the
integrator and, by default, the filtered derivative, so that in the unsaturated regime the
output equals ``control.sample_system(C, dt_s, 'tustin')`` driven by the same error sequence::

    I[k] = I[k-1] + ki T/2 (e[k] + e[k-1])
    D[k] = a D[k-1] + c (e[k] - e[k-1])
        Tustin:   a = (2 tf - T)/(2 tf + T), c = 2 kd/(2 tf + T)
        backward: a = tf/(tf + T),           c = kd/(tf + T)
    u[k] = kp e[k] + I[k] + D[k]

Around it: output saturation, an output rate limit, integrator anti-windup (conditional
integration "clamping", or back-calculation with tracking time ``tracking_time_s``) and bumpless
engagement (:meth:`Pid.engage` sets the integrator so that the output equals a given value).

A python-control object costs about 10 µs per step; this class costs well under a microsecond
(plain float arithmetic in ``__slots__``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from sna.errors import InputError

__all__ = ["AntiWindup", "DerivativeMethod", "Pid", "PidGains", "PidLimits"]


class DerivativeMethod(StrEnum):
    """Discretization of the filtered derivative ``kd s / (tf_s s + 1)``."""

    TUSTIN = "tustin"
    """Bilinear: matches ``sample_system(..., 'tustin')``; needs ``tf_s > 0`` when ``kd != 0``."""
    BACKWARD = "backward"
    """Backward difference ``s = (z - 1)/(T z)``: works with ``tf_s = 0`` (no filter)."""


class AntiWindup(StrEnum):
    """How the integrator is kept from winding up while the output is limited."""

    CLAMPING = "clamping"
    """Conditional integration: skip the integrator update when the output is limited and the
    error pushes further into the limit."""
    BACK_CALCULATION = "back_calculation"
    """Feed ``(u_limited - u_unlimited) · T / tracking_time_s`` back into the integrator."""
    NONE = "none"
    """No protection (for tests and comparisons)."""


@dataclass(frozen=True, slots=True)
class PidGains:
    """Gains of ``C(s) = kp + ki/s + kd s/(tf_s s + 1)``; units are output units per error unit
    (``ki`` per second, ``kd`` times seconds). ``tf_s`` is the derivative filter time constant."""

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    tf_s: float = 0.0
    derivative: DerivativeMethod = DerivativeMethod.TUSTIN

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd", "tf_s"):
            if not math.isfinite(getattr(self, name)):
                raise InputError(f"PID gain {name} must be finite, got {getattr(self, name)}")
        if self.tf_s < 0.0:
            raise InputError(f"PID tf_s must be >= 0, got {self.tf_s}")
        if (
            self.kd != 0.0
            and self.tf_s == 0.0
            and DerivativeMethod(self.derivative) is DerivativeMethod.TUSTIN
        ):
            raise InputError("PID with kd != 0 and Tustin derivative needs tf_s > 0")


@dataclass(frozen=True, slots=True)
class PidLimits:
    """Output limits (output units), output rate limit (output units per second) and the
    anti-windup scheme. Defaults: unlimited."""

    output_min: float = -math.inf
    output_max: float = math.inf
    rate_max_per_s: float = math.inf
    anti_windup: AntiWindup = AntiWindup.CLAMPING
    tracking_time_s: float = 1.0
    """Back-calculation tracking time constant (a common choice: sqrt(Ti Td) or Ti/2)."""

    def __post_init__(self) -> None:
        if not self.output_min < self.output_max:
            raise InputError(
                f"PID output_min must be < output_max, got {self.output_min}, {self.output_max}"
            )
        if not self.rate_max_per_s > 0.0:
            raise InputError(f"PID rate_max_per_s must be > 0, got {self.rate_max_per_s}")
        if not (self.tracking_time_s > 0.0 and math.isfinite(self.tracking_time_s)):
            raise InputError(f"PID tracking_time_s must be > 0, got {self.tracking_time_s}")


class Pid:
    """One discrete PID loop with explicit float state (see the module docstring).

    ``step(error)`` advances one control period ``dt_s`` and returns the limited output.
    Optionally ``error_rate`` (error units per second, e.g. a measured body rate with the
    sign flipped) replaces the filtered difference in the derivative term: ``kd · error_rate``.
    """

    __slots__ = (
        "_a",
        "_aw",
        "_c",
        "_has_rate_limit",
        "_kd",
        "_ki_half_t",
        "_kp",
        "_out_max",
        "_out_min",
        "_rate_step",
        "_track",
        "derivative",
        "dt_s",
        "gains",
        "integral",
        "limits",
        "output",
        "prev_error",
    )

    def __init__(self, gains: PidGains, dt_s: float, limits: PidLimits | None = None) -> None:
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            raise InputError(f"PID dt_s must be > 0, got {dt_s}")
        limits = PidLimits() if limits is None else limits
        self.gains = gains
        self.limits = limits
        self.dt_s = float(dt_s)
        t = self.dt_s
        tf = gains.tf_s
        if DerivativeMethod(gains.derivative) is DerivativeMethod.TUSTIN:
            self._a = (2.0 * tf - t) / (2.0 * tf + t) if gains.kd != 0.0 else 0.0
            self._c = 2.0 * gains.kd / (2.0 * tf + t) if gains.kd != 0.0 else 0.0
        else:
            self._a = tf / (tf + t)
            self._c = gains.kd / (tf + t)
        self._kp = gains.kp
        self._kd = gains.kd
        self._ki_half_t = 0.5 * gains.ki * t
        self._out_min = limits.output_min
        self._out_max = limits.output_max
        self._rate_step = limits.rate_max_per_s * t
        self._has_rate_limit = math.isfinite(self._rate_step)
        self._aw = AntiWindup(limits.anti_windup)
        self._track = t / limits.tracking_time_s
        self.reset()

    def reset(self) -> None:
        """Zero state: integrator, derivative filter, previous error and output."""
        self.integral = 0.0
        self.derivative = 0.0
        self.prev_error = 0.0
        self.output = 0.0

    def engage(self, error: float, output: float) -> float:
        """Bumpless engagement: set the state so that the output for ``error`` now is ``output``
        (limited to the output range), and return that output. The integrator absorbs the
        difference; the derivative filter starts at rest (``prev_error = error``)."""
        output = min(max(float(output), self._out_min), self._out_max)
        self.prev_error = float(error)
        self.derivative = 0.0
        self.integral = output - self._kp * error
        self.output = output
        return output

    def step(self, error: float, error_rate: float | None = None) -> float:
        """Advance one period with the error ``error`` (output limited in range and rate)."""
        integral = self.integral + self._ki_half_t * (error + self.prev_error)
        if error_rate is None:
            derivative = self._a * self.derivative + self._c * (error - self.prev_error)
        else:
            derivative = self._kd * error_rate
        unlimited = self._kp * error + integral + derivative
        out = unlimited
        if out > self._out_max:
            out = self._out_max
        elif out < self._out_min:
            out = self._out_min
        if self._has_rate_limit:
            previous = self.output
            if out > previous + self._rate_step:
                out = previous + self._rate_step
            elif out < previous - self._rate_step:
                out = previous - self._rate_step
        if out != unlimited:
            aw = self._aw
            if aw is AntiWindup.CLAMPING:
                # Integrate only if that moves the output back toward the admissible value.
                if (unlimited > out and integral > self.integral) or (
                    unlimited < out and integral < self.integral
                ):
                    integral = self.integral
            elif aw is AntiWindup.BACK_CALCULATION:
                integral += self._track * (out - unlimited)
        self.integral = integral
        self.derivative = derivative
        self.prev_error = error
        self.output = out
        return out
