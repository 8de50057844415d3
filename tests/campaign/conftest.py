"""Shared fixtures of the campaign tests: a hang guard and a process-leak check.

The run functions of these tests live in ``campaign_tasks.py``, a plain module next to this file.
Worker processes (spawned, or Dask workers) import a run function by its module name, exactly as
they import ``sna.sim`` for real runs, so this folder is put on ``sys.path`` (which spawned
processes inherit); pytest's importlib mode does not do it.
"""

from __future__ import annotations

import faulthandler
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from campaign_tasks import child_processes, wait_until

HANG_LIMIT_S = 300.0  # a hang, not a slow run on a shared machine (one test took 106 s here)


def _ours(cmdline: str) -> bool:
    # multiprocessing's resource tracker and fork server live as long as the test process
    return "resource_tracker" not in cmdline and "forkserver" not in cmdline


@pytest.fixture(autouse=True)
def no_leaked_processes() -> Iterator[None]:
    """Fail a test that leaves worker processes behind; kill the test process on a hang."""
    if sys.platform.startswith("linux"):
        before = set(child_processes())
    faulthandler.dump_traceback_later(HANG_LIMIT_S, exit=True)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()
    if not sys.platform.startswith("linux"):
        return

    def leaked() -> dict[int, str]:
        return {
            pid: cmd for pid, cmd in child_processes().items() if pid not in before and _ours(cmd)
        }

    wait_until(lambda: not leaked(), timeout_s=10.0)
    assert not leaked(), f"worker processes left behind: {leaked()}"


@pytest.fixture(scope="session")
def reference_campaign(tmp_path_factory: pytest.TempPathFactory):
    """The test campaign run once, uninterrupted, on one local worker."""
    from campaign_tasks import JOB_RUNS, JOB_SCENARIO_TEXT, JOB_STRATEGIES, job_spec, seeded_task

    from sna.campaign import run_campaign

    return run_campaign(
        job_spec(),
        seeded_task,
        tmp_path_factory.mktemp("reference"),
        runs=JOB_RUNS,
        strategies=JOB_STRATEGIES,
        scenario_text=JOB_SCENARIO_TEXT,
        workers=1,
    )
