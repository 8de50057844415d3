"""Logs of real runs: both readers, byte identity, a real SIGKILL mid-flight, inspect/plot."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sna.scenario import LoadedScenario, load_scenario, parse_scenario
from sna.sim import run_scenario
from sna.telemetry.mcap_log import read_messages, scan_log

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((REPO / "scenarios").glob("*.toml"))
NodeCheck = Callable[..., dict[str, Any]]


def assert_foxglove_reads(node_check: NodeCheck, *logs: Path) -> None:
    """Every log a test writes is read by Foxglove's TypeScript reader with no decode error."""
    for log in logs:
        report = node_check(log)
        assert report["returncode"] == 0 and report["decode_errors"] == 0, (log, report)


def _sna(*args: str, cwd: Path, **kwargs: Any) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "sna", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
        **kwargs,
    )


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.name)
def test_every_shipped_scenario_logs_what_both_readers_decode(
    path: Path, tmp_path: Path, node_check: NodeCheck
) -> None:
    log = tmp_path / "run.mcap"
    run_scenario(load_scenario(path), duration_s=6.0, log_path=log)
    assert log.exists() and not log.with_name("run.mcap.part").exists()
    scan = scan_log(log)
    assert scan.complete
    decoded = sum(1 for _ in read_messages(log))
    assert decoded == sum(c.count for c in scan.channels) > 100
    for mode in (False, True):
        report = node_check(log, stream=mode)
        assert report["returncode"] == 0, report
        assert report["decode_errors"] == 0, report


def _long_scenario(tmp_path: Path) -> Path:
    """A 10 km straight leg: minutes of simulated flight, seconds of wall time."""
    text = (REPO / "scenarios" / "demo.toml").read_text()
    text = text.replace("duration_s = 60.0", "duration_s = 500.0")
    text = text.replace("[1000.0, 100.0]]", "[10100.0, 100.0]]")
    path = tmp_path / "long.toml"
    path.write_text(text)
    parse_scenario(text)  # still valid
    return path


def test_a_run_killed_with_sigkill_leaves_a_readable_log_that_recovers(
    tmp_path: Path, node_check: NodeCheck
) -> None:
    scenario = _long_scenario(tmp_path)
    complete_dir, killed_dir = tmp_path / "complete", tmp_path / "killed"
    done = _sna("run", str(scenario), "--out", str(complete_dir), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    complete = complete_dir / "run.mcap"
    assert_foxglove_reads(node_check, complete)

    child = subprocess.Popen(
        [sys.executable, "-m", "sna", "run", str(scenario), "--out", str(killed_dir)],
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    part = killed_dir / "run.mcap.part"
    deadline = time.monotonic() + 120.0
    while time.monotonic() < deadline and (not part.exists() or part.stat().st_size < 200_000):
        time.sleep(0.05)
    os.kill(child.pid, signal.SIGKILL)
    child.wait(timeout=30)
    assert child.returncode == -signal.SIGKILL
    assert part.exists() and not (killed_dir / "run.mcap").exists()  # unfinished = .part
    assert not (killed_dir / "result.json").exists()

    # Streaming reads everything flushed: whole simulated seconds of the same flight.
    schemas = sorted({c.schema_name for c in scan_log(complete).channels})
    broken = scan_log(part, collect=schemas)
    assert not broken.complete
    killed = [(m.topic, m.log_time_ns, m.data) for m in broken.collected]
    last_ns = max(t for _, t, _ in killed)
    full = [(m.topic, m.log_time_ns, m.data) for m in read_messages(complete)]
    prefix = [m for m in full if m[1] <= last_ns]
    assert sorted(killed) == sorted(prefix)
    assert last_ns - min(t for _, t, _ in full) > 2e9  # several simulated seconds survived

    inspected = _sna("inspect", str(part), cwd=tmp_path)
    assert inspected.returncode == 2
    assert "--recover" in inspected.stderr and len(inspected.stderr.strip().splitlines()) == 1

    fixed = tmp_path / "fixed.mcap"
    recovered = _sna("inspect", "--recover", str(part), str(fixed), cwd=tmp_path)
    assert recovered.returncode == 0, recovered.stderr
    assert scan_log(fixed).complete
    assert sorted((m.topic, m.log_time_ns, m.data) for m in read_messages(fixed)) == sorted(killed)
    report = node_check(fixed)
    assert report["returncode"] == 0 and report["decode_errors"] == 0, report


def test_inspect_and_plot_a_finished_run(tmp_path: Path, node_check: NodeCheck) -> None:
    out = tmp_path / "run"
    done = _sna(
        "run", str(REPO / "scenarios" / "forest_ridge.toml"), "--out", str(out), cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    assert_foxglove_reads(node_check, out / "run.mcap")
    inspected = _sna("inspect", str(out / "run.mcap"), cwd=tmp_path)
    assert inspected.returncode == 0, inspected.stderr
    for word in ("/aircraft/state", "/laser/range", "/scene/obstacles", "reached_goal"):
        assert word in inspected.stdout
    plotted = _sna("plot", str(out), cwd=tmp_path)
    assert plotted.returncode == 0, plotted.stderr
    png = (out / "plot.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 20_000


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (None, "no such file"),
        (b"", "empty"),
        (b"not an mcap file at all", "not an MCAP"),
    ],
)
def test_inspect_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, content: bytes | None, expected: str
) -> None:
    log = tmp_path / "x.mcap"
    if content is not None:
        log.write_bytes(content)
    done = _sna("inspect", str(log), cwd=tmp_path)
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1
    assert expected.lower() in done.stderr.lower()
    assert "Traceback" not in done.stderr


def test_plot_of_a_folder_without_a_log_is_an_input_error(tmp_path: Path) -> None:
    done = _sna("plot", str(tmp_path), cwd=tmp_path)
    assert done.returncode == 2
    assert "run.mcap: no such file" in done.stderr


def test_no_log_writes_no_mcap(tmp_path: Path) -> None:
    out = tmp_path / "out"
    done = _sna(
        "run", str(REPO / "scenarios" / "demo.toml"), "--out", str(out), "--no-log",
        "--duration", "3", cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert (out / "result.json").exists()
    assert not list(out.glob("*.mcap*"))


def test_the_log_does_not_change_the_flight(tmp_path: Path, node_check: NodeCheck) -> None:
    loaded: LoadedScenario = load_scenario(REPO / "scenarios" / "forest_ridge.toml")
    with_log = run_scenario(loaded, duration_s=20.0, log_path=tmp_path / "run.mcap")
    without = run_scenario(loaded, duration_s=20.0)
    assert_foxglove_reads(node_check, tmp_path / "run.mcap")
    assert with_log.to_json_text() == without.to_json_text()
    assert with_log.final_state == without.final_state


def test_another_seed_changes_the_noisy_laser_in_the_log(
    tmp_path: Path, node_check: NodeCheck
) -> None:
    loaded = load_scenario(REPO / "scenarios" / "forest_ridge.toml")
    ranges = {}
    for seed in (11, 12):
        log = tmp_path / f"run{seed}.mcap"
        run_scenario(loaded, seed=seed, duration_s=30.0, log_path=log)
        ranges[seed] = [m.decoded.range_m for m in read_messages(log, ["/laser/range"])]
        assert any(r > 0 for r in ranges[seed])
        assert_foxglove_reads(node_check, log)
    assert len(ranges[11]) == len(ranges[12])
    assert ranges[11] != ranges[12]


@pytest.mark.parametrize(("name", "seed"), [("forest", 50), ("forest", 3), ("paper_fig7", 7)])
def test_what_a_seek_must_show_is_in_every_later_message(tmp_path, name, seed):
    """Foxglove restores the last message of each topic on a seek: each /scene/detections,
    /laser/hits and /events/history message holds everything so far; the aircraft model is in
    the body frame; the danger map's free cells are transparent."""
    loaded = load_scenario(REPO / "scenarios" / f"{name}.toml")
    log = tmp_path / "run.mcap"
    result = run_scenario(loaded, seed=seed, duration_s=50.0, dynamics="kinematic", log_path=log)
    by_topic: dict[str, list[Any]] = {}
    for m in read_messages(log):
        by_topic.setdefault(m.topic, []).append(m.decoded)
    (model,) = by_topic["/scene/aircraft"]
    assert [e.frame_id for e in model.entities] == ["base_link"] and model.entities[0].cubes
    detections = by_topic.get("/scene/detections", [])
    detection_events = [e for e in by_topic["/events"] if e.name == "detection"]
    assert len(detections) == len(detection_events) == len(result.detections)
    if name == "paper_fig7":
        assert len(detections) >= 1
    for n, update in enumerate(detections, start=1):
        assert [e.id for e in update.entities] == [f"detection/{i}" for i in range(1, n + 1)]
    counts = [len(h.data) // h.point_stride for h in by_topic.get("/laser/hits", [])]
    assert counts == sorted(counts)  # only ever grows
    if name == "paper_fig7":
        assert counts[-1] > 0
    history = by_topic["/events/history"]
    # (events at the same instant may be read back in either order)
    assert sorted(len(h.events) for h in history) == list(range(1, len(history) + 1))
    assert len(history) == len(by_topic["/events"])
    state = by_topic["/aircraft/state"][-1]
    assert math.isclose(state.bank_deg, math.degrees(state.roll_rad), rel_tol=1e-6, abs_tol=1e-5)
    if name == "forest":  # free space is 0 (drawn transparent): most of the ground, not 255
        last = np.frombuffer(by_topic["/map/danger"][-1].data, dtype=np.uint8)
        assert np.mean(last == 0) > 0.5 and np.count_nonzero(last == 255) < last.size / 20
        # danger where the laser saw trees (tracked or avoided: since issue 14 a tree beside the
        # path is mapped without a detection)
        assert (np.count_nonzero(last) > 0) == bool(counts and counts[-1] > 0)
