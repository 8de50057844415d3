"""Total energy control (TECS, Lambregts 1983): throttle and pitch command from height and speed.

The separate altitude → pitch and airspeed → throttle loops of a classic cascade fight each
other when the motor cannot supply what a climb asks for: the altitude loop keeps pulling the
nose up while the airspeed bleeds off, and a 20 m step at 15.3 m/s drove α past the stall
(issue 12). TECS controls the two energy rates instead, each with the control that changes it:

- the total specific energy rate, over airspeed, ``Ė/(m g V) = γ + V̇/g`` (rad), with throttle;
- the energy balance rate ``γ − V̇/g`` (trading height for speed) with the pitch command.

Commands: ``ḣc = clip(k_h (hc − h), −sink_max, climb_max)``, rate-limited by a vertical
acceleration limit (so a step in the height command becomes a pull-up of bounded load factor),
``γc = ḣc / V``; ``V̇c = clip(k_V (Vc − V), ±accel_max)``. Errors (rad):

    e_T = (γc − γ) + (V̇c − V̇)/g            throttle = PI(e_T)
    e_B = w (γc − γ) − (2 − w)(V̇c − V̇)/g   θc = PI(e_B)

with ``γ = ḣ / V`` (measured climb rate over airspeed) and ``V̇`` the inertial acceleration
along the nose, low-passed with τ = ``vdot_filter_s`` (in calm air and steady wind: the filtered
derivative ``s/(τs + 1) V`` the design uses; an accelerometer's measurement on a real aircraft).
Feed-forward from the flight-path command: ``energy_ff · γc`` on the throttle (the throttle a
climb at γc needs, from the model's trims) and ``w · balance_ff · γc`` on the pitch (θ = γ + α;
none under airspeed priority). The speed weight ``w`` is 1 (height and speed equally) while the
throttle has authority; whenever the throttle sits at a stop (full in a climb
the motor cannot sustain, idle in a descent) it moves to 0 at ``speed_weight_rate_per_s``:
then the pitch command holds the airspeed only, and height waits for the energy. That is the
airspeed priority near the stall (and against overspeed in a descent) that the issue asks for.
In steady level flight at the commanded height and speed both errors vanish and ``w`` is 1,
which is the linear system :mod:`sna.autopilot.design` designed the gains for. The integrators
are Tustin like :class:`sna.autopilot.pid.Pid`, with clamping anti-windup and bumpless engagement.

Explicit α limit on top: the pitch command never exceeds ``θ + α_max − α`` (α measured; a vane
or the α estimate of an air-data system on the real aircraft), so that neither the height loop
nor the speed loop can pull the wing past ``alpha_max_rad`` (3° below the lift peak).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sna.autopilot.gains import AutopilotGains
from sna.dynamics.interface import AircraftState
from sna.errors import InputError

__all__ = ["G_MPS2", "Tecs", "TecsLimits"]

_sin = math.sin
_cos = math.cos

G_MPS2 = 9.80665


@dataclass(frozen=True, slots=True)
class TecsLimits:
    """The TECS's command limits (SI)."""

    climb_max_mps: float = 3.0
    """Largest climb-rate command; the P 200 at MTOW sustains about 4 m/s at 14-18 m/s."""
    sink_max_mps: float = 3.0
    vertical_accel_mps2: float = 1.0
    """Rate limit of the climb-rate command: a pull-up of at most about 0.1 g."""
    accel_max_mps2: float = 1.0
    """Largest acceleration command of the speed loop."""
    speed_weight_rate_per_s: float = 1.0
    """How fast the speed weight moves between 1 (balanced) and 0 (airspeed priority)."""
    alpha_max_rad: float = math.radians(9.0)
    """Largest angle of attack the pitch command may ask for: 3° below the P 200's lift peak
    at 12° (the pitch command is capped at θ + α_max − α, α measured)."""

    def __post_init__(self) -> None:
        for name in (
            "climb_max_mps",
            "sink_max_mps",
            "vertical_accel_mps2",
            "accel_max_mps2",
            "speed_weight_rate_per_s",
            "alpha_max_rad",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f"{name} must be > 0, got {value}")


class Tecs:
    """The TECS with explicit float state, stepped at the control rate ``dt_s``."""

    __slots__ = (
        "_k",
        "_x",
        "alpha_max_rad",
        "pitch_max_rad",
        "pitch_min_rad",
        "throttle_rate_step",
    )

    def __init__(
        self,
        gains: AutopilotGains,
        dt_s: float,
        limits: TecsLimits,
        pitch_min_rad: float,
        pitch_max_rad: float,
        throttle_rate_per_s: float,
    ) -> None:
        tau = gains.vdot_filter_s
        self._k = (
            gains.altitude.kp,
            gains.airspeed.kp,
            gains.energy.kp,
            0.5 * gains.energy.ki * dt_s,  # as in Pid: bit-identical to its step
            gains.balance.kp,
            0.5 * gains.balance.ki * dt_s,
            dt_s / (tau + dt_s),  # backward-Euler low-pass of the acceleration
            1.0 / dt_s,
            limits.climb_max_mps,
            limits.sink_max_mps,
            limits.vertical_accel_mps2 * dt_s,
            limits.accel_max_mps2,
            limits.speed_weight_rate_per_s * dt_s,
            gains.energy_ff,
            gains.balance_ff,
        )
        self.pitch_min_rad = pitch_min_rad
        self.alpha_max_rad = limits.alpha_max_rad
        self.pitch_max_rad = pitch_max_rad
        self.throttle_rate_step = throttle_rate_per_s * dt_s
        # energy integral, previous e_T, throttle; balance integral, previous e_B; airspeed
        # rate; climb-rate command; speed weight; previous ground velocity (ENU)
        self._x = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]

    def engage(
        self, velocity_enu_mps: tuple[float, float, float], pitch_rad: float, throttle: float
    ) -> None:
        """Take over with zero errors in steady flight: the outputs equal ``pitch_rad`` and
        ``throttle``; the climb-rate command starts at the measured climb rate."""
        throttle = min(max(float(throttle), 0.0), 1.0)  # limited to the output ranges
        pitch_rad = min(max(float(pitch_rad), self.pitch_min_rad), self.pitch_max_rad)
        v_e, v_n, v_u = velocity_enu_mps
        self._x = [throttle, 0.0, throttle, pitch_rad, 0.0, 0.0, v_u, 1.0, v_e, v_n, v_u]

    def step(
        self, a: AircraftState, alt_cmd_msl_m: float, airspeed_cmd_mps: float
    ) -> tuple[float, float]:
        """One control period: (pitch command rad, throttle in [0, 1])."""
        # fields of AircraftState by index: 4-6 velocity east/north/up, 8 pitch, 9 heading,
        # 13 airspeed, 16 alt_msl
        v_east_mps, v_north_mps, climb_mps = a[4], a[5], a[6]
        pitch_rad, heading_rad, airspeed_mps, alt_msl_m = a[8], a[9], a[13], a[16]
        (k_h, k_v, t_kp, t_ki, b_kp, b_ki, lp_a, inv_dt, climb, sink, dh_step, acc, w_step) = (
            self._k[:13]
        )
        t_ff, b_ff = self._k[13:]
        t_i, t_e, t_o, b_i, b_e, vdot, hdot_c, weight, v_e, v_n, v_u = self._x
        v = airspeed_mps if airspeed_mps > 1.0 else 1.0
        # climb-rate command: limited, then rate-limited (vertical acceleration)
        target = k_h * (alt_cmd_msl_m - alt_msl_m)
        target = -sink if target < -sink else (climb if target > climb else target)
        if target > hdot_c + dh_step:
            target = hdot_c + dh_step
        elif target < hdot_c - dh_step:
            target = hdot_c - dh_step
        hdot_c = target
        vdot_c = k_v * (airspeed_cmd_mps - airspeed_mps)
        vdot_c = -acc if vdot_c < -acc else (acc if vdot_c > acc else vdot_c)
        # airspeed rate: inertial acceleration along the nose, low-passed (in steady wind the
        # airspeed's rate; blind to gusts, which change no energy)
        cp = _cos(pitch_rad)
        along = (
            (v_east_mps - v_e) * _sin(heading_rad) * cp
            + (v_north_mps - v_n) * _cos(heading_rad) * cp
            + (climb_mps - v_u) * _sin(pitch_rad)
        ) * inv_dt
        vdot += lp_a * (along - vdot)
        e_gamma = (hdot_c - climb_mps) / v
        e_speed = (vdot_c - vdot) / G_MPS2
        # throttle: PI on the total energy rate error, clamping anti-windup
        e_t = e_gamma + e_speed
        integral = t_i + t_ki * (e_t + t_e)
        gamma_c = hdot_c / v
        unlimited = t_kp * e_t + integral + t_ff * gamma_c
        out = 0.0 if unlimited < 0.0 else (1.0 if unlimited > 1.0 else unlimited)
        step = self.throttle_rate_step
        if out > t_o + step:
            out = t_o + step
        elif out < t_o - step:
            out = t_o - step
        if out != unlimited and (
            (unlimited > out and integral > t_i) or (unlimited < out and integral < t_i)
        ):
            integral = t_i
        t_i, t_e, t_o = integral, e_t, out
        # speed weight: airspeed priority while the throttle is at a stop
        if out <= 0.0 or out >= 1.0:
            weight -= w_step
            if weight < 0.0:
                weight = 0.0
        else:
            weight += w_step
            if weight > 1.0:
                weight = 1.0
        # pitch command: PI on the energy balance rate error, clamping anti-windup
        e_b = weight * e_gamma - (2.0 - weight) * e_speed
        integral = b_i + b_ki * (e_b + b_e)
        unlimited = b_kp * e_b + integral + weight * b_ff * gamma_c
        lo, hi = self.pitch_min_rad, self.pitch_max_rad
        # alpha limit: no pitch command that would put alpha above alpha_max (theta - alpha
        # is the flight path, which the pitch command does not change at once)
        ceiling = pitch_rad + self.alpha_max_rad - a[14]
        if ceiling < hi:
            hi = ceiling if ceiling > lo else lo
        pitch = lo if unlimited < lo else (hi if unlimited > hi else unlimited)
        if pitch != unlimited and (
            (unlimited > pitch and integral > b_i) or (unlimited < pitch and integral < b_i)
        ):
            integral = b_i
        self._x = [t_i, t_e, t_o, integral, e_b, vdot, hdot_c, weight]
        self._x += (v_east_mps, v_north_mps, climb_mps)
        return pitch, out

    @property
    def speed_weight(self) -> float:
        """The current speed weight: 1 balanced, 0 airspeed priority."""
        return self._x[7]

    @property
    def climb_cmd_mps(self) -> float:
        """The current (limited) climb-rate command, m/s."""
        return self._x[6]
