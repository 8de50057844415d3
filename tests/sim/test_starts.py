"""Starts that cannot be, and starts trimmed for the wind (issue 14, item 8).

- The start is trimmed for the wind on both backends: ``initial.heading_deg`` is the course
  made good, the nose crabs into the wind, so the aircraft holds its path from t = 0 (before:
  8-19 m of cross-track in the first 5 s with a 4-6 m/s crosswind).
- ``sna validate`` refuses a start below the ground or the terrain, or inside an obstacle,
  in one line naming the field, exit code 2, nothing written.
- A campaign draw that samples an obstacle onto the start is recorded as ``invalid_start``
  and not flown; the other draws of the same campaign fly.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sna.campaign.flights import campaign_run, task_for_run
from sna.scenario import LoadedScenario, load_scenario, parse_scenario
from sna.sim import Outcome, run_scenario
from sna.telemetry.mcap_log import read_messages

REPO = Path(__file__).resolve().parents[2]


def straight(
    course_deg: float,
    *,
    wind_mps: float,
    wind_from_deg: float,
    airspeed_mps: float = 20.0,
    seed: int = 1,
    extra: str = "",
    alt_msl_m: float = 100.0,
) -> str:
    c = math.radians(course_deg)
    end = [round(1500.0 * math.sin(c), 3), round(1500.0 * math.cos(c), 3)]
    return f"""schema_version = 1
name = "start"
seed = {seed}
dynamics = "jsbsim"
[sim]
duration_s = 8.0
[initial]
position_m = [0.0, 0.0]
alt_msl_m = {alt_msl_m}
heading_deg = {course_deg}
airspeed_mps = {airspeed_mps}
[path]
waypoints_m = [[0.0, 0.0], {end}]
alt_msl_m = {alt_msl_m}
airspeed_mps = {airspeed_mps}
[environment]
wind_speed_mps = {wind_mps}
wind_from_deg = {wind_from_deg}
{extra}"""


def loaded_from(text: str) -> LoadedScenario:
    return LoadedScenario(parse_scenario(text, source="start.toml"), Path("start.toml"), text)


@pytest.mark.parametrize("dynamics", ["jsbsim", "kinematic"])
@pytest.mark.parametrize(
    ("course_deg", "wind_mps", "wind_from_deg", "airspeed_mps", "seed"),
    [(90.0, 5.0, 0.0, 20.0, 1), (30.0, 6.0, 300.0, 17.0, 2), (200.0, 4.0, 90.0, 24.0, 3)],
)
def test_the_start_is_trimmed_for_the_wind(
    tmp_path: Path,
    dynamics: str,
    course_deg: float,
    wind_mps: float,
    wind_from_deg: float,
    airspeed_mps: float,
    seed: int,
) -> None:
    text = straight(
        course_deg,
        wind_mps=wind_mps,
        wind_from_deg=wind_from_deg,
        airspeed_mps=airspeed_mps,
        seed=seed,
    )
    log = tmp_path / "run.mcap"
    run_scenario(loaded_from(text), dynamics=dynamics, log_path=log)
    rows = [
        (m.decoded.t_s, m.decoded.cross_track_m, m.decoded.heading_rad, m.decoded.course_rad)
        for m in read_messages(log, ["/aircraft/state"])
    ]
    t, cross, heading, course = np.array(rows).T
    first = t <= 5.0
    assert np.abs(cross[first]).max() < 1.0
    # the nose points into the wind by the wind triangle's crab angle, the track is the course
    w_from = math.radians(wind_from_deg)
    c = math.radians(course_deg)
    w_right = -wind_mps * math.sin(w_from) * math.cos(c) + wind_mps * math.cos(w_from) * math.sin(c)
    crab = -math.asin(w_right / airspeed_mps)
    assert math.degrees(abs(crab)) > 5.0  # a real crosswind in every case
    assert math.remainder(heading[0] - course[0], 2 * math.pi) == pytest.approx(crab, abs=0.01)
    assert math.remainder(course[0] - c, 2 * math.pi) == pytest.approx(0.0, abs=0.01)


def validate(tmp_path: Path, text: str) -> subprocess.CompletedProcess[str]:
    path = tmp_path / "start.toml"
    path.write_text(text)
    return subprocess.run(
        [sys.executable, "-m", "sna", "validate", str(path)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=False,
    )


RIDGE = """[terrain]
source = "ridge"
cell_m = 10.0
origin_en_m = [-500.0, -500.0]
nodes = [101, 101]
crest_point_en_m = [{x}, 0.0]
crest_heading_deg = 0.0
crest_height_m = 80.0
half_width_m = 150.0
"""


@pytest.mark.parametrize(
    ("alt_msl_m", "extra", "field"),
    [
        (-20.0, "", "initial.alt_msl_m"),  # below the ground plane
        (60.0, RIDGE.format(x=0.0), "initial.alt_msl_m"),  # inside the ridge under the start
        (70.0, RIDGE.format(x=40.0), "initial.alt_msl_m"),  # on its flank
        (
            100.0,
            '[[obstacles]]\nkind = "cylinder"\nid = 4\ncentre_en_m = [3.0, 2.0]\nradius_m = 5.0\n'
            "height_m = 150.0\n",
            "initial.position_m",
        ),
        (
            100.0,
            '[[obstacles]]\nkind = "sphere"\nid = 9\ncentre_enu_m = [0.0, 0.5, 100.5]\n'
            "radius_m = 1.2\n",
            "initial.position_m",
        ),
    ],
)
def test_sna_validate_refuses_a_start_below_the_ground_or_inside_an_obstacle(
    tmp_path: Path, alt_msl_m: float, extra: str, field: str
) -> None:
    text = straight(90.0, wind_mps=0.0, wind_from_deg=0.0, alt_msl_m=alt_msl_m, extra=extra)
    done = validate(tmp_path, text)
    assert done.returncode == 2, done
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and f"start.toml: {field}:" in lines[0], lines
    assert sorted(p.name for p in tmp_path.iterdir()) == ["start.toml"]  # nothing written
    if field == "initial.position_m":
        assert "obstacle" in lines[0]


def test_a_start_clear_of_the_ground_and_obstacles_validates(tmp_path: Path) -> None:
    text = straight(
        90.0,
        wind_mps=0.0,
        wind_from_deg=0.0,
        alt_msl_m=100.0,
        extra=RIDGE.format(x=300.0)
        + '[[obstacles]]\nkind = "cylinder"\nid = 4\ncentre_en_m = [0.0, 8.0]\nradius_m = 5.0\n'
        "height_m = 150.0\n",
    )
    assert validate(tmp_path, text).returncode == 0


@pytest.mark.parametrize("dynamics", ["kinematic", "jsbsim"])
def test_a_campaign_draw_with_an_obstacle_on_the_start_is_invalid_start(
    tmp_path: Path, dynamics: str
) -> None:
    """The intruder campaign with the intruder's start drawn around the P 200's start: the
    draws that put the sphere over the aircraft are ``invalid_start`` (not flown: zero time),
    the others fly."""
    text = (REPO / "scenarios" / "campaign_intruder.toml").read_text()
    text = text.replace('dynamics = "jsbsim"', f'dynamics = "{dynamics}"')
    text = text.replace("duration_s = 150.0", "duration_s = 3.0")
    for old, new in (
        ("low = 1200.0, high = 1500.0", "low = -4.0, high = 4.0"),
        ("low = -30.0, high = 30.0", "low = -1.0, high = 1.0"),
        ("low = 97.0, high = 103.0", "low = 99.0, high = 101.0"),
    ):
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "campaign.toml"
    path.write_text(text)
    loaded = load_scenario(path)
    outcomes = []
    for index in range(8):
        task = task_for_run(loaded, index, "none")
        fields = campaign_run(text, str(path), task)
        sphere = dict(task.overrides)
        centre = [sphere[f"obstacles[0].centre_enu_m[{i}]"] for i in range(3)]
        inside = math.dist(centre, (0.0, 0.0, 100.0)) <= 1.5 + 1.0
        assert (fields["outcome"] == Outcome.INVALID_START.value) == inside, (centre, fields)
        if inside:
            assert fields["sim_time_s"] == 0.0 and "initial.position_m" in fields["message"]
        outcomes.append(fields["outcome"])
    assert Outcome.INVALID_START.value in outcomes
    assert any(o != Outcome.INVALID_START.value for o in outcomes)
