"""Both backends see the same world (issue 14, item 3): flown through run_scenario, the
body-fixed beam points the same way on JSBSim and on the kinematic twin in calm, steady flight.

Measured from each run's log (``/aircraft/state``): the beam direction of the logged attitude
(:func:`sna.sensing.laser.beam_direction_enu`, with the scenario's boresight), its elevation
above the horizon and its azimuth from the course over ground, medians over the steady part of
the flight. Level and turning flight are compared head to head (elevation within 0.2 deg,
azimuth within 0.5 deg); in climbs the two autopilots climb at different rates (the twin at its
climb limit, JSBSim's altitude loop faster at first), so there the beam's elevation above the
flight path, the part the attitude decides, is compared over each backend's steady climb.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sna.dynamics.interface import AircraftState
from sna.scenario import LoadedScenario, parse_scenario
from sna.sensing.laser import LaserConfig, beam_direction_enu
from sna.sim import run_scenario
from sna.telemetry.mcap_log import read_messages


def scenario(
    *,
    airspeed_mps: float,
    waypoints: list[list[float]],
    alt_msl_m: float = 100.0,
    path_alt_msl_m: float | None = None,
    elevation_deg: float = 0.0,
    payload_kg: float = 0.5,
    seed: int = 1,
    duration_s: float = 30.0,
) -> LoadedScenario:
    (e0, n0), (e1, n1) = waypoints[0], waypoints[1]
    heading_deg = math.degrees(math.atan2(e1 - e0, n1 - n0)) % 360.0
    text = f"""schema_version = 1
name = "beam"
seed = {seed}
dynamics = "jsbsim"
[sim]
duration_s = {duration_s}
fdm_rate_hz = 120.0
[aircraft]
payload_kg = {payload_kg}
[initial]
position_m = {waypoints[0]}
alt_msl_m = {alt_msl_m}
heading_deg = {heading_deg}
airspeed_mps = {airspeed_mps}
[path]
waypoints_m = {waypoints}
alt_msl_m = {alt_msl_m if path_alt_msl_m is None else path_alt_msl_m}
airspeed_mps = {airspeed_mps}
[sensor]
rate_hz = 10.0
boresight_elevation_deg = {elevation_deg}
"""
    return LoadedScenario(parse_scenario(text, source="beam.toml"), Path("beam.toml"), text)


def circle(radius_m: float) -> list[list[float]]:
    """Waypoints on 0.9 of a clockwise circle of ``radius_m`` (a steady right turn)."""
    angles = np.linspace(0.0, 1.8 * math.pi, 16)
    return [
        [round(radius_m * math.sin(a), 3), round(radius_m * (math.cos(a) - 1.0), 3)] for a in angles
    ]


def beam_angles(log: Path, elevation_deg: float) -> dict[str, np.ndarray]:
    """Per logged state: time, airspeed, beam elevation (deg), beam azimuth from the course
    (deg), flight-path angle (deg)."""
    config = LaserConfig(boresight_elevation_rad=math.radians(elevation_deg))
    rows = []
    for message in read_messages(log, ["/aircraft/state"]):
        d = message.decoded
        state = AircraftState(*(getattr(d, name) for name in AircraftState._fields))
        e, n, u = beam_direction_enu(state, config)
        course = math.atan2(d.v_east_mps, d.v_north_mps)
        rows.append(
            (
                d.t_s,
                d.airspeed_mps,
                math.degrees(math.asin(u)),
                math.degrees(math.remainder(math.atan2(e, n) - course, 2.0 * math.pi)),
                math.degrees(math.atan2(d.v_up_mps, math.hypot(d.v_east_mps, d.v_north_mps))),
            )
        )
    a = np.array(rows)
    return dict(zip(("t", "v", "el", "az", "gamma"), a.T, strict=True))


def fly_both(loaded: LoadedScenario, tmp_path: Path, elevation_deg: float) -> list[dict]:
    out = []
    for dynamics in ("jsbsim", "kinematic"):
        log = tmp_path / f"{dynamics}.mcap"
        run_scenario(loaded, dynamics=dynamics, log_path=log)
        out.append(beam_angles(log, elevation_deg))
    return out


@pytest.mark.parametrize(
    ("airspeed_mps", "alt_msl_m", "radius_m", "elevation_deg", "payload_kg", "seed"),
    [
        (16.0, 100.0, None, 0.0, 1.0, 1),  # level, slow (alpha 4 deg)
        (20.0, 600.0, None, -2.0, 0.5, 2),  # level, cruise, depressed mount
        (24.0, 100.0, None, 0.0, 0.0, 3),  # level, fast (alpha about -0.4 deg)
        (18.0, 100.0, 90.0, 0.0, 1.0, 4),  # steady right turn, about 20 deg of bank
        (22.0, 300.0, 160.0, -2.0, 0.5, 5),  # wider turn, faster, depressed mount
        (20.0, 100.0, 70.0, 0.0, 0.5, 6),  # tight turn, about 30 deg of bank
    ],
)
def test_level_and_turning_flight_point_the_beam_alike(
    tmp_path: Path,
    airspeed_mps: float,
    alt_msl_m: float,
    radius_m: float | None,
    elevation_deg: float,
    payload_kg: float,
    seed: int,
) -> None:
    waypoints = [[0.0, 0.0], [800.0, 100.0]] if radius_m is None else circle(radius_m)
    loaded = scenario(
        airspeed_mps=airspeed_mps,
        waypoints=waypoints,
        alt_msl_m=alt_msl_m,
        elevation_deg=elevation_deg,
        payload_kg=payload_kg,
        seed=seed,
    )
    six, twin = fly_both(loaded, tmp_path, elevation_deg)
    steady = [(a["t"] >= 12.0) & (a["t"] <= 28.0) for a in (six, twin)]
    el = [np.median(a["el"][s]) for a, s in zip((six, twin), steady, strict=True)]
    az = [np.median(a["az"][s]) for a, s in zip((six, twin), steady, strict=True)]
    assert abs(el[0] - el[1]) <= 0.2, (el, az)
    assert abs(az[0] - az[1]) <= 0.5, (el, az)
    # the comparison has teeth: the beam is off the velocity by the attitude (alpha, and in a
    # turn the nose's offset from the velocity), as on the real aircraft
    assert abs(el[0] - elevation_deg) > 0.2 or airspeed_mps > 22.0


@pytest.mark.parametrize(("airspeed_mps", "climb_m", "seed"), [(18.0, 60.0, 7), (22.0, 80.0, 8)])
def test_steady_climbs_point_the_beam_alike_above_the_flight_path(
    tmp_path: Path, airspeed_mps: float, climb_m: float, seed: int
) -> None:
    loaded = scenario(
        airspeed_mps=airspeed_mps,
        waypoints=[[0.0, 0.0], [1500.0, 0.0]],
        path_alt_msl_m=100.0 + climb_m,
        seed=seed,
        duration_s=25.0,
    )
    medians = []
    for a in fly_both(loaded, tmp_path, 0.0):
        dt = np.gradient(a["t"])
        steady = (
            (a["gamma"] > 1.5)
            & (np.abs(a["v"] - airspeed_mps) < 0.3)
            & (np.abs(np.gradient(a["gamma"]) / dt) < 0.3)
        )
        assert steady.sum() >= 20  # at least a second of steady climb
        medians.append(np.median(a["el"][steady] - a["gamma"][steady]))
    assert abs(medians[0] - medians[1]) <= 0.2, medians
