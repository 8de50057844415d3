"""run_campaign end to end on real processes: determinism, kill and resume, bad input."""

from __future__ import annotations

import functools
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from campaign_tasks import (
    JOB_RUNS,
    JOB_SCENARIO_TEXT,
    JOB_STRATEGIES,
    alive,
    campaign,
    job_spec,
    logging_task,
    pids,
    seeded_task,
    traced_task,
    wait_until,
)

from sna.campaign import (
    CampaignSpec,
    Uniform,
    campaign_task,
    rows_without_wall_clock,
    run_seed,
)
from sna.errors import CampaignError

HERE = Path(__file__).resolve().parent


def snapshot(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def test_one_and_two_workers_give_identical_rows_and_summary(reference_campaign, tmp_path) -> None:
    two = campaign(tmp_path / "two", workers=2)
    assert len(two.rows) == JOB_RUNS * len(JOB_STRATEGIES)
    assert rows_without_wall_clock(two.rows) == rows_without_wall_clock(reference_campaign.rows)
    assert (tmp_path / "two" / "summary.json").read_bytes() == (
        reference_campaign.out_dir / "summary.json"
    ).read_bytes()
    lines = (tmp_path / "two" / "results.jsonl").read_text().splitlines()
    assert len(lines) == len(two.rows)


def test_every_strategy_flies_the_same_sampled_world(reference_campaign) -> None:
    spec = job_spec()
    for index in range(JOB_RUNS):
        rows = [r for r in reference_campaign.rows if r["index"] == index]
        assert sorted(r["strategy"] for r in rows) == sorted(JOB_STRATEGIES)
        task = campaign_task(spec, index, "none")  # what `sna run --campaign-run i` rebuilds
        for row in rows:
            assert row["seed"] == task.seed == run_seed(spec.seed, index)
            assert row["overrides"] == task.overrides == spec.sample_overrides(task.seed)
    seeds = {r["seed"] for r in reference_campaign.rows}
    assert len(seeds) == JOB_RUNS


def test_rows_carry_the_documented_fields(reference_campaign) -> None:
    row = reference_campaign.rows[0]
    machinery = {"index", "seed", "strategy", "overrides", "attempts", "error", "wall_s"}
    assert machinery <= set(row)
    assert {"outcome", "min_separation_m", "detection_range_m"} <= set(row)
    assert row["error"] is None and row["attempts"] == 1 and row["wall_s"] >= 0
    text = (reference_campaign.out_dir / "results.jsonl").read_text()
    stored = [json.loads(line) for line in text.splitlines()]
    assert sorted(stored, key=lambda r: (r["index"], r["strategy"])) == list(
        reference_campaign.rows
    )


def test_report_files_are_written(reference_campaign) -> None:
    folder = reference_campaign.out_dir
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["complete"] and summary["rows"] == JOB_RUNS * len(JOB_STRATEGIES)
    for strategy in JOB_STRATEGIES:
        rates = summary["outcome_rates"][strategy]
        assert sum(r["count"] for r in rates.values()) == JOB_RUNS
        for rate in rates.values():
            assert 0.0 <= rate["low"] <= rate["rate"] <= rate["high"] <= 1.0
    detection = summary["fields"]["detection_range_m"]["none"]
    assert detection["missing"] == sum(1 for i in range(JOB_RUNS) if i % 3 == 0)
    report = (folder / "report.md").read_text()
    assert "Wilson" in report and "plots/outcome_rates.png" in report
    for name in ("outcome_rates", "min_separation_m", "detection_range_m", "extra_path_length_m"):
        png = folder / "plots" / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_errors_are_rows_with_their_message_and_in_the_report(tmp_path: Path) -> None:
    run_fn = functools.partial(
        traced_task, str(tmp_path / "trace"), {2: "raise", 5: "sigkill"}, 0.0
    )
    (tmp_path / "trace").mkdir()
    result = campaign(tmp_path / "out", run_fn, runs=6, strategies=("none",))
    errors = {r["index"]: r for r in result.rows if r["outcome"] == "error"}
    assert set(errors) == {2, 5}
    assert errors[2]["error"] == "ValueError: boom in run 2" and errors[2]["attempts"] == 2
    assert errors[5]["error"] == "worker process died: killed by SIGKILL"
    assert result.errors == 2 and result.summary["errors"] == 2
    report = (tmp_path / "out" / "report.md").read_text()
    assert "boom in run 2" in report and "SIGKILL" in report


def test_killed_campaign_resumes_to_the_uninterrupted_result(
    reference_campaign, tmp_path: Path
) -> None:
    out, trace = tmp_path / "out", tmp_path / "trace"
    trace.mkdir()
    results = out / "results.jsonl"
    job = subprocess.Popen(
        [sys.executable, str(HERE / "campaign_job.py"), str(out), str(trace)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        assert wait_until(
            lambda: results.exists() and len(results.read_bytes().splitlines()) >= 4, 60.0, 0.01
        ), "the campaign wrote no rows"
    finally:
        os.kill(job.pid, signal.SIGKILL)  # the campaign process only, not its workers
        job.wait(timeout=30)
    workers = pids(trace)
    assert workers
    for pid in workers:  # its workers die with it (PR_SET_PDEATHSIG), no orphans
        assert wait_until(lambda pid=pid: not alive(pid), 10.0), f"orphan worker {pid}"
    before = results.read_bytes()
    written = len(before.splitlines())
    assert 4 <= written < JOB_RUNS * len(JOB_STRATEGIES), "killed too late to test resuming"
    with results.open("ab") as handle:  # as if the kill had torn the last line
        handle.write(b'{"index": 11, "strat')

    resumed = campaign(out, seeded_task, resume=True)

    assert resumed.resumed_rows == written
    assert resumed.new_rows == JOB_RUNS * len(JOB_STRATEGIES) - written
    assert rows_without_wall_clock(resumed.rows) == rows_without_wall_clock(reference_campaign.rows)
    after = results.read_bytes()
    assert after.startswith(before), "resume rewrote finished rows"
    assert len(after.splitlines()) == JOB_RUNS * len(JOB_STRATEGIES)
    assert (out / "results.jsonl.torn").read_bytes() == b'{"index": 11, "strat\n'
    assert (out / "summary.json").read_bytes() == (
        reference_campaign.out_dir / "summary.json"
    ).read_bytes()
    # resuming a finished campaign runs nothing and changes no row
    again = campaign(out, seeded_task, resume=True)
    assert again.new_rows == 0 and results.read_bytes() == after


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"scenario_text": JOB_SCENARIO_TEXT + "# edited\n"}, "scenario text differs"),
        ({"spec": CampaignSpec(job_spec().parameters, seed=1)}, "campaign seed 2026 there, 1 here"),
        ({"runs": JOB_RUNS + 1}, "number of runs 12 there, 13 here"),
        ({"strategies": ("none",)}, "strategies careful,none there, none here"),
        (
            {"spec": CampaignSpec({"gap_m": Uniform(0.0, 5.0)}, seed=2026)},
            "campaign parameters differ",
        ),
        (  # an edited aircraft or data file, or another library version (sna campaign's)
            {"inputs_sha256": "0" * 64},
            "aircraft files, data files or library versions differ",
        ),
    ],
)
def test_resume_into_a_foreign_folder_is_refused_and_changes_nothing(
    reference_campaign, tmp_path: Path, change, message
) -> None:
    folder = tmp_path / "copy"
    folder.mkdir()
    for name, data in snapshot(reference_campaign.out_dir).items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(data)
    before = snapshot(folder)
    with pytest.raises(CampaignError, match="belongs to another campaign") as error:
        campaign(folder, resume=True, **change)
    assert message in str(error.value)
    assert snapshot(folder) == before


def test_an_existing_campaign_needs_resume_and_a_strange_folder_is_refused(
    reference_campaign, tmp_path: Path
) -> None:
    before = snapshot(reference_campaign.out_dir)
    with pytest.raises(CampaignError, match="pass --resume"):
        campaign(reference_campaign.out_dir, resume=False)
    assert snapshot(reference_campaign.out_dir) == before
    strange = tmp_path / "strange"
    strange.mkdir()
    (strange / "results.jsonl").write_text("my own notes\n")
    with pytest.raises(CampaignError, match=r"no campaign\.json"):
        campaign(strange, resume=True)
    assert (strange / "results.jsonl").read_text() == "my own notes\n"
    assert sorted(p.name for p in strange.iterdir()) == ["results.jsonl"]


def test_bad_campaign_input_is_refused_before_anything_is_written(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with pytest.raises(CampaignError, match="--runs must be an integer >= 1, got 0"):
        campaign(out, runs=0)
    with pytest.raises(CampaignError, match="listed twice"):
        campaign(out, strategies=("a", "a"))
    with pytest.raises(CampaignError, match="at least one strategy"):
        campaign(out, strategies=())
    with pytest.raises(CampaignError, match="picklable"):
        campaign(out, run_fn=lambda task: {"outcome": "x"})
    with pytest.raises(CampaignError, match="--workers"):
        campaign(out, workers=0)
    assert not out.exists()


def test_keep_logs_hands_each_run_its_log_path(tmp_path: Path) -> None:
    kept = campaign(tmp_path / "kept", logging_task, runs=3, keep_logs=True)
    logs = sorted(p.name for p in (tmp_path / "kept" / "logs").iterdir())
    assert logs == sorted(f"run-{i:05d}-{s}.mcap" for i in range(3) for s in JOB_STRATEGIES)
    row = kept.rows[0]
    assert (tmp_path / "kept" / "logs" / "run-00000-careful.mcap").read_text() == (
        f"0 careful {row['seed']}\n"
    )
    campaign(tmp_path / "plain", logging_task, runs=3)
    assert not (tmp_path / "plain" / "logs").exists()


def test_a_second_process_cannot_use_a_folder_in_use(tmp_path: Path) -> None:
    out, trace = tmp_path / "out", tmp_path / "trace"
    trace.mkdir()
    job = subprocess.Popen(
        [sys.executable, str(HERE / "campaign_job.py"), str(out), str(trace)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        assert wait_until(lambda: (out / "results.jsonl").exists(), 60.0, 0.01)
        with pytest.raises(CampaignError, match="in use by another campaign process"):
            campaign(out, resume=True)
    finally:
        job.kill()
        job.wait(timeout=30)
        for pid in pids(trace):
            wait_until(lambda pid=pid: not alive(pid), 10.0)
    assert len(campaign(out, resume=True).rows) == JOB_RUNS * len(JOB_STRATEGIES)
