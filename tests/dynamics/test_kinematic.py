"""The kinematic twin: coordinated turns, first-order responses, limits, wind, battery."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sna.dynamics.battery import BatteryPack
from sna.dynamics.interface import AircraftState
from sna.dynamics.kinematic import KinematicAircraft, KinematicCommand, KinematicParams
from sna.errors import InputError, SimulationDiverged

G = 9.80665
NO_ALPHA = {"alpha_zero_lift_rad": 0.0, "lift_slope_area_m2": 1e12, "sideslip_lever_m": 0.0}
"""A twin whose trim angle of attack is zero (body axes = wind axes): for the tests of its
responses, where the Euler roll is then the lift bank and the pitch the flight-path angle."""


def make(**kwargs: float) -> KinematicAircraft:
    params = kwargs.pop("params", KinematicParams())
    init = {"east_m": 0.0, "north_m": 0.0, "alt_msl_m": 100.0, "heading_rad": 0.0}
    init["airspeed_mps"] = 20.0
    init.update(kwargs)
    return KinematicAircraft(params, **init)


def fly(ac: KinematicAircraft, cmd: KinematicCommand, seconds: float) -> list[AircraftState]:
    return [ac.step(cmd) for _ in range(round(seconds / ac.dt_s))]


def test_coordinated_turn_radius_and_rate() -> None:
    ac = make(params=KinematicParams(**NO_ALPHA))
    bank = math.radians(30.0)
    states = fly(ac, KinematicCommand(bank, 20.0, alt_cmd_msl_m=100.0), 40.0)
    late = states[len(states) // 2 :]
    xy = np.array([(s.east_m, s.north_m) for s in late])
    # circle fit (algebraic): x² + y² = 2 a x + 2 b y + c
    a_mat = np.column_stack((2 * xy[:, 0], 2 * xy[:, 1], np.ones(len(xy))))
    sol, *_ = np.linalg.lstsq(a_mat, (xy**2).sum(axis=1), rcond=None)
    radius = math.sqrt(sol[2] + sol[0] ** 2 + sol[1] ** 2)
    assert radius == pytest.approx(20.0**2 / (G * math.tan(bank)), rel=1e-4)  # 70.6 m
    assert np.ptp(np.hypot(xy[:, 0] - sol[0], xy[:, 1] - sol[1])) < 1e-3
    rates = [s.r_radps / math.cos(s.roll_rad) for s in late]  # psi' = r / cos(phi) in level flight
    np.testing.assert_allclose(rates, G * math.tan(bank) / 20.0, rtol=1e-9)
    # right bank turns clockwise: heading increases
    assert late[10].heading_rad != late[0].heading_rad
    dpsi = (late[10].heading_rad - late[0].heading_rad + math.pi) % (2 * math.pi) - math.pi
    assert dpsi > 0.0


def test_bank_is_a_rate_limited_first_order_lag() -> None:
    params = KinematicParams(**NO_ALPHA)
    ac = make(params=params)
    small = math.radians(5.0)
    states = fly(ac, KinematicCommand(small, 20.0), params.bank_tau_s)
    assert states[-1].roll_rad == pytest.approx(small * (1.0 - math.exp(-1.0)), rel=1e-9)
    ac = make(params=params)
    states = fly(ac, KinematicCommand(math.radians(90.0), 20.0), 3.0)
    rolls = np.array([0.0] + [s.roll_rad for s in states])
    assert np.max(np.diff(rolls)) <= params.bank_rate_max_radps * params.dt_s + 1e-12
    assert np.max(np.diff(rolls)) == pytest.approx(params.bank_rate_max_radps * params.dt_s)
    assert rolls.max() <= params.bank_max_rad + 1e-12
    assert rolls[-1] == pytest.approx(params.bank_max_rad, rel=1e-3)
    p_rate = [s.p_radps for s in states[:5]]
    assert p_rate[0] == pytest.approx(params.bank_rate_max_radps, rel=1e-6)


def test_airspeed_lag_and_limits() -> None:
    params = KinematicParams()
    ac = make(params=params, airspeed_mps=15.0)
    states = fly(ac, KinematicCommand(0.0, 20.0), 20.0)
    speeds = np.array([15.0] + [s.airspeed_mps for s in states])
    assert np.max(np.diff(speeds)) <= params.airspeed_accel_max_mps2 * params.dt_s + 1e-12
    assert speeds[-1] == pytest.approx(20.0, abs=0.01)
    assert np.all(np.diff(speeds) >= 0.0)  # no overshoot
    ac = make(params=params)
    fly(ac, KinematicCommand(0.0, 99.0), 30.0)
    assert ac.state().airspeed_mps == pytest.approx(params.airspeed_max_mps, abs=1e-3)


def test_altitude_hold_step_without_overshoot_and_climb_limit() -> None:
    params = KinematicParams()
    ac = make(params=params)
    states = fly(ac, KinematicCommand(0.0, 20.0, alt_cmd_msl_m=150.0), 60.0)
    alts = np.array([s.alt_msl_m for s in states])
    climbs = np.array([s.v_up_mps for s in states])
    assert climbs.max() <= params.climb_max_mps + 1e-9
    assert climbs.max() == pytest.approx(params.climb_max_mps, rel=0.02)  # 50 m: limit reached
    assert alts.max() <= 150.0 + 0.05
    assert alts[-1] == pytest.approx(150.0, abs=0.1)
    assert states[-1].up_m == pytest.approx(states[-1].alt_msl_m)  # origin at 0 m MSL
    # pitch is the flight-path angle plus the trim angle of attack (level: the trim alpha)
    k = int(np.argmax(climbs))
    gamma = math.asin(climbs[k] / 20.0)
    assert states[k].pitch_rad == pytest.approx(gamma + states[k].alpha_rad, rel=1e-9)
    assert states[-1].pitch_rad == pytest.approx(states[-1].alpha_rad, abs=1e-6)


def test_climb_rate_mode_when_no_altitude_target() -> None:
    ac = make(origin_alt_msl_m=50.0)
    fly(ac, KinematicCommand(0.0, 20.0, climb_rate_mps=-2.0), 10.0)
    s = ac.state()
    assert s.v_up_mps == pytest.approx(-2.0, abs=1e-3)
    assert s.up_m == pytest.approx(s.alt_msl_m - 50.0)


def test_constant_wind_adds_to_the_air_velocity() -> None:
    ac = make(heading_rad=0.0, wind_enu_mps=(5.0, 0.0, 0.0))  # north through an eastward wind
    states = fly(ac, KinematicCommand(0.0, 20.0, alt_cmd_msl_m=100.0), 10.0)
    s = states[-1]
    assert s.east_m == pytest.approx(50.0, rel=1e-9)
    assert s.north_m == pytest.approx(200.0, rel=1e-9)
    assert s.heading_rad == pytest.approx(0.0, abs=1e-12)
    assert s.course_rad == pytest.approx(math.atan2(5.0, 20.0))
    assert s.groundspeed_mps == pytest.approx(math.hypot(5.0, 20.0))


def test_battery_constant_power() -> None:
    params = KinematicParams(power_w=180.0, battery_capacity_wh=100.0)
    ac = make(params=params, battery_soc=0.9)
    fly(ac, KinematicCommand(0.0, 20.0), 60.0)
    s = ac.state()
    assert s.energy_used_wh == pytest.approx(180.0 * 60.0 / 3600.0, rel=1e-9)
    # the JSBSim adapter's pack (loaded voltage, sag), sized to 100 Wh at the nominal voltage
    pack = BatteryPack.with_usable_wh(100.0, 0.9)
    used_ah = 0.0
    for _ in range(60):
        used_ah = pack.drain(used_ah, 180.0, 1.0)
    assert s.battery_soc == pytest.approx(pack.soc(used_ah), abs=1e-5)
    # at 90 % the cells are above the nominal 3.7 V: the 3 Wh cost less than 3 % of the charge
    assert s.battery_soc > 0.9 - 3.0 / 100.0
    assert s.battery_power_w == 180.0


def test_state_is_complete_and_deterministic() -> None:
    cmds = [KinematicCommand(math.radians(20 * math.sin(0.1 * k)), 18.0, 120.0) for k in range(500)]
    runs = []
    for _ in range(2):
        ac = make()
        runs.append([ac.step(c) for c in cmds])
    assert runs[0] == runs[1]
    s = runs[0][-1]
    assert s.is_finite()
    assert (s.aileron_norm, s.elevator_norm, s.rudder_norm) == (0,) * 3
    assert s.t_s == pytest.approx(500 * KinematicParams().dt_s)
    assert ac.state() is runs[1][-1]  # state() does not step


def test_non_finite_command_raises_simulation_diverged() -> None:
    ac = make()
    with pytest.raises(SimulationDiverged):
        ac.step(KinematicCommand(math.nan, 20.0))


@pytest.mark.parametrize(
    "bad",
    [{"bank_tau_s": 0.0}, {"airspeed_min_mps": 30.0}, {"bank_max_rad": 1.5}, {"power_w": -1.0}],
)
def test_bad_parameters_are_input_errors(bad: dict[str, float]) -> None:
    with pytest.raises(InputError):
        KinematicParams(**bad)


def test_bad_initial_state_is_an_input_error() -> None:
    with pytest.raises(InputError, match="airspeed"):
        make(airspeed_mps=5.0)


def test_track_is_nearly_independent_of_the_step_size() -> None:
    """Exact lags and exact arcs: a 20 Hz twin flies the 120 Hz twin's track (so campaigns can
    run it at the control rate). Bank reversals, speed and altitude steps, wind."""

    def final(dt_s: float) -> AircraftState:
        ac = make(
            params=KinematicParams(dt_s=dt_s),
            heading_rad=0.3,
            airspeed_mps=18.0,
            wind_enu_mps=(3.0, -2.0, 0.0),
        )
        for k in range(round(60.0 / dt_s)):
            t = k * dt_s
            bank = math.radians(25.0) * (1.0 if (t // 10) % 2 == 0 else -1.0)
            ac.step(
                KinematicCommand(bank, 18.0 + 4.0 * ((t // 15) % 2), 100.0 + 30.0 * ((t // 20) % 2))
            )
        return ac.state()

    fine, coarse = final(1.0 / 120.0), final(1.0 / 20.0)
    assert fine.t_s == pytest.approx(60.0) and coarse.t_s == pytest.approx(60.0)
    assert math.hypot(coarse.east_m - fine.east_m, coarse.north_m - fine.north_m) < 0.5
    assert coarse.up_m == pytest.approx(fine.up_m, abs=0.05)
    assert coarse.heading_rad == pytest.approx(fine.heading_rad, abs=1e-3)
    assert math.hypot(fine.east_m, fine.north_m) > 500.0  # it went somewhere


@pytest.mark.parametrize(
    ("airspeed_mps", "alt_msl_m", "bank_deg", "gamma_deg", "payload_kg"),
    [
        (16.0, 100.0, 0.0, 0.0, 1.0),
        (20.0, 100.0, 0.0, 0.0, 0.5),
        (24.0, 800.0, 0.0, 0.0, 0.0),
        (18.0, 300.0, 30.0, 0.0, 1.0),
        (22.0, 1500.0, -35.0, 0.0, 0.5),
        (20.0, 100.0, 0.0, 4.0, 1.0),
        (17.0, 600.0, 0.0, -3.0, 0.0),
    ],
)
def test_the_twin_attitude_is_the_jsbsim_trim_attitude(
    airspeed_mps: float, alt_msl_m: float, bank_deg: float, gamma_deg: float, payload_kg: float
) -> None:
    """The body axes of the twin in steady flight are those of the P 200 trimmed by JSBSim at
    the same airspeed, altitude, bank, flight path and mass: pitch within 0.1 deg, roll within
    0.2 deg, the nose's lead over the air velocity within 0.3 deg (JSBSim's trim is a
    coordinated turn, so the twin without its closed-loop sideslip: ``sideslip_lever_m`` = 0;
    the sideslip in the loop is tests/test_backend_attitude.py's)."""
    from sna.aircraft import empty_mass_kg, load_aircraft
    from sna.dynamics.jsbsim_fdm import FdmConfig, JSBSimFDM

    bank, gamma = math.radians(bank_deg), math.radians(gamma_deg)
    with JSBSimFDM(FdmConfig(payload_kg=payload_kg)) as fdm:
        trim = fdm.trim(
            alt_msl_m=alt_msl_m,
            heading_rad=0.4,
            airspeed_mps=airspeed_mps,
            bank_rad=bank,
            flight_path_rad=gamma,
        )
        six = fdm.state()
    airframe_kg = empty_mass_kg(load_aircraft("p200").model_path)
    params = KinematicParams(mass_kg=airframe_kg + payload_kg, sideslip_lever_m=0.0)
    ac = make(params=params, airspeed_mps=airspeed_mps, alt_msl_m=alt_msl_m, bank_rad=bank)
    ac._x[6] = airspeed_mps * math.sin(gamma)  # a steady climb (the twin's climb-rate state)
    twin = ac._make_state(0.0, 0.0)
    assert twin.alpha_rad == pytest.approx(trim.alpha_rad, abs=math.radians(0.1))
    assert twin.pitch_rad == pytest.approx(six.pitch_rad, abs=math.radians(0.1))
    assert twin.roll_rad == pytest.approx(six.roll_rad, abs=math.radians(0.2))
    # the nose's azimuth against the air velocity's (no wind: the ground velocity)
    lead_six = math.remainder(six.heading_rad - six.course_rad, 2 * math.pi)
    lead_twin = math.remainder(twin.heading_rad - twin.course_rad, 2 * math.pi)
    assert lead_twin == pytest.approx(lead_six, abs=math.radians(0.3))
    if bank_deg:
        assert abs(lead_twin) > math.radians(0.3)  # the lead is there (toward the turn)
        assert math.copysign(1.0, lead_twin) == math.copysign(1.0, bank)
