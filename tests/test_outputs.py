"""Run folders (sna/outputs.py): a folder holds one run, its files are created exclusively and
never through a link, a result and its log carry the same run identity, a failed run leaves the
folder as it found it. Real runs of the demo through ``sna run`` (kinematic, a few seconds)."""

from __future__ import annotations

import contextlib
import fcntl
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sna.cli import main
from sna.errors import OutputError
from sna.outputs import LOCK_NAME, create_exclusive, run_identity, write_atomic
from sna.telemetry.mcap_log import read_run_metadata, scan_log

REPO = Path(__file__).resolve().parents[1]
DEMO = (REPO / "scenarios" / "demo.toml").read_text().replace('"jsbsim"', '"kinematic"')


def cli(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


def scenario(tmp_path: Path, seed: int = 7, name: str = "demo.toml") -> Path:
    path = tmp_path / name
    path.write_text(DEMO.replace("seed = 7", f"seed = {seed}"))
    return path


def run(path: Path, out: Path, *extra: str) -> tuple[int, str, str]:
    return cli("run", str(path), "--out", str(out), "--duration", "2", *extra)


def ids(out: Path) -> tuple[str, str]:
    """(result.json's run_id, the log's), after checking the log's outcome record agrees."""
    result = json.loads((out / "result.json").read_text())["run_id"]
    metadata = dict(scan_log(out / "run.mcap").metadata)
    assert dict(metadata["sna.outcome"])["run_id"] == result  # the outcome record's copy too
    return result, read_run_metadata(out / "run.mcap")["run_id"]


@pytest.fixture
def victim(tmp_path: Path) -> Path:
    """A file outside every output folder that a planted link points to."""
    path = tmp_path / "precious.txt"
    path.write_text("precious\n")
    return path


# --- 3. links and temporary files ----------------------------------------------------------


@pytest.mark.parametrize(
    "name", ["run.mcap.part", "result.json.part", "run.mcap", "result.json", "plot.png"]
)
def test_a_link_planted_in_the_folder_is_never_written_through(
    tmp_path: Path, victim: Path, name: str
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / name).symlink_to(victim)
    code, _, err = run(scenario(tmp_path), out)
    assert code == 2 and "pass --force" in err and name in err  # not this run's: refused
    code, stdout, err = run(scenario(tmp_path), out, "--force")
    assert code == 0, err
    assert victim.read_text() == "precious\n"
    assert (out / "previous" / name).is_symlink()  # moved aside as a link, not followed
    for final in ("run.mcap", "result.json"):
        assert (out / final).is_file() and not (out / final).is_symlink()
    assert f"moved {name} of another run to {out / 'previous'}/" in stdout


def test_sna_plot_replaces_a_planted_plot_link_instead_of_writing_through_it(
    tmp_path: Path, victim: Path
) -> None:
    out = tmp_path / "out"
    assert run(scenario(tmp_path), out)[0] == 0
    (out / "plot.png").symlink_to(victim)
    (out / "plot.png.part").symlink_to(victim)
    assert cli("plot", str(out))[0] == 0
    assert victim.read_text() == "precious\n"
    assert not (out / "plot.png").is_symlink()
    assert (out / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("planted", ["link", "stale file"])
def test_temporary_files_are_created_exclusively(
    tmp_path: Path, victim: Path, planted: str
) -> None:
    final = tmp_path / "x.json"
    part = tmp_path / "x.json.part"
    if planted == "link":
        part.symlink_to(victim)
    else:
        part.write_text("half a file of a killed writer")
    write_atomic(final, "{}\n")
    assert final.read_text() == "{}\n" and not part.exists() and not part.is_symlink()
    assert victim.read_text() == "precious\n"
    final.unlink()
    final.symlink_to(victim)  # the final name a link: the rename replaces the link
    write_atomic(final, "new\n")
    assert not final.is_symlink() and final.read_text() == "new\n"
    assert victim.read_text() == "precious\n"
    os.close(create_exclusive(tmp_path / "fresh"))
    (tmp_path / "dir.part").mkdir()
    with pytest.raises(OutputError, match="a folder is in the way"):
        write_atomic(tmp_path / "dir", "x")


def test_recover_never_writes_through_a_planted_link(tmp_path: Path, victim: Path) -> None:
    out = tmp_path / "out"
    assert run(scenario(tmp_path), out)[0] == 0
    broken = tmp_path / "broken.mcap"
    data = (out / "run.mcap").read_bytes()
    broken.write_bytes(data[: len(data) // 2])
    (tmp_path / "fixed.mcap.part").symlink_to(victim)
    code, _, err = cli("inspect", "--recover", str(broken), str(tmp_path / "fixed.mcap"))
    assert code == 0, err
    assert victim.read_text() == "precious\n"
    assert (tmp_path / "fixed.mcap").is_file() and not (tmp_path / "fixed.mcap.part").exists()


# --- 4. a folder holds one run ---------------------------------------------------------------


def test_a_result_and_its_log_carry_the_same_deterministic_run_identity(tmp_path: Path) -> None:
    path = scenario(tmp_path)
    assert run(path, tmp_path / "a")[0] == 0
    assert run(path, tmp_path / "b")[0] == 0
    first, second = ids(tmp_path / "a"), ids(tmp_path / "b")
    assert first[0] == first[1] == second[0] == second[1]
    assert len(first[0]) == 64 and int(first[0], 16) >= 0
    assert (tmp_path / "a" / "result.json").read_bytes() == (
        tmp_path / "b" / "result.json"
    ).read_bytes()
    for extra in (("--seed", "8"), ("--dynamics", "jsbsim")):
        assert run(path, tmp_path / extra[1], *extra)[0] == 0
        assert ids(tmp_path / extra[1])[0] not in (first[0],)
        assert len(set(ids(tmp_path / extra[1]))) == 1


def test_the_identity_covers_text_overrides_seed_dynamics_duration_versions_and_inputs() -> None:
    base = ("text", (("a.b", 1.0),), 7, "jsbsim", 60.0, {"sna": "1"}, "ab")
    reference = run_identity(*base)
    assert reference == run_identity(*base)
    changes = ["text ", (("a.b", 1.5),), 8, "kinematic", 60.5, {"sna": "2"}, "ac"]
    for k, changed in enumerate(changes):
        variant = list(base)
        variant[k] = changed
        assert run_identity(*variant) != reference, k


def test_the_identity_changes_with_the_aircraft_files_and_the_named_data_files(
    tmp_path: Path,
) -> None:
    """The same scenario text flown with an edited aircraft folder or obstacle matrix is another
    run: its run_id differs (a campaign resumed after such an edit is refused, see
    tests/campaign/test_runner.py); the aircraft's scripts and notes do not count."""
    import shutil

    import numpy as np

    from sna.scenario import load_scenario
    from sna.sim.build import input_files_sha256

    repo = Path(__file__).resolve().parents[1]
    shutil.copytree(repo / "aircraft" / "p200", tmp_path / "fleet" / "p200")
    np.save(tmp_path / "known.npy", np.zeros((4, 4), dtype=bool))
    path = tmp_path / "s.toml"
    path.write_text(
        """schema_version = 1
name = "inputs"
seed = 1
[initial]
position_m = [0.0, 0.0]
alt_msl_m = 100.0
heading_deg = 90.0
airspeed_mps = 20.0
[path]
waypoints_m = [[0.0, 0.0], [500.0, 0.0]]
alt_msl_m = 100.0
[aircraft]
root = "fleet"
[map]
obstacle_matrix = "known.npy"
"""
    )
    first = input_files_sha256(load_scenario(path))
    assert first == input_files_sha256(load_scenario(path))
    gains = tmp_path / "fleet" / "p200" / "autopilot_gains.json"
    seen = {first}
    for edit in (
        lambda: (tmp_path / "fleet" / "p200" / "README.md").write_text("notes"),
        lambda: gains.write_text(gains.read_text() + " "),
        lambda: np.save(tmp_path / "known.npy", np.ones((4, 4), dtype=bool)),
    ):
        edit()
        seen.add(input_files_sha256(load_scenario(path)))
    assert len(seen) == 3  # the README did not count; the gains file and the matrix did


def test_another_runs_outputs_are_refused_then_moved_aside_with_force(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert run(scenario(tmp_path, seed=7), out)[0] == 0
    old = ids(out)
    code, _, err = run(scenario(tmp_path, seed=9), out)
    assert code == 2
    assert err.strip() == (
        f"sna: error: {out}: holds result.json and run.mcap of another run (other run_id); pass "
        f"--force to move result.json, run.mcap to {out / 'previous'}/ (replacing what is "
        "there), or choose another --out"
    )
    assert ids(out) == old  # nothing changed
    code, _, err = run(scenario(tmp_path, seed=9), out, "--force")
    assert code == 0, err
    assert ids(out)[0] == ids(out)[1] != old[0]
    assert ids(out / "previous") == old
    assert run(scenario(tmp_path, seed=9), out)[0] == 0  # the same run again: no --force needed


def test_no_log_beside_another_runs_log_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert run(scenario(tmp_path, seed=7), out)[0] == 0
    code, _, err = run(scenario(tmp_path, seed=9), out, "--no-log")
    assert code == 2 and "of another run" in err
    code, _, err = run(scenario(tmp_path, seed=9), out, "--no-log", "--force")
    assert code == 0 and not (out / "run.mcap").exists()
    assert sorted(p.name for p in out.iterdir()) == ["previous", "result.json"]


def test_plot_and_inspect_refuse_a_result_and_a_log_of_different_runs(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    assert run(scenario(tmp_path, seed=7), a)[0] == 0
    assert run(scenario(tmp_path, seed=9), b)[0] == 0
    shutil.copy(b / "run.mcap", a / "run.mcap")  # a stale log beside another result
    for command in (("plot", str(a)), ("inspect", str(a / "run.mcap"))):
        code, _, err = cli(*command)
        assert code == 2, err
        assert err.startswith(f"sna: error: {a / 'run.mcap'}: comes from another run than")
    assert not (a / "plot.png").exists()
    assert cli("plot", str(b))[0] == 0 and cli("inspect", str(b / "run.mcap"))[0] == 0


def test_a_folder_in_use_is_refused_naming_its_holder(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.write(fd, b"4242\n")
        code, _, err = run(scenario(tmp_path), out)
        assert code == 2
        assert f"{out}: in use by another sna run (pid 4242, lock {out / LOCK_NAME})" in err
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]
    finally:
        os.close(fd)
    assert run(scenario(tmp_path), out)[0] == 0  # a lock file nobody holds is no lock
    assert sorted(p.name for p in out.iterdir()) == ["result.json", "run.mcap"]


def test_a_killed_run_leaves_no_stale_result_beside_its_part(tmp_path: Path) -> None:
    """Two real processes: the second is refused while the first writes; the first is killed;
    the next run does not mix with what the killed one left (its .part), unless forced."""
    out = tmp_path / "out"
    path = scenario(tmp_path)
    assert run(path, out)[0] == 0  # a complete earlier run
    far = tmp_path / "far.toml"  # a goal 100 km away: the run goes on until it is killed
    far.write_text(DEMO.replace("[1000.0, 100.0]]", "[100000.0, 100.0]]"))
    slow = subprocess.Popen(
        [sys.executable, "-m", "sna", "run", str(far), "--out", str(out), "--duration", "3000",
         "--dynamics", "jsbsim", "--force"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not (out / "run.mcap.part").exists():
            assert slow.poll() is None, slow.stderr.read() if slow.stderr else ""
            assert time.monotonic() < deadline
            time.sleep(0.05)
        code, _, err = run(path, out)
        assert code == 2 and "in use by another sna run (pid" in err and str(slow.pid) in err
    finally:
        slow.send_signal(signal.SIGKILL)
        slow.wait(timeout=30)
        if slow.stderr is not None:
            slow.stderr.close()
    assert not (out / "result.json").exists() and not (out / "run.mcap").exists()  # moved
    code, _, err = run(path, out)
    assert code == 2 and "run.mcap.part of an interrupted run" in err
    assert run(path, out, "--force")[0] == 0
    assert len(set(ids(out))) == 1


def test_a_failed_run_leaves_the_folder_as_it_found_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import sna.api

    real = sna.api.run_scenario

    def crashing(*args: object, **kwargs: object) -> object:
        real(*args, **kwargs)  # the log is written, then something fails
        raise RuntimeError("injected failure")

    monkeypatch.setattr(sna.api, "run_scenario", crashing)
    fresh = tmp_path / "fresh" / "out"
    code, _, err = run(scenario(tmp_path), fresh)
    assert code == 1 and "injected failure" in err
    assert not (tmp_path / "fresh").exists()
    monkeypatch.setattr(sna.api, "run_scenario", real)
    kept = tmp_path / "kept"
    assert run(scenario(tmp_path, seed=3), kept)[0] == 0
    before = {p.name: p.read_bytes() for p in kept.iterdir()}
    monkeypatch.setattr(sna.api, "run_scenario", crashing)
    code, _, _ = run(scenario(tmp_path, seed=4), kept, "--force")
    assert code == 1
    assert {p.name: p.read_bytes() for p in kept.iterdir()} == before  # moved back


def test_an_interrupted_run_keeps_its_part_for_recovery(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from sna.telemetry.mcap_log import RunLogger

    real = RunLogger.log_state_values  # what the loop calls with the state
    calls = []

    def interrupted(self: RunLogger, *args: object, **kwargs: object) -> None:
        calls.append(1)
        if len(calls) == 30:
            raise KeyboardInterrupt
        real(self, *args, **kwargs)

    monkeypatch.setattr(RunLogger, "log_state_values", interrupted)
    out = tmp_path / "out"
    code, _, _ = run(scenario(tmp_path), out)
    assert code == 130
    assert sorted(p.name for p in out.iterdir()) == ["run.mcap.part"]  # no lock left either


@pytest.mark.parametrize("where", ["below a file", "read-only"])
def test_an_output_folder_that_cannot_be_made_is_exit_2_one_line(
    tmp_path: Path, where: str
) -> None:
    (tmp_path / "file").write_text("x")
    out = tmp_path / "file" / "out" if where == "below a file" else Path("/sys/sna-test-out")
    code, _, err = run(scenario(tmp_path), out)
    assert code == 2
    assert err.startswith(f"sna: error: {out}: cannot create the output folder: ")
    assert len(err.strip().splitlines()) == 1


def test_a_campaign_never_writes_through_links_planted_in_its_folder(
    tmp_path: Path, victim: Path
) -> None:
    text = DEMO.replace("duration_s = 60.0", "duration_s = 3.0")
    path = tmp_path / "c.toml"
    path.write_text(text + "\n[campaign]\nseed = 1\nruns = 2\n")
    out = tmp_path / "c"
    out.mkdir()
    (out / "report.md").symlink_to(victim)  # an output name: not a campaign folder, refused
    args = ("campaign", str(path), "--out", str(out), "--workers", "1", "--no-progress")
    code, _, err = cli(*args)
    assert code == 2 and "no campaign.json" in err
    (out / "report.md").unlink()
    for name in ("report.md.part", "summary.json.part", "campaign.json.part"):
        (out / name).symlink_to(victim)
    code, _, err = cli(*args)
    assert code == 0, err
    assert victim.read_text() == "precious\n"
    for name in ("report.md", "summary.json", "campaign.json"):
        assert (out / name).is_file() and not (out / name).is_symlink()


def test_a_campaign_resumed_after_its_aircraft_was_edited_is_refused(tmp_path: Path) -> None:
    """sna campaign --resume on a folder whose runs flew another version of the aircraft's files
    is refused (rows of two models would mix), naming the reason; the folder is unchanged."""
    import shutil

    shutil.copytree(REPO / "aircraft" / "p200", tmp_path / "fleet" / "p200")
    text = DEMO.replace("duration_s = 60.0", "duration_s = 2.0")
    text = text.replace("[aircraft]", '[aircraft]\nroot = "fleet"', 1)
    path = tmp_path / "c.toml"
    path.write_text(text + "\n[campaign]\nseed = 1\nruns = 1\n")
    out = tmp_path / "c"
    args = ("campaign", str(path), "--out", str(out), "--workers", "1", "--no-progress")
    assert cli(*args)[0] == 0
    assert cli(*args, "--resume")[0] == 0  # the same inputs: a finished campaign, nothing to do
    gains = tmp_path / "fleet" / "p200" / "autopilot_gains.json"
    gains.write_text(gains.read_text() + "\n")
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    code, _, err = cli(*args, "--resume")
    assert code == 2
    assert "aircraft files, data files or library versions differ" in err
    assert len(err.strip().splitlines()) == 1
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
