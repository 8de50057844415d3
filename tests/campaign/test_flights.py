"""Campaigns of real sna flights: sna campaign, exact replay of a run, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from sna.campaign.flights import campaign_definition, campaign_run, task_for_run
from sna.errors import CampaignError, ScenarioError
from sna.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]


def _sna(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "sna", *args], cwd=cwd, capture_output=True, text=True, timeout=900
    )


def _small(tmp_path: Path, name: str = "campaign_intruder.toml", **edits: str) -> Path:
    """A shipped campaign scenario, kinematic and short, so that a test campaign is quick."""
    text = (REPO / "scenarios" / name).read_text()
    text = text.replace('dynamics = "jsbsim"', 'dynamics = "kinematic"')
    text = text.replace("duration_s = 150.0", "duration_s = 60.0")
    for old, new in edits.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("name", ["campaign_forest.toml", "campaign_intruder.toml"])
def test_the_shipped_campaigns_are_well_formed(name: str) -> None:
    definition = campaign_definition(load_scenario(REPO / "scenarios" / name))
    assert definition.runs == 300
    assert set(definition.strategies) >= {"none", "adapted_path"}
    assert len(definition.spec.parameters) >= 5


def test_a_campaign_runs_every_strategy_on_the_same_worlds_and_replays_exactly(
    tmp_path: Path, node_check: Any
) -> None:
    scenario = _small(tmp_path)
    out = tmp_path / "out"
    done = _sna(
        "campaign", str(scenario), "--runs", "3", "--workers", "2", "--out", str(out),
        "--keep-logs", "--no-progress", "--strategies", "none,adapted_path", cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert sorted((r["index"], r["strategy"]) for r in rows) == [
        (i, s) for i in range(3) for s in ("adapted_path", "none")
    ]
    assert all(r["outcome"] != "error" for r in rows)
    by_index: dict[int, list[dict[str, Any]]] = {}
    for row in rows:
        by_index.setdefault(row["index"], []).append(row)
    for pair in by_index.values():  # common random numbers
        assert pair[0]["seed"] == pair[1]["seed"] and pair[0]["overrides"] == pair[1]["overrides"]
    assert len({r["seed"] for r in rows}) == 3
    summary = json.loads((out / "summary.json").read_text())
    assert summary and (out / "report.md").read_text().startswith("# Campaign")

    replay = tmp_path / "replay"
    done = _sna(
        "run", str(scenario), "--campaign-run", "2", "--strategy", "adapted_path",
        "--out", str(replay), cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    result = json.loads((replay / "result.json").read_text())
    row = next(r for r in rows if r["index"] == 2 and r["strategy"] == "adapted_path")
    assert all(row[k] == v for k, v in result.items() if k in row), "the replay differs"
    kept = out / "logs" / "run-00002-adapted_path.mcap"
    assert kept.read_bytes() == (replay / "run.mcap").read_bytes()  # log included
    logs = sorted((out / "logs").glob("*.mcap"))
    assert len(logs) == 6
    for log in logs:  # every log the campaign wrote opens in Foxglove's reader
        report = node_check(log)
        assert report["returncode"] == 0 and report["decode_errors"] == 0, (log, report)


def test_the_run_function_is_deterministic_per_task(tmp_path: Path) -> None:
    scenario = _small(tmp_path)
    loaded = load_scenario(scenario)
    task = task_for_run(loaded, 4, "none")
    first = campaign_run(loaded.text, str(scenario), task)
    again = campaign_run(loaded.text, str(scenario), task_for_run(loaded, 4, "none"))
    other = campaign_run(loaded.text, str(scenario), task_for_run(loaded, 5, "none"))
    assert first == again
    assert first != other


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            ('"environment.wind_speed_mps" = {', '"environment.wind_speeed_mps" = {'),
            "environment.wind_speeed_mps: unknown key",
        ),
        (
            ("low = -18.0, high = -8.0", "low = -8.0, high = -18.0"),
            "low",
        ),
        (('strategies = ["none", "adapted_path",', 'strategies = ["none", "magic",'), "magic"),
    ],
)
def test_bad_campaign_definitions_are_one_line_and_exit_2(
    tmp_path: Path, edit: tuple[str, str], message: str
) -> None:
    scenario = _small(tmp_path, **{edit[0]: edit[1]})
    out = tmp_path / "out"
    done = _sna("campaign", str(scenario), "--runs", "2", "--out", str(out), cwd=tmp_path)
    assert done.returncode == 2, done.stdout + done.stderr
    assert message in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_campaign_run_needs_a_campaign_section(tmp_path: Path) -> None:
    with pytest.raises(CampaignError, match=r"no \[campaign\] section"):
        task_for_run(load_scenario(REPO / "scenarios" / "demo.toml"), 0, None)
    done = _sna("run", str(REPO / "scenarios" / "demo.toml"), "--campaign-run", "0", cwd=tmp_path)
    assert done.returncode == 2 and "no [campaign] section" in done.stderr


def test_unknown_strategy_on_the_command_line(tmp_path: Path) -> None:
    scenario = _small(tmp_path)
    done = _sna("campaign", str(scenario), "--runs", "1", "--strategies", "none,bogus",
                "--out", str(tmp_path / "o"), cwd=tmp_path)  # fmt: skip
    assert done.returncode == 2 and "bogus" in done.stderr
    with pytest.raises(ScenarioError):
        load_scenario(_small(tmp_path, **{"seed = 2027": "seed = -1"}))


def test_a_campaign_runs_log_records_its_overrides_and_plots_its_own_world(tmp_path: Path) -> None:
    from sna.plots import read_run_track

    scenario = _small(tmp_path, "campaign_forest.toml")
    out = tmp_path / "run"
    done = _sna(
        "run", str(scenario), "--campaign-run", "1", "--strategy", "none", "--out", str(out),
        cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    track = read_run_track(out / "run.mcap")
    overrides = dict(track.scenario_overrides)
    task = task_for_run(load_scenario(scenario), 1, "none")
    assert overrides == {**task.overrides, "avoidance.strategy": "none"}
    assert _sna("plot", str(out), cwd=tmp_path).returncode == 0
