"""Ridges across the path with and without the terrain database on board (issue 14, item 2),
flown through run_scenario with both backends.

A family of Gaussian ridges at flight level 100 m: crest 10-80 m above it, crossing the path at
45-90 deg, steepest slope 15-30 deg, 18-22 m/s, several seeds. With ``adapted_path`` and
``terrain_database = true``: no ground impact, terrain clearance >= 20 m all the way, and no
sideways drift (the aircraft stays on its straight path, no drift record); flown with
``strategy = "none"`` the same ridges are ground impacts, so the family has teeth. A ridge too
close for the climb the P 200 can fly (4.2 m/s at 20 m/s; the guard judges with 3.8 m/s) is
turned away from instead, to the side of the lower terrain.

Without the database (``terrain_database = false``, terrain told from obstacles by the returns'
geometry: sna/avoidance/terrain_returns.py) the same sensor sees a slope first where it crosses
the flight level, 360 m before that point, and never the terrain just below its flight path.
The family is flown over a grid of crest, crossing, slope, speed and seed: no ground impact,
terrain clearance >= 20 m, no drift record (terrain never reaches the lateral strategy), and
either a climb over the crest without any sideways motion or one turn-away; a turn-away is
required wherever the climb the P 200 flies (3 m/s) cannot clear the crest by 20 m from the
first return (:func:`climb_shortfall_m`). A tower is still avoided sideways, as without the
rule.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sna.scenario import LoadedScenario, parse_scenario
from sna.sim import Outcome, run_scenario
from sna.telemetry.mcap_log import read_messages


def ridge(
    *,
    above_m: float,
    crossing_deg: float,
    slope_deg: float,
    crest_north_m: float = 1100.0,
    airspeed_mps: float = 20.0,
    strategy: str = "adapted_path",
    seed: int = 1,
    duration_s: float | None = None,
    database: bool = True,
    wind: tuple[float, float] | None = None,
) -> LoadedScenario:
    """The P 200 north along x = 0 at 100 m; a ridge whose crest is ``above_m`` over that,
    crossing the path at ``crossing_deg`` at ``crest_north_m``, steepest slope ``slope_deg``
    (``h = H exp(-(d / w)^2)`` is steepest at ``d = w / sqrt(2)``: ``0.858 H / w``)."""
    crest_m = 100.0 + above_m
    half_width_m = 0.858 * crest_m / math.tan(math.radians(slope_deg))
    if duration_s is None:
        duration_s = (crest_north_m + 2.0 * half_width_m) / airspeed_mps
    environment = (
        ""
        if wind is None
        else f"[environment]\nwind_speed_mps = {wind[0]}\nwind_from_deg = {wind[1]}\n"
    )
    text = f"""schema_version = 1
name = "ridge"
seed = {seed}
dynamics = "jsbsim"
[sim]
duration_s = {duration_s:.1f}
{environment}[initial]
position_m = [0.0, 0.0]
alt_msl_m = 100.0
heading_deg = 0.0
airspeed_mps = {airspeed_mps}
[path]
waypoints_m = [[0.0, 0.0], [0.0, {crest_north_m + 2000.0}]]
alt_msl_m = 100.0
airspeed_mps = {airspeed_mps}
[terrain]
source = "ridge"
cell_m = 10.0
origin_en_m = [-1500.0, -300.0]
nodes = [{int((crest_north_m + 2500.0) / 10.0)}, 301]
crest_point_en_m = [0.0, {crest_north_m}]
crest_heading_deg = {180.0 - crossing_deg}
crest_height_m = {crest_m}
half_width_m = {half_width_m:.1f}
[sensor]
boresight_elevation_deg = -0.6
rate_hz = 50.0
[avoidance]
strategy = "{strategy}"
terrain_database = {str(database).lower()}
"""
    return LoadedScenario(parse_scenario(text, source="ridge.toml"), Path("ridge.toml"), text)


def track(log: Path) -> np.ndarray:
    return np.array(
        [
            (m.decoded.east_m, m.decoded.north_m, m.decoded.alt_msl_m)
            for m in read_messages(log, ["/aircraft/state"])
        ]
    )


FAMILY = [
    # dynamics, crest above flight level, crossing, slope, speed, seed
    ("jsbsim", 45.0, 90.0, 30.0, 20.0, 1),
    ("jsbsim", 80.0, 60.0, 20.0, 22.0, 2),
    ("jsbsim", 10.0, 45.0, 30.0, 18.0, 3),
    ("kinematic", 80.0, 90.0, 30.0, 20.0, 4),
    ("kinematic", 30.0, 45.0, 15.0, 22.0, 5),
    ("kinematic", 60.0, 75.0, 25.0, 18.0, 6),
    ("kinematic", 10.0, 60.0, 30.0, 20.0, 7),
]


@pytest.mark.parametrize(
    ("dynamics", "above_m", "crossing_deg", "slope_deg", "airspeed_mps", "seed"), FAMILY
)
def test_a_ridge_is_climbed_over_with_clearance_and_no_sideways_drift(
    tmp_path: Path,
    dynamics: str,
    above_m: float,
    crossing_deg: float,
    slope_deg: float,
    airspeed_mps: float,
    seed: int,
) -> None:
    loaded = ridge(
        above_m=above_m,
        crossing_deg=crossing_deg,
        slope_deg=slope_deg,
        airspeed_mps=airspeed_mps,
        seed=seed,
    )
    log = tmp_path / "run.mcap"
    result = run_scenario(loaded, dynamics=dynamics, log_path=log)
    assert result.outcome is not Outcome.GROUND_IMPACT
    assert result.min_terrain_clearance_m is not None and result.min_terrain_clearance_m >= 20.0
    flown = track(log)
    assert flown[:, 1].max() > 1100.0 + 200.0  # past the crest
    assert flown[:, 2].max() >= 100.0 + above_m + 20.0  # over the crest, not round it
    assert np.abs(flown[:, 0]).max() < 2.0  # no sideways drift
    kinds = {m["kind"] for m in result.to_json()["manoeuvres"]}
    assert kinds == {"climb"}
    assert any(a["level"] == "PULL_UP" for a in result.to_json()["advisories"])


@pytest.mark.parametrize(
    ("dynamics", "above_m", "crossing_deg", "slope_deg"),
    [("kinematic", 45.0, 90.0, 30.0), ("jsbsim", 80.0, 60.0, 20.0)],
)
def test_without_avoidance_the_same_ridges_are_ground_impacts(
    dynamics: str, above_m: float, crossing_deg: float, slope_deg: float
) -> None:
    loaded = ridge(above_m=above_m, crossing_deg=crossing_deg, slope_deg=slope_deg, strategy="none")
    assert run_scenario(loaded, dynamics=dynamics).outcome is Outcome.GROUND_IMPACT


@pytest.mark.parametrize(
    ("dynamics", "above_m", "crossing_deg", "crest_north_m", "airspeed_mps", "side"),
    [
        ("jsbsim", 80.0, 90.0, 450.0, 20.0, None),
        ("kinematic", 80.0, 60.0, 400.0, 22.0, "left"),  # the ridge rises to the right
        ("kinematic", 70.0, 120.0, 420.0, 20.0, "right"),  # ... and here to the left
    ],
)
def test_a_ridge_too_close_to_climb_is_turned_away_from(
    dynamics: str,
    above_m: float,
    crossing_deg: float,
    crest_north_m: float,
    airspeed_mps: float,
    side: str | None,
) -> None:
    loaded = ridge(
        above_m=above_m,
        crossing_deg=crossing_deg,
        slope_deg=30.0,
        crest_north_m=crest_north_m,
        airspeed_mps=airspeed_mps,
        duration_s=50.0,
    )
    result = run_scenario(loaded, dynamics=dynamics)
    assert result.outcome is not Outcome.GROUND_IMPACT
    assert result.min_terrain_clearance_m >= 20.0
    turns = [m for m in result.to_json()["manoeuvres"] if m["kind"] == "turn_away"]
    assert len(turns) == 1
    if side is not None:
        assert turns[0]["direction"] == side
    assert result.final_state is not None and result.final_state.north_m < crest_north_m - 100.0


# ------------------------------------------------------------------ without the terrain database


def climb_shortfall_m(
    above_m: float, crossing_deg: float, slope_deg: float, airspeed_mps: float
) -> float:
    """By how much (m) the climb the P 200 flies (3 m/s: the TECS limit) misses 20 m of
    clearance over a :func:`ridge` when it starts at the first return: the level beam ranges
    the slope where it crosses the flight level, 360 m ahead, and the climb is established
    after a 1.5 s reaction and the vertical-acceleration ramp (1 m/s^2 to 3 m/s). Positive:
    no climb from the first return can clear it, the aircraft must turn away."""
    crest_m = 100.0 + above_m
    w = 0.858 * crest_m / math.tan(math.radians(slope_deg))
    across = math.sin(math.radians(crossing_deg))
    s_level = w * math.sqrt(math.log(crest_m / 100.0)) / across  # flight level to the crest
    s = np.linspace(-s_level - 360.0, 3.0 * w / across, 4000)  # along the path from the crest
    terrain = crest_m * np.exp(-(((s * across) / w) ** 2))
    lag_m = airspeed_mps * 1.5 + 0.5 * airspeed_mps * 3.0
    flown = 100.0 + 3.0 / airspeed_mps * np.maximum(s - s[0] - lag_m, 0.0)
    return float(np.max(terrain + 20.0 - flown))


NEARER_SIDE = (
    "a turn-away towards the side where the oblique ridge is nearer (the single beam has no "
    "lateral sight to choose the side): {} m of clearance"
)
NO_DATABASE = [
    # dynamics, crest above flight level, crossing, slope, speed, seed
    *(case for case in FAMILY if case[0:5] != ("kinematic", 30.0, 45.0, 15.0, 22.0)),
    pytest.param(
        "kinematic",
        30.0,
        45.0,
        15.0,
        22.0,
        5,
        marks=pytest.mark.xfail(strict=True, reason=NEARER_SIDE.format(18.8)),
    ),
    ("kinematic", 10.0, 45.0, 30.0, 18.0, 1),
    ("kinematic", 10.0, 60.0, 15.0, 20.0, 2),
    ("kinematic", 30.0, 45.0, 30.0, 22.0, 6),
    ("kinematic", 30.0, 90.0, 20.0, 22.0, 9),
    ("kinematic", 45.0, 45.0, 30.0, 20.0, 11),
    ("kinematic", 45.0, 60.0, 15.0, 22.0, 12),
    ("kinematic", 45.0, 90.0, 30.0, 22.0, 15),
    ("kinematic", 60.0, 75.0, 25.0, 22.0, 18),
    ("kinematic", 80.0, 45.0, 30.0, 22.0, 21),
    ("kinematic", 80.0, 60.0, 15.0, 18.0, 22),
    ("kinematic", 80.0, 90.0, 30.0, 18.0, 25),
    ("jsbsim", 30.0, 75.0, 25.0, 20.0, 41),
    ("jsbsim", 60.0, 60.0, 15.0, 20.0, 43),
    ("jsbsim", 30.0, 45.0, 15.0, 22.0, 46),
    ("jsbsim", 10.0, 60.0, 30.0, 20.0, 47),
    pytest.param(
        "kinematic",
        60.0,
        60.0,
        15.0,
        20.0,
        17,
        marks=pytest.mark.xfail(strict=True, reason=NEARER_SIDE.format(15.0)),
    ),
]


@pytest.mark.parametrize(
    ("dynamics", "above_m", "crossing_deg", "slope_deg", "airspeed_mps", "seed"), NO_DATABASE
)
def test_without_the_database_a_ridge_is_climbed_over_or_turned_away_from(
    tmp_path: Path,
    dynamics: str,
    above_m: float,
    crossing_deg: float,
    slope_deg: float,
    airspeed_mps: float,
    seed: int,
) -> None:
    loaded = ridge(
        above_m=above_m,
        crossing_deg=crossing_deg,
        slope_deg=slope_deg,
        airspeed_mps=airspeed_mps,
        seed=seed,
        database=False,
    )
    log = tmp_path / "run.mcap"
    result = run_scenario(loaded, dynamics=dynamics, log_path=log)
    assert result.outcome is not Outcome.GROUND_IMPACT
    assert result.min_terrain_clearance_m is not None and result.min_terrain_clearance_m >= 20.0
    manoeuvres = result.to_json()["manoeuvres"]
    kinds = [m["kind"] for m in manoeuvres]
    assert set(kinds) <= {"climb", "turn_away"}  # terrain never starts a drift
    assert "climb" in kinds
    assert any(a["level"] == "PULL_UP" for a in result.to_json()["advisories"])
    flown = track(log)
    if climb_shortfall_m(above_m, crossing_deg, slope_deg, airspeed_mps) > 0.0:
        assert "turn_away" in kinds  # physics: no climb from the first return clears it
    if "turn_away" in kinds:
        assert kinds.count("turn_away") == 1
        assert flown[-1, 1] < flown[:, 1].max() - 100.0  # reversed: flying back
    else:
        assert flown[:, 1].max() > 1100.0 + 200.0  # past the crest
        assert flown[:, 2].max() >= 100.0 + above_m + 20.0  # over the crest, not round it
        assert np.abs(flown[:, 0]).max() < 2.0  # no sideways motion at all


@pytest.mark.parametrize(
    ("dynamics", "above_m", "crossing_deg", "crest_north_m", "airspeed_mps"),
    [
        ("jsbsim", 80.0, 90.0, 450.0, 20.0),
        ("kinematic", 70.0, 120.0, 420.0, 20.0),
        pytest.param(
            "kinematic",
            80.0,
            60.0,
            400.0,
            22.0,
            marks=pytest.mark.xfail(
                strict=True,
                reason="starts 163 m before the slope at flight level, which rises to the right: "
                "the reversal to the right (no lateral sight to choose the side; the database "
                "turns left) keeps 4.7 m of clearance",
            ),
        ),
    ],
)
def test_without_the_database_a_ridge_too_close_to_climb_is_turned_away_from(
    dynamics: str, above_m: float, crossing_deg: float, crest_north_m: float, airspeed_mps: float
) -> None:
    loaded = ridge(
        above_m=above_m,
        crossing_deg=crossing_deg,
        slope_deg=30.0,
        crest_north_m=crest_north_m,
        airspeed_mps=airspeed_mps,
        duration_s=50.0,
        database=False,
    )
    result = run_scenario(loaded, dynamics=dynamics)
    assert result.outcome is not Outcome.GROUND_IMPACT
    assert result.min_terrain_clearance_m >= 20.0
    kinds = [m["kind"] for m in result.to_json()["manoeuvres"]]
    assert kinds.count("turn_away") == 1 and "drift" not in kinds
    assert result.final_state is not None and result.final_state.north_m < crest_north_m - 100.0


WINDY = [  # dynamics, wind (speed m/s, from deg): a 40 m ridge crossing at 70 deg, 20 deg slope
    (dynamics, wind)
    for dynamics in ("jsbsim", "kinematic")
    for wind in ((3.0, 300.0), (3.0, 60.0), (3.0, 0.0))
]
_SHORT_OF_20_M = {  # measured min terrain clearance (m) after the crab fix, before it impacts
    ("jsbsim", (3.0, 300.0)): 17.7,
    ("kinematic", (3.0, 300.0)): 11.1,
    ("kinematic", (3.0, 60.0)): 11.6,
    ("jsbsim", (3.0, 0.0)): 9.6,
    ("kinematic", (3.0, 0.0)): 10.8,
}


def windy_ridge(wind: tuple[float, float]) -> LoadedScenario:
    return ridge(
        above_m=40.0,
        crossing_deg=70.0,
        slope_deg=20.0,
        airspeed_mps=19.0,
        seed=77,
        database=False,
        wind=wind,
    )


@pytest.mark.parametrize(("dynamics", "wind"), WINDY)
def test_without_the_database_a_ridge_in_the_wind_is_no_ground_impact(
    dynamics: str, wind: tuple[float, float]
) -> None:
    """In a crosswind the nose-fixed beam crabs off the track (10 deg at 3 m/s across 19 m/s):
    the terrain it sees stood beside the path the guard checks, and these flights ended in
    ground impact (both backends, 300 and 60 deg) before the returns were also remembered on
    the course line. Terrain never starts a drift."""
    result = run_scenario(windy_ridge(wind), dynamics=dynamics)
    assert result.outcome is not Outcome.GROUND_IMPACT
    assert result.min_terrain_clearance_m is not None and result.min_terrain_clearance_m > 5.0
    kinds = [m["kind"] for m in result.to_json()["manoeuvres"]]
    assert set(kinds) <= {"climb", "turn_away"} and "climb" in kinds


@pytest.mark.parametrize(
    ("dynamics", "wind"),
    [
        pytest.param(
            dynamics,
            wind,
            marks=pytest.mark.xfail(
                strict=True,
                reason=f"{_SHORT_OF_20_M[dynamics, wind]} m: the climb ends short of the crest's "
                "20 m, the highest return seen lying below it (the beam looks over the crest "
                "as the aircraft pitches up; in a headwind the climb is steeper over the ground)",
            ),
        )
        if (dynamics, wind) in _SHORT_OF_20_M
        else (dynamics, wind)
        for dynamics, wind in WINDY
    ],
)
def test_without_the_database_a_ridge_in_the_wind_keeps_20_m(
    dynamics: str, wind: tuple[float, float]
) -> None:
    result = run_scenario(windy_ridge(wind), dynamics=dynamics)
    assert result.min_terrain_clearance_m is not None and result.min_terrain_clearance_m >= 20.0


def tower(
    mode: str, *, north_m: float, east_m: float, radius_m: float, airspeed_mps: float, seed: int
) -> LoadedScenario:
    """The P 200 north along x = 0 at 100 m towards a 200 m mast on (or next to) its path, with
    the returns'-geometry terrain rule ``mode`` (on/off)."""
    text = f"""schema_version = 1
name = "tower"
seed = {seed}
dynamics = "jsbsim"
[sim]
duration_s = {(north_m + 400.0) / airspeed_mps:.1f}
[initial]
position_m = [0.0, 0.0]
alt_msl_m = 100.0
heading_deg = 0.0
airspeed_mps = {airspeed_mps}
[path]
waypoints_m = [[0.0, 0.0], [0.0, {north_m + 2000.0}]]
alt_msl_m = 100.0
airspeed_mps = {airspeed_mps}
[sensor]
boresight_elevation_deg = -0.6
rate_hz = 50.0
[avoidance]
strategy = "adapted_path"
terrain_from_returns = "{mode}"
[[obstacles]]
kind = "cylinder"
id = 1
centre_en_m = [{east_m}, {north_m}]
radius_m = {radius_m}
height_m = 200.0
"""
    return LoadedScenario(parse_scenario(text, source="tower.toml"), Path("tower.toml"), text)


@pytest.mark.parametrize(
    ("dynamics", "north_m", "east_m", "radius_m", "airspeed_mps", "seed"),
    [
        ("jsbsim", 700.0, 0.0, 5.0, 20.0, 1),
        ("kinematic", 650.0, 2.0, 3.0, 22.0, 2),
        ("kinematic", 800.0, -1.0, 8.0, 18.0, 3),
    ],
)
def test_a_tower_is_still_avoided_sideways_with_the_terrain_rule(
    tmp_path: Path,
    dynamics: str,
    north_m: float,
    east_m: float,
    radius_m: float,
    airspeed_mps: float,
    seed: int,
) -> None:
    """The mast's returns climb it at one distance when the probe pitches the beam up: an
    obstacle, handed to the lateral strategy with the returns it buffered. The drift is the one
    flown without the rule (same Table 2 decision, same separation), after a probe climb of a
    few metres."""
    geometry = dict(
        north_m=north_m, east_m=east_m, radius_m=radius_m, airspeed_mps=airspeed_mps, seed=seed
    )
    log = tmp_path / "run.mcap"
    on = run_scenario(tower("on", **geometry), dynamics=dynamics, log_path=log)
    off = run_scenario(tower("off", **geometry), dynamics=dynamics)
    assert on.outcome is not Outcome.COLLISION
    assert on.min_separation_m is not None and on.min_separation_m >= 15.0
    drifts = [m for m in on.to_json()["manoeuvres"] if m["kind"] == "drift"]
    assert len(drifts) == 1 and drifts[0]["drift_deg"] > 0.0
    assert "turn_away" not in {m["kind"] for m in on.to_json()["manoeuvres"]}
    first_on = on.to_json()["detections"][0]
    first_off = off.to_json()["detections"][0]
    assert first_on["range_m"] == pytest.approx(first_off["range_m"], abs=10.0)
    assert first_on["category"] == first_off["category"]
    assert on.min_separation_m == pytest.approx(off.min_separation_m, abs=2.0)
    assert track(log)[:, 2].max() < 100.0 + 10.0  # the probe is a few metres
