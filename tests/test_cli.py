"""The command line as a user meets it: exit codes, one-line errors, nothing written."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def sna(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "sna", *args], cwd=cwd, capture_output=True, text=True, timeout=600
    )


def test_validate_accepts_the_shipped_scenarios(tmp_path: Path) -> None:
    files = sorted(str(p) for p in (REPO / "scenarios").rglob("*.toml"))
    done = sna("validate", *files, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.count(": ok") == len(files)


def test_validate_reports_each_problem_on_one_line_with_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(
        (REPO / "scenarios" / "demo.toml")
        .read_text()
        .replace("payload_kg = 0.5", "payload_kg = 1.5\ncolour = 'red'")
    )
    done = sna("validate", str(bad), cwd=tmp_path)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert sorted(lines) == [
        f"sna: error: {bad}: aircraft.colour: unknown key",
        f"sna: error: {bad}: aircraft.payload_kg: must be between 0 and 1, got 1.5",
    ]
    assert "Traceback" not in done.stderr


def test_run_with_a_bad_scenario_writes_nothing(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("schema_version = 1\nname = 'x'\n")
    done = sna("run", str(bad), "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.startswith(f"sna: error: {bad}: ")
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "out").exists()
    assert not (tmp_path / "logs").exists()


def test_run_with_a_missing_file_is_one_line_and_exit_2(tmp_path: Path) -> None:
    done = sna("run", "nope.toml", cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr == "sna: error: nope.toml: no such file\n"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--seed", "-3"), "argument --seed: must be >= 0, got -3"),
        (("--duration", "nan"), "argument --duration: must be a finite number > 0, got nan"),
    ],
)
def test_bad_options_exit_2(tmp_path: Path, args: tuple[str, ...], message: str) -> None:
    done = sna("run", str(REPO / "scenarios" / "demo.toml"), *args, cwd=tmp_path)
    assert done.returncode == 2
    assert message in done.stderr
    assert not (tmp_path / "logs").exists()


def test_schema_prints_a_json_schema(tmp_path: Path) -> None:
    done = sna("schema", cwd=tmp_path)
    assert done.returncode == 0
    schema = json.loads(done.stdout)
    assert schema["title"] == "sna scenario"
    assert "initial" in schema["properties"]


def _demo_with(tmp_path: Path, extra: str, replace: tuple[str, str] | None = None) -> Path:
    text = (REPO / "scenarios" / "demo.toml").read_text()
    if replace is not None:
        assert replace[0] in text
        text = text.replace(*replace)
    path = tmp_path / "case.toml"
    path.write_text(text + "\n" + extra)
    return path


def _refused(tmp_path: Path, scenario: Path) -> str:
    done = sna("run", str(scenario), "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert done.returncode == 2, done.stdout + done.stderr
    assert "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert not (tmp_path / "out").exists()
    return done.stderr


def test_a_corrupt_aircraft_file_is_one_line_exit_2_naming_it(tmp_path: Path) -> None:
    import shutil

    root = tmp_path / "planes"
    shutil.copytree(REPO / "aircraft" / "p200", root / "p200")
    xml = root / "p200" / "p200.xml"
    xml.write_text(xml.read_text()[:5000])  # cut in the middle of an element
    scenario = _demo_with(
        tmp_path,
        "",
        ("[aircraft]\npayload_kg = 0.5", '[aircraft]\npayload_kg = 0.5\nroot = "planes"'),
    )
    assert "p200.xml" in _refused(tmp_path, scenario)


def test_a_missing_aircraft_folder_is_one_line_exit_2(tmp_path: Path) -> None:
    scenario = _demo_with(
        tmp_path,
        "",
        ("[aircraft]\npayload_kg = 0.5", '[aircraft]\npayload_kg = 0.5\nroot = "nowhere"'),
    )
    assert "nowhere" in _refused(tmp_path, scenario)


TERRAIN = """
[terrain]
source = "file"
file = "heights.npy"
cell_m = 10.0
origin_en_m = [-100.0, -100.0]
"""


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (None, "heights.npy"),
        ("int", "dtype"),
        ("nan", "NaN"),
    ],
)
def test_bad_terrain_files_are_one_line_exit_2(
    tmp_path: Path, content: str | None, expected: str
) -> None:
    import numpy as np

    heights = np.zeros((40, 160))
    if content == "int":
        np.save(tmp_path / "heights.npy", heights.astype(np.int32))
    elif content == "nan":
        heights[3, 4] = np.nan
        np.save(tmp_path / "heights.npy", heights)
    message = _refused(tmp_path, _demo_with(tmp_path, TERRAIN))
    assert "terrain.file" in message and expected in message


def test_an_obstacle_outside_the_terrain_grid_is_refused(tmp_path: Path) -> None:
    import numpy as np

    np.save(tmp_path / "heights.npy", np.zeros((40, 160)))
    tower = (
        '\n[[obstacles]]\nkind = "cylinder"\nid = 1\ncentre_en_m = [5000.0, 0.0]\n'
        "radius_m = 5.0\nheight_m = 100.0\n"
    )
    message = _refused(tmp_path, _demo_with(tmp_path, TERRAIN + tower))
    assert "obstacles[0]" in message and "outside the terrain grid" in message


def test_a_sensor_rate_outside_10_to_200_hz_is_refused(tmp_path: Path) -> None:
    message = _refused(tmp_path, _demo_with(tmp_path, "[sensor]\nrate_hz = 250.0\n"))
    assert "sensor.rate_hz: must be between 10 and 200, got 250" in message
