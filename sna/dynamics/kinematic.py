"""The kinematic twin: a point mass in coordinated turns (issue 3, section 5).

For the paper's geometric figures and fast campaigns. The aircraft flies at true airspeed ``V``
through an air mass that moves with a constant wind (ENU vector). Its states are position,
heading, bank, airspeed and climb rate; bank, airspeed and climb rate follow their commands as
first-order lags with rate and magnitude limits, and the heading follows the coordinated-turn
relation::

    d(heading)/dt = g tan(bank) / V          (heading clockwise from north, bank > 0 = right)
    d(pos_enu)/dt = V cos(gamma) (sin heading, cos heading, 0) + (0, 0, climb) + wind_enu

with ``sin(gamma) = climb / V``. Control surfaces are zero. Battery: a constant electrical power
draw (``KinematicParams.power_w``) against a usable capacity.

Attitude (issue 14, item 3): the twin flies the attitude the real aircraft would, so that a
body-fixed sensor sees the same world on both backends. Its heading state is the azimuth of the
air velocity ``chi_a``, its bank the bank of the lift vector ``mu`` about the velocity; the body
axes are the wind axes turned by the sideslip ``beta`` (see ``KinematicParams.sideslip_lever_m``)
and the trim angle of attack ``alpha``, with ``alpha`` from a linear lift curve at the load
factor of the steady flight::

    alpha = alpha_0 + 2 n m g / (rho(h) V^2 S CL_alpha),   n = cos(gamma) / cos(mu)

(ISA density ``rho(h)``; ``alpha_0`` and ``S CL_alpha`` fitted to the P 200's JSBSim trims, see
:class:`KinematicParams`). The Euler angles reported are then (``R = Rz(chi_a) Ry(gamma)
Rx(mu) Ry(alpha)``, sideslip left out here)::

    sin(theta) = sin(gamma) cos(alpha) + cos(gamma) sin(alpha) cos(mu)
    psi = chi_a + atan2(sin(alpha) sin(mu), cos(gamma) cos(alpha) - sin(gamma) sin(alpha) cos(mu))
    phi = atan2(cos(gamma) sin(mu), cos(gamma) cos(mu) cos(alpha) - sin(gamma) sin(alpha))

so level at cruise the nose is ``alpha`` up, in a climb ``gamma + alpha`` up, and in a turn the
nose leads the velocity by about ``alpha sin(mu)`` toward the inside of the turn.

It has the shape of the :class:`~sna.dynamics.interface.Dynamics` protocol (``dt_s``,
``state()``, ``step(command)``) but its command is the guidance-level :class:`KinematicCommand`
(bank, airspeed, altitude or climb rate) instead of control-surface positions. ``step`` uses
plain floats only.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

from sna.dynamics.battery import DEFAULT_USABLE_CAPACITY_WH, BatteryPack
from sna.dynamics.interface import AircraftState
from sna.errors import InputError, SimulationDiverged

__all__ = [
    "KinematicAircraft",
    "KinematicCommand",
    "KinematicParams",
    "isa_density_kgpm3",
    "trim_alpha_rad",
]

GRAVITY_MPS2 = 9.80665
_PI = math.pi
_TWO_PI = 2.0 * math.pi
_asin = math.asin
_cos = math.cos
_sin = math.sin
_sqrt = math.sqrt
_tan = math.tan
_atan2 = math.atan2
_new_tuple = tuple.__new__


class KinematicCommand(NamedTuple):
    """What the kinematic twin follows (a guidance-level command).

    ``alt_cmd_msl_m`` finite: hold that altitude (climb rate from the altitude error through
    ``KinematicParams.altitude_gain_1ps``, within the climb limits). NaN: follow
    ``climb_rate_mps`` (m/s, > 0 up) instead.
    """

    bank_rad: float
    airspeed_mps: float
    alt_cmd_msl_m: float = math.nan
    climb_rate_mps: float = 0.0


@dataclass(frozen=True, slots=True)
class KinematicParams:
    """Response limits and time constants of the twin (SI units).

    The defaults are physically sensible for a 2 m span, 5 kg electric UAV such as the P 200
    (see ../shared/NOTES.md validation targets); the lead derives the final numbers from the
    JSBSim model. Bank: roll time constant <= 1 s and 60° of bank in about 1.3 s. Airspeed: a
    few seconds with ~2 m/s² of excess thrust. Climb: ~3 m/s with 150–200 W at 20 m/s.
    """

    dt_s: float = 1.0 / 120.0
    """Integration step (the scenario's ``sim.fdm_rate_hz`` sets it)."""
    bank_tau_s: float = 0.35
    """Time constant of the bank response to its command."""
    bank_rate_max_radps: float = math.radians(75.0)
    """Largest roll rate."""
    bank_max_rad: float = math.radians(45.0)
    """Hard bank limit of the airframe (the guidance limit is lower, 35° by default)."""
    airspeed_tau_s: float = 2.5
    """Time constant of the airspeed response."""
    airspeed_accel_max_mps2: float = 2.0
    """Largest |dV/dt|."""
    airspeed_min_mps: float = 13.0
    """Lowest commandable airspeed (stall is 10–12.5 m/s)."""
    airspeed_max_mps: float = 28.0
    """Highest commandable airspeed."""
    climb_tau_s: float = 1.0
    """Time constant of the climb-rate response."""
    climb_max_mps: float = 3.0
    """Largest climb rate."""
    sink_max_mps: float = 4.0
    """Largest sink rate (positive number)."""
    altitude_gain_1ps: float = 0.25
    """Climb rate per metre of altitude error in altitude hold; with ``climb_tau_s`` = 1 s this
    gives a critically damped altitude response (gain · tau = 1/4)."""
    power_w: float = 150.0
    """Electrical power drawn from the battery (constant; P 200 in cruise: 120–200 W)."""
    max_power_w: float = 400.0
    """Power at full throttle (only for the ``throttle_norm`` estimate)."""
    battery_capacity_wh: float = DEFAULT_USABLE_CAPACITY_WH
    """Usable battery charge at the nominal voltage, Wh (a 4S 10 Ah pack: 118.4 Wh, the JSBSim
    adapter's; the energy it delivers depends on the power, see :mod:`sna.dynamics.battery`)."""
    mass_kg: float = 5.0
    """Aircraft mass (the P 200 with 1 kg of payload; it sets the trim angle of attack)."""
    alpha_zero_lift_rad: float = math.radians(-3.70)
    """Angle of attack of zero lift of the linear lift curve (module docstring). Fitted by least
    squares to 216 JSBSim trims of the P 200 (15-26 m/s, 0-2000 m, level, climbs of -3 to +4
    deg, turns up to 40 deg, 4-5 kg): residuals <= 0.1 deg except near the stall (0.45 deg at
    15 m/s, 40 deg of bank, 2000 m); tests/dynamics/test_kinematic.py checks it against
    fresh trims."""
    lift_slope_area_m2: float = 2.431
    """Wing area times lift-curve slope, ``S CL_alpha`` (m^2 per radian; same fit)."""
    sideslip_lever_m: float = 1.13
    """Sideslip in a steady turn, ``beta = l_beta psi' / V`` (> 0, velocity right of the nose,
    in a right turn): the P 200 flown by its autopilot in the loop (no turn coordinator) lets
    the fin align with the local flow, about ``l_beta`` = 1.04-1.22 m at 16-24 m/s and 12-23
    deg of bank (measured in run_scenario with JSBSim). 0 for a coordinated twin."""

    def __post_init__(self) -> None:
        positive = (
            "dt_s",
            "bank_tau_s",
            "bank_rate_max_radps",
            "bank_max_rad",
            "airspeed_tau_s",
            "airspeed_accel_max_mps2",
            "airspeed_min_mps",
            "climb_tau_s",
            "climb_max_mps",
            "sink_max_mps",
            "altitude_gain_1ps",
            "max_power_w",
            "battery_capacity_wh",
            "mass_kg",
            "lift_slope_area_m2",
        )
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f"kinematic parameter {name} must be > 0, got {value}")
        if not self.bank_max_rad < math.radians(80.0):
            raise InputError("kinematic parameter bank_max_rad must be < 80 deg")
        if not self.airspeed_min_mps < self.airspeed_max_mps:
            raise InputError("kinematic parameter airspeed_min_mps must be < airspeed_max_mps")
        if not (math.isfinite(self.power_w) and self.power_w >= 0.0):
            raise InputError(f"kinematic parameter power_w must be >= 0, got {self.power_w}")
        if not abs(self.alpha_zero_lift_rad) < math.radians(20.0):
            raise InputError("kinematic parameter alpha_zero_lift_rad must be within +-20 deg")
        if not (math.isfinite(self.sideslip_lever_m) and 0.0 <= self.sideslip_lever_m < 10.0):
            raise InputError("kinematic parameter sideslip_lever_m must be in [0, 10) m")


_RHO0_KGPM3 = 1.225
_ISA_LAPSE_1PM = 2.25577e-5
_ISA_EXPONENT = 4.25588


def isa_density_kgpm3(alt_msl_m: float) -> float:
    """ISA air density (troposphere), kg/m^3: ``1.225 (1 - 2.25577e-5 h)^4.25588``."""
    return _RHO0_KGPM3 * max(1.0 - _ISA_LAPSE_1PM * alt_msl_m, 0.1) ** _ISA_EXPONENT


def trim_alpha_rad(
    params: KinematicParams, airspeed_mps: float, load_factor: float, alt_msl_m: float
) -> float:
    """Trim angle of attack (rad) of the linear lift curve at true airspeed, load factor and
    altitude: ``alpha_0 + 2 n m g / (rho V^2 S CL_alpha)`` (module docstring)."""
    rho = isa_density_kgpm3(alt_msl_m)
    k = 2.0 * params.mass_kg * GRAVITY_MPS2 / params.lift_slope_area_m2
    return params.alpha_zero_lift_rad + k * load_factor / (rho * airspeed_mps * airspeed_mps)


def _attitude(
    consts: tuple[float, float, float], v: float, sin_g: float, bank: float, alt_msl_m: float
) -> tuple[float, float, float, float, float]:
    """(roll, pitch, heading offset from the air-velocity azimuth, alpha, beta) of the body
    axes for airspeed ``v``, flight-path sine ``sin_g``, lift bank ``bank`` (module docstring);
    ``consts``: 2 m g / (S CL_alpha), alpha_0, the sideslip lever times g."""
    k_alpha, alpha0, k_beta = consts
    cos_g = _sqrt(1.0 - sin_g * sin_g)
    sm = _sin(bank)
    cm = _cos(bank)
    base = 1.0 - _ISA_LAPSE_1PM * alt_msl_m
    rho = _RHO0_KGPM3 * (base if base > 0.1 else 0.1) ** _ISA_EXPONENT
    v2 = v * v
    alpha = alpha0 + k_alpha * cos_g / (cm * rho * v2)
    beta = k_beta * sm / (cm * v2)
    sa = _sin(alpha)
    ca = _cos(alpha)
    sb = _sin(beta)
    cb = _cos(beta)
    x = cb * ca
    y = sm * sa - cm * sb * ca
    z = -(cm * sa + sm * sb * ca)
    sin_th = sin_g * x - cos_g * z
    sin_th = -1.0 if sin_th < -1.0 else (1.0 if sin_th > 1.0 else sin_th)
    return (
        _atan2(cos_g * sm * cb - sin_g * sb, cos_g * (cm * ca - sm * sb * sa) - sin_g * cb * sa),
        _asin(sin_th),
        _atan2(y, cos_g * x + sin_g * z),
        alpha,
        beta,
    )


def _battery_soc(params: KinematicParams, initial_soc: float) -> Callable[[float], float]:
    """The reported state of charge against the energy drawn at the twin's constant power:
    the same pack as the JSBSim adapter's (:class:`sna.dynamics.battery.BatteryPack`, its
    voltage falling with the charge and under load), sized to ``battery_capacity_wh``."""
    pack = BatteryPack.with_usable_wh(params.battery_capacity_wh, initial_soc)
    if params.power_w > 0.0:
        return pack.soc_at_constant_power(params.power_w)
    soc0 = pack.soc(0.0)
    return lambda energy_wh: soc0


def _lag_factor(dt_s: float, tau_s: float) -> float:
    """Exact first-order lag step: x += (cmd - x) · (1 - exp(-dt/tau))."""
    return 1.0 - math.exp(-dt_s / tau_s)


class KinematicAircraft:
    """The kinematic twin's mutable state and its integrator (see the module docstring).

    Positions in ENU metres about the scenario origin (``up_m = alt_msl_m - origin_alt_msl_m``),
    wind as the ENU velocity of the air mass (m/s, the direction it blows TO).
    """

    __slots__ = (
        "_consts",
        "_soc_of",
        "_state",
        "_x",
        "origin_alt_msl_m",
        "params",
        "wind_enu_mps",
    )

    def __init__(
        self,
        params: KinematicParams,
        *,
        east_m: float,
        north_m: float,
        alt_msl_m: float,
        heading_rad: float,
        airspeed_mps: float,
        origin_alt_msl_m: float = 0.0,
        wind_enu_mps: tuple[float, float, float] = (0.0, 0.0, 0.0),
        battery_soc: float = 1.0,
        bank_rad: float = 0.0,
        t_s: float = 0.0,
    ) -> None:
        values = (east_m, north_m, alt_msl_m, heading_rad, airspeed_mps, origin_alt_msl_m, t_s)
        if not all(math.isfinite(v) for v in (*values, *wind_enu_mps, bank_rad)):
            raise InputError("kinematic initial state and wind must be finite")
        if not params.airspeed_min_mps <= airspeed_mps <= params.airspeed_max_mps:
            raise InputError(
                f"initial airspeed {airspeed_mps} m/s outside "
                f"[{params.airspeed_min_mps}, {params.airspeed_max_mps}]"
            )
        if not 0.0 < battery_soc <= 1.0:
            raise InputError(f"battery_soc must be in (0, 1], got {battery_soc}")
        self.params = params
        self.origin_alt_msl_m = float(origin_alt_msl_m)
        self.wind_enu_mps = tuple(float(w) for w in wind_enu_mps)
        heading = math.atan2(math.sin(heading_rad), math.cos(heading_rad))
        lim = params.bank_max_rad
        # The integrator's state, one list (read and written once per step):
        # t, east, north, up, bank, airspeed, climb rate, heading, sin and cos heading, energy.
        self._x = [
            float(t_s),
            float(east_m),
            float(north_m),
            float(alt_msl_m) - self.origin_alt_msl_m,
            min(max(float(bank_rad), -lim), lim),
            float(airspeed_mps),
            0.0,
            heading,
            math.sin(heading),
            math.cos(heading),
            0.0,
        ]
        # Constants of the step: dt, limits, per-step lag factors, energy per step, throttle,
        # power, attitude (the state of charge: ``_soc_of``).
        self._consts = (
            params.dt_s,
            params.bank_max_rad,
            params.bank_rate_max_radps * params.dt_s,
            params.airspeed_min_mps,
            params.airspeed_max_mps,
            params.airspeed_accel_max_mps2 * params.dt_s,
            params.altitude_gain_1ps,
            params.sink_max_mps,
            params.climb_max_mps,
            params.power_w * params.dt_s / 3600.0,
            _lag_factor(params.dt_s, params.bank_tau_s),
            _lag_factor(params.dt_s, params.airspeed_tau_s),
            _lag_factor(params.dt_s, params.climb_tau_s),
            min(1.0, params.power_w / params.max_power_w),
            params.power_w,
            (
                2.0 * params.mass_kg * GRAVITY_MPS2 / params.lift_slope_area_m2,
                params.alpha_zero_lift_rad,
                params.sideslip_lever_m * GRAVITY_MPS2,
            ),
        )
        self._soc_of = _battery_soc(params, float(battery_soc))
        self._state = self._make_state(0.0, 0.0)

    @property
    def dt_s(self) -> float:
        """The integration step."""
        return self.params.dt_s

    def state(self) -> AircraftState:
        """The current state (no stepping)."""
        return self._state

    def step(self, command: KinematicCommand) -> AircraftState:
        """Advance one step ``dt_s`` with ``command`` held; return the new state.

        Raises :class:`SimulationDiverged` on a non-finite command or state.
        """
        consts = self._consts
        dt, bank_lim, max_d_bank, v_lo, v_hi, max_dv, k_alt = consts[:7]
        sink_max, climb_max, energy_per_step, k_bank, k_speed, k_climb = consts[7:13]
        t, east0, north0, up0, bank0, v0, c0, psi0, sin0, cos0, energy = self._x
        bank_cmd, speed_cmd, alt_cmd, climb_cmd = command
        if not (-1e9 < bank_cmd < 1e9 and -1e9 < speed_cmd < 1e9):  # False for NaN too
            raise SimulationDiverged(f"kinematic twin: non-finite command {command}")

        # bank: first-order lag with rate and magnitude limits
        bank_cmd = (
            -bank_lim if bank_cmd < -bank_lim else (bank_lim if bank_cmd > bank_lim else bank_cmd)
        )
        d_bank = (bank_cmd - bank0) * k_bank
        d_bank = (
            -max_d_bank if d_bank < -max_d_bank else (max_d_bank if d_bank > max_d_bank else d_bank)
        )
        bank1 = bank0 + d_bank

        # airspeed
        speed_cmd = v_lo if speed_cmd < v_lo else (v_hi if speed_cmd > v_hi else speed_cmd)
        d_v = (speed_cmd - v0) * k_speed
        d_v = -max_dv if d_v < -max_dv else (max_dv if d_v > max_dv else d_v)
        v1 = v0 + d_v

        # climb rate (altitude hold if a target is given)
        origin_alt = self.origin_alt_msl_m
        if alt_cmd == alt_cmd:  # not NaN
            climb_cmd = k_alt * (alt_cmd - origin_alt - up0)
        elif not -1e9 < climb_cmd < 1e9:
            raise SimulationDiverged(f"kinematic twin: non-finite command {command}")
        climb_cmd = (
            -sink_max
            if climb_cmd < -sink_max
            else (climb_max if climb_cmd > climb_max else climb_cmd)
        )
        c1 = c0 + (climb_cmd - c0) * k_climb

        # heading: coordinated turn with the mean bank and airspeed of the step
        v_mid = 0.5 * (v0 + v1)
        psi_rate = GRAVITY_MPS2 * _tan(0.5 * (bank0 + bank1)) / v_mid
        d_psi = psi_rate * dt
        psi1 = psi0 + d_psi
        if psi1 > _PI:
            psi1 -= _TWO_PI
        elif psi1 <= -_PI:
            psi1 += _TWO_PI
        sin1 = _sin(psi1)
        cos1 = _cos(psi1)

        # position: exact arc for a constant turn rate over the step, plus climb and wind
        c_mid = 0.5 * (c0 + c1)
        vh2 = v_mid * v_mid - c_mid * c_mid
        vh = _sqrt(vh2) if vh2 > 0.0 else 0.0
        if d_psi > 1e-9 or d_psi < -1e-9:
            radius = vh / psi_rate
            de = radius * (cos0 - cos1)
            dn = radius * (sin1 - sin0)
        else:
            de = vh * dt * _sin(psi0 + 0.5 * d_psi)
            dn = vh * dt * _cos(psi0 + 0.5 * d_psi)
        we, wn, wu = self.wind_enu_mps
        east = east0 + de + we * dt
        north = north0 + dn + wn * dt
        up = up0 + (c_mid + wu) * dt
        if not (-1e12 < east < 1e12 and -1e12 < north < 1e12 and -1e12 < up < 1e12):
            raise SimulationDiverged(f"kinematic twin: non-finite state at t = {t:.3f} s")
        t += dt
        energy += energy_per_step
        self._x = [t, east, north, up, bank1, v1, c1, psi1, sin1, cos1, energy]

        # the state (one call; _make_state is the same for the initial state)
        state = self._stepped_state(c0, d_bank)
        self._state = state
        return state

    def _stepped_state(self, climb_before_mps: float, d_bank_rad: float) -> AircraftState:
        """The state just after a step, from the integrator's state ``_x`` (already advanced),
        the climb rate before the step (m/s) and the step's bank change (rad); the pitch rate
        comes from the change of climb rate over the step (the same as ``_make_state``)."""
        dt = self._consts[0]
        throttle, power_w, attitude = self._consts[13:]
        t, east, north, up, bank1, v1, c1, psi1, sin1, cos1, energy = self._x
        we, wn, wu = self.wind_enu_mps
        origin_alt = self.origin_alt_msl_m
        sin_g = c1 / v1  # flight-path angle gamma, sin(gamma) = climb / V
        sin_g = -1.0 if sin_g < -1.0 else (1.0 if sin_g > 1.0 else sin_g)
        cos_g = _sqrt(1.0 - sin_g * sin_g)
        vh1 = v1 * cos_g
        phi, theta, d_head, alpha, beta = _attitude(attitude, v1, sin_g, bank1, up + origin_alt)
        head = psi1 + d_head
        if head > _PI:
            head -= _TWO_PI
        elif head <= -_PI:
            head += _TWO_PI
        sin_th = _sin(theta)
        cos_th = _cos(theta)
        sin_phi = _sin(phi)
        cos_phi = _cos(phi)
        psi_dot = GRAVITY_MPS2 * _tan(bank1) / v1
        theta_dot = (c1 - climb_before_mps) / (dt * vh1)
        bank_rate = d_bank_rad / dt
        return _new_tuple(
            AircraftState,
            (
                t,
                east,
                north,
                up,
                vh1 * sin1 + we,
                vh1 * cos1 + wn,
                c1 + wu,
                phi,
                theta,
                head,
                bank_rate - psi_dot * sin_th,
                theta_dot * cos_phi + psi_dot * sin_phi * cos_th,
                -theta_dot * sin_phi + psi_dot * cos_phi * cos_th,
                v1,
                alpha,
                beta,
                up + origin_alt,
                0.0,
                0.0,
                0.0,
                throttle,
                self._soc_of(energy),
                power_w,
                energy,
            ),
        )

    def _make_state(self, bank_rate: float, climb_accel: float) -> AircraftState:
        t, east, north, up, bank, v, climb, heading, sin_h, cos_h, energy = self._x
        throttle, power_w, attitude = self._consts[13:]
        sin_g = climb / v  # flight-path angle gamma, sin(gamma) = climb / V
        sin_g = -1.0 if sin_g < -1.0 else min(sin_g, 1.0)
        vh = v * math.sqrt(1.0 - sin_g * sin_g)
        alt_msl = up + self.origin_alt_msl_m
        phi, theta, d_head, alpha, beta = _attitude(attitude, v, sin_g, bank, alt_msl)
        we, wn, wu = self.wind_enu_mps
        # Euler rates -> body rates (FRD): p = phi' - psi' sin(theta), q = theta' cos(phi) +
        # psi' sin(phi) cos(theta), r = -theta' sin(phi) + psi' cos(phi) cos(theta)
        sin_th, cos_th = math.sin(theta), math.cos(theta)
        sin_phi, cos_phi = math.sin(phi), math.cos(phi)
        psi_dot = GRAVITY_MPS2 * math.tan(bank) / v
        theta_dot = climb_accel / vh
        # tuple.__new__ skips the keyword handling of the NamedTuple constructor (1.3 µs -> 0.1).
        return _new_tuple(
            AircraftState,
            (
                t,
                east,
                north,
                up,
                vh * sin_h + we,
                vh * cos_h + wn,
                climb + wu,
                phi,
                theta,
                math.remainder(heading + d_head, 2.0 * math.pi),
                bank_rate - psi_dot * sin_th,
                theta_dot * cos_phi + psi_dot * sin_phi * cos_th,
                -theta_dot * sin_phi + psi_dot * cos_phi * cos_th,
                v,
                alpha,
                beta,
                alt_msl,
                0.0,
                0.0,
                0.0,
                throttle,
                self._soc_of(energy),
                power_w,
                energy,
            ),
        )
