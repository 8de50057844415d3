"""Strict scenario loading: every mistake is one line naming the file and the dotted path."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from sna.errors import InputError, ScenarioError
from sna.scenario import json_schema, load_scenario, parse_scenario

REPO = Path(__file__).resolve().parents[1]

MINIMAL = """
schema_version = 1
name = "minimal"
seed = 3
[initial]
position_m = [0.0, 0.0]
alt_msl_m = 100.0
heading_deg = 90.0
[path]
waypoints_m = [[0.0, 0.0], [500.0, 0.0]]
alt_msl_m = 100.0
"""


def _problems(text: str) -> list[str]:
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(text, source="x.toml")
    return caught.value.problems


def test_minimal_scenario_gets_documented_defaults() -> None:
    scenario = parse_scenario(MINIMAL)
    assert scenario.dynamics == "jsbsim"
    assert scenario.sim.fdm_rate_hz == 120.0
    assert scenario.aircraft.payload_kg == 0.5
    assert scenario.path.goal_radius_m == 30.0
    assert scenario.initial.heading_rad == pytest.approx(math.pi / 2)
    assert scenario.path.waypoints_m[1] == (500.0, 0.0)


def test_scenario_values_are_frozen() -> None:
    scenario = parse_scenario(MINIMAL)
    with pytest.raises(Exception, match="frozen"):
        scenario.seed = 4  # type: ignore[misc]


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (
            ("[initial]", "[aircraft]\npayload_kg = 1.5\n[initial]"),
            "x.toml: aircraft.payload_kg: must be between 0 and 1, got 1.5",
        ),
        (("seed = 3", "seed = 3\ncolour = 'red'"), "x.toml: colour: unknown key"),
        (
            ("heading_deg = 90.0", "heading_deg = 90.0\nbank_deg = 1.0"),
            "x.toml: initial.bank_deg: unknown key",
        ),
        (("seed = 3\n", ""), "x.toml: seed: missing required key"),
        (("seed = 3", "seed = 3.5"), "x.toml: seed: must be an integer, got float 3.5"),
        (("seed = 3", "seed = true"), "x.toml: seed: must be an integer, got boolean True"),
        (
            ("alt_msl_m = 100.0\nheading", "alt_msl_m = nan\nheading"),
            "x.toml: initial.alt_msl_m: must be a finite number, got nan",
        ),
        (
            ("alt_msl_m = 100.0\nheading", "alt_msl_m = inf\nheading"),
            "x.toml: initial.alt_msl_m: must be a finite number, got inf",
        ),
        (
            ("heading_deg = 90.0", "heading_deg = '90'"),
            "x.toml: initial.heading_deg: must be a number, got string '90'",
        ),
        (
            ("position_m = [0.0, 0.0]", "position_m = [0.0, 0.0, 1.0]"),
            "x.toml: initial.position_m: must be an array of 2 numbers, got 3",
        ),
        (
            ("waypoints_m = [[0.0, 0.0], [500.0, 0.0]]", "waypoints_m = [[0.0, 0.0]]"),
            "x.toml: path.waypoints_m: must have at least 2 items, got 1",
        ),
        (
            ("waypoints_m = [[0.0, 0.0], [500.0, 0.0]]", "waypoints_m = [[0.0, 0.0], [0.0, 0.5]]"),
            "x.toml: path.waypoints_m: points 0 and 1 are less than 1 m apart",
        ),
        (
            ("schema_version = 1", "schema_version = 3"),
            "x.toml: schema_version: must be one of 1 or 2, got 3",
        ),
        (
            ("seed = 3", "seed = 3\ndynamics = 'magic'"),
            "x.toml: dynamics: must be one of 'jsbsim' or 'kinematic', got 'magic'",
        ),
        (
            ("seed = 3", "seed = 3\n[sim]\nduration_s = -1.0"),
            "x.toml: sim.duration_s: must be > 0, got -1",
        ),
    ],
)
def test_each_mistake_is_one_line_naming_file_and_path(
    edit: tuple[str, str], expected: str
) -> None:
    old, new = edit
    assert old in MINIMAL
    assert _problems(MINIMAL.replace(old, new, 1)) == [expected]


def test_every_problem_is_reported_not_only_the_first() -> None:
    text = MINIMAL.replace("seed = 3", "seed = -1\nextra = 1")
    problems = _problems(text)
    assert sorted(problems) == [
        "x.toml: extra: unknown key",
        "x.toml: seed: must be >= 0, got -1",
    ]
    assert all("\n" not in line for line in problems)


def test_invalid_toml_and_missing_file_are_input_errors(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"^x\.toml: invalid TOML: "):
        parse_scenario("name = ", source="x.toml")
    missing = tmp_path / "nope.toml"
    with pytest.raises(InputError, match=r"nope\.toml: no such file"):
        load_scenario(missing)


def test_overrides_are_validated_like_file_values() -> None:
    scenario = parse_scenario(MINIMAL, overrides={"aircraft.payload_kg": 0.25})
    assert scenario.aircraft.payload_kg == 0.25
    with pytest.raises(ScenarioError, match=r"aircraft\.payload_kg: must be between 0 and 1"):
        parse_scenario(MINIMAL, overrides={"aircraft.payload_kg": 2.0})


def test_json_schema_is_strict_and_covers_the_sections() -> None:
    schema = json_schema()
    assert schema["additionalProperties"] is False
    assert {"schema_version", "seed", "initial", "path"} <= set(schema["required"])
    payload = schema["$defs"]["AircraftSection"]["properties"]["payload_kg"]
    assert (payload["minimum"], payload["maximum"]) == (0.0, 1.0)


@pytest.mark.parametrize("path", sorted((REPO / "scenarios").rglob("*.toml")), ids=str)
def test_every_shipped_scenario_validates(path: Path) -> None:
    loaded = load_scenario(path)
    assert loaded.scenario.name


@pytest.mark.parametrize(
    ("section", "value"), [("map", "1e-320"), ("map", "0.05"), ("vfh", "1e-9"), ("vfh", "0.0")]
)
def test_cells_finer_than_any_sensor_are_refused(section: str, value: str) -> None:
    """The fuzzer's case (issue 13's fuzzing, found after issue 19): ``map.cell_m = 1e-320``
    passed ``> 0`` and overflowed the occupancy grid's ray buffer at the start of the run."""
    text = MINIMAL + f"[{section}]\ncell_m = {value}\n"
    bound = 50 if section == "map" else 20
    (problem,) = _problems(text)
    assert problem.startswith(f"x.toml: {section}.cell_m: must be between 0.1 and {bound}, got ")


@pytest.mark.parametrize("value", ["2.2e-308", "1e-9", "0.25", "0.0"])
def test_a_vfh_resolution_finer_than_half_a_degree_is_refused(value: str) -> None:
    """The schema fuzzer's case (found when issue 14's terrain keys moved its derandomized
    draws): ``vfh.sector_deg = 2.2e-308`` passed ``> 0`` and overflowed the divides-360 check
    (360 / 2.2e-308 is inf) into an internal error."""
    (problem,) = _problems(MINIMAL + f"[vfh]\nsector_deg = {value}\n")
    assert problem.startswith("x.toml: vfh.sector_deg: must be between 0.5 and 30, got ")
