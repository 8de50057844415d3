"""Honest metrics (issue 14, item 7), flown through the real loop with both backends."""

from __future__ import annotations

from pathlib import Path

import pytest

from sna.scenario import LoadedScenario, parse_scenario
from sna.sim import Outcome, run_scenario

HEAD = """
schema_version = 2
name = "metrics"
seed = {seed}
dynamics = "{dynamics}"
[sim]
duration_s = {duration}
[initial]
position_m = [0.0, 0.0]
alt_msl_m = 100.0
heading_deg = 90.0
airspeed_mps = 20.0
"""


def loaded(text: str) -> LoadedScenario:
    return LoadedScenario(parse_scenario(text, source="m.toml"), Path("m.toml"), text)


@pytest.mark.parametrize("dynamics", ["kinematic", "jsbsim"])
@pytest.mark.parametrize("radius_m", [60.0, 90.0])
def test_a_path_that_ends_near_its_start_is_reached_only_once_flown(
    dynamics: str, radius_m: float
) -> None:
    """A loop whose end lies within the goal radius of its start: before, reached_goal at the
    first step (t = 0.008 s); the goal counts once 95 % of the path is flown."""
    r = radius_m
    text = (
        HEAD.format(seed=1, dynamics=dynamics, duration=200.0)
        + f"""
[path]
waypoints_m = [[0.0, 0.0], [{2 * r}, 0.0], [{2 * r}, {2 * r}], [0.0, {2 * r}], [0.0, 20.0]]
construction = "interpolate"
alt_msl_m = 100.0
goal_radius_m = 30.0
"""
    )
    result = run_scenario(loaded(text))
    assert result.outcome is Outcome.REACHED_GOAL
    assert result.sim_time_s > 0.9 * result.path_length_m / 25.0  # flown, not at the start
    assert result.path_length_m > 0.9 * 6.0 * r


@pytest.mark.parametrize("dynamics", ["kinematic", "jsbsim"])
@pytest.mark.parametrize("seed", [2, 5])
def test_a_run_that_never_rejoined_has_no_rejoin_error(dynamics: str, seed: int) -> None:
    """A tower seen too late: the drift starts, the aircraft hits the tower; rejoin_error_m is
    null (before: the distance at the collision)."""
    text = (
        HEAD.format(seed=seed, dynamics=dynamics, duration=60.0)
        + """
[path]
waypoints_m = [[0.0, 0.0], [1500.0, 0.0]]
alt_msl_m = 100.0
[[sensors]]
kind = "laser"
rate_hz = 50.0
max_range_m = 60.0
[avoidance]
strategy = "adapted_path"
[[obstacles]]
kind = "cylinder"
id = 1
centre_en_m = [300.0, 0.0]
radius_m = 15.0
height_m = 300.0
"""
    )
    result = run_scenario(loaded(text)).to_json()
    assert result["outcome"] == "collision"
    assert result["manoeuvres"], "the drift must have started for the test to mean anything"
    assert result["rejoin_error_m"] is None
