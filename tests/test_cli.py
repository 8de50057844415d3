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
