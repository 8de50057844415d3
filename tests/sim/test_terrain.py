"""Ridges across the path with the terrain database on board (issue 14, item 2), flown through
run_scenario with both backends.

A family of Gaussian ridges at flight level 100 m: crest 10-80 m above it, crossing the path at
45-90 deg, steepest slope 15-30 deg, 18-22 m/s, several seeds. With ``adapted_path`` and
``terrain_database = true``: no ground impact, terrain clearance >= 20 m all the way, and no
sideways drift (the aircraft stays on its straight path, no drift record); flown with
``strategy = "none"`` the same ridges are ground impacts, so the family has teeth. A ridge too
close for the climb the P 200 can fly (4.2 m/s at 20 m/s; the guard judges with 3.8 m/s) is
turned away from instead, to the side of the lower terrain.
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
) -> LoadedScenario:
    """The P 200 north along x = 0 at 100 m; a ridge whose crest is ``above_m`` over that,
    crossing the path at ``crossing_deg`` at ``crest_north_m``, steepest slope ``slope_deg``
    (``h = H exp(-(d / w)^2)`` is steepest at ``d = w / sqrt(2)``: ``0.858 H / w``)."""
    crest_m = 100.0 + above_m
    half_width_m = 0.858 * crest_m / math.tan(math.radians(slope_deg))
    if duration_s is None:
        duration_s = (crest_north_m + 2.0 * half_width_m) / airspeed_mps
    text = f"""schema_version = 1
name = "ridge"
seed = {seed}
dynamics = "jsbsim"
[sim]
duration_s = {duration_s:.1f}
[initial]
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
terrain_database = true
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
