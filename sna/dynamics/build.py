"""The dynamics backends of :data:`sna.registry.DYNAMICS`, built from a run's context: the
backend trimmed (JSBSim) or set (kinematic twin) at the scenario's initial state, and the pilot
that flies it from guidance commands."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from sna.autopilot.gains import load_kinematic_twin
from sna.autopilot.laws import AutopilotLimits
from sna.autopilot.pilots import AutopilotPilot, KinematicPilot, Pilot
from sna.dynamics.interface import SurfaceCommand
from sna.guidance.path_follower import crab_heading_rad

if TYPE_CHECKING:
    from sna.sim.build import BuildContext

__all__ = ["build_jsbsim", "build_kinematic", "jsbsim_config", "start_heading_rad", "wind_enu_mps"]


def wind_enu_mps(wind_speed_mps: float, wind_from_rad: float) -> tuple[float, float, float]:
    """The steady wind as an ENU vector (the scenario gives where it blows FROM)."""
    return (
        -wind_speed_mps * math.sin(wind_from_rad),
        -wind_speed_mps * math.cos(wind_from_rad),
        0.0,
    )


def _limits(context: BuildContext) -> AutopilotLimits:
    return AutopilotLimits(bank_limit_rad=context.scenario.autopilot.bank_limit_rad)


def start_heading_rad(context: BuildContext) -> float:
    """The start trimmed for the wind: ``initial.heading_deg`` is the course made good, the
    nose crabs into the wind."""
    scenario = context.scenario
    init, env = scenario.initial, scenario.environment
    wind = wind_enu_mps(env.wind_speed_mps, env.wind_from_rad)
    return crab_heading_rad(init.heading_rad, init.airspeed_mps, wind)


def build_kinematic(context: BuildContext) -> tuple[Any, Pilot]:
    """The kinematic twin at the initial state (parameters from the aircraft's gains file)."""
    from sna.aircraft import empty_mass_kg
    from sna.dynamics.kinematic import KinematicAircraft, KinematicParams

    scenario = context.scenario
    init = scenario.initial
    twin = load_kinematic_twin(context.aircraft.gains_path)
    twin["power_w"] = twin.get("power_w", KinematicParams().power_w) + sensors_power_w(scenario)
    params = KinematicParams(
        dt_s=1.0 / scenario.sim.kinematic_rate_hz,
        mass_kg=empty_mass_kg(context.aircraft.model_path) + scenario.aircraft.payload_kg,
        **twin,
    )
    env = scenario.environment
    aircraft = KinematicAircraft(
        params,
        east_m=init.position_m[0],
        north_m=init.position_m[1],
        alt_msl_m=init.alt_msl_m,
        heading_rad=start_heading_rad(context),
        airspeed_mps=init.airspeed_mps,
        origin_alt_msl_m=scenario.origin.alt_msl_m,
        wind_enu_mps=wind_enu_mps(env.wind_speed_mps, env.wind_from_rad),
        battery_soc=scenario.aircraft.battery_soc,
    )
    return aircraft, KinematicPilot(context.gains, _limits(context))


def jsbsim_config(context: BuildContext) -> Any:
    """The JSBSim adapter's configuration for the run (the aircraft from its manifest)."""
    from sna.dynamics.jsbsim_fdm import FdmConfig, Turbulence

    scenario = context.scenario
    aircraft = context.aircraft
    props = aircraft.properties
    return FdmConfig(
        model=aircraft.jsbsim_model,
        aircraft_root=aircraft.root,
        rate_hz=scenario.sim.fdm_rate_hz,
        payload_kg=scenario.aircraft.payload_kg,
        origin_lat_deg=scenario.origin.lat_deg,
        origin_lon_deg=scenario.origin.lon_deg,
        origin_alt_msl_m=scenario.origin.alt_msl_m,
        wind_from_rad=scenario.environment.wind_from_rad,
        wind_speed_mps=scenario.environment.wind_speed_mps,
        turbulence=Turbulence[scenario.environment.turbulence.upper()],
        seed=context.seed,
        battery_initial_soc=scenario.aircraft.battery_soc,
        propulsion_properties=(props.thrust_n, props.battery_power_w, props.motor_enabled),
        voltage_ratio_property=props.voltage_ratio,
        payload_power_w=sensors_power_w(scenario),
    )


def sensors_power_w(scenario: Any) -> float:
    """The electrical power of the scenario's sensors (W), drawn from the battery: each
    spec's ``total_power_w`` where its ``power_w`` is per part (a fan's per beam), else its
    ``power_w``; 0 for a sensor without one (the navigation sensors)."""
    return float(
        sum(
            getattr(spec, "total_power_w", getattr(spec, "power_w", 0.0))
            for spec in scenario.sensors
        )
    )


def build_jsbsim(context: BuildContext) -> tuple[Any, Pilot]:
    """The JSBSim model trimmed in level flight at the initial state, and its autopilot."""
    from sna.dynamics.jsbsim_fdm import JSBSimFDM

    init = context.scenario.initial
    fdm = JSBSimFDM(jsbsim_config(context))
    trim = fdm.trim(
        east_m=init.position_m[0],
        north_m=init.position_m[1],
        alt_msl_m=init.alt_msl_m,
        heading_rad=start_heading_rad(context),
        airspeed_mps=init.airspeed_mps,
    )
    command = SurfaceCommand(
        aileron_norm=trim.aileron_norm,
        elevator_norm=trim.elevator_norm,
        rudder_norm=trim.rudder_norm,
        throttle_norm=trim.throttle_norm,
    )
    return fdm, AutopilotPilot(context.gains, command, _limits(context))
