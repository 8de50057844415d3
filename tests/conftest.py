"""Fixtures for every test: the Foxglove reference reader that checks each log a test writes."""

from __future__ import annotations

import json
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hypothesis import settings

# No deadlines: a hypothesis deadline is a wall-time assertion, and these machines are shared
# (a 50 ms example took 520 ms once under load). Speed is measured by benchmarks/.
# Derandomized: every run (CI's fresh clone included) explores the same examples, as the
# project's determinism rule asks; a new example is found by changing a test, not by chance.
settings.register_profile("sna", deadline=None, derandomize=True)
settings.load_profile("sna")

REPO = Path(__file__).resolve().parents[1]
CHECK_DIR = REPO / "tests" / "telemetry" / "mcap_check"


def run_node_check(path: Path, *, stream: bool = False) -> dict[str, Any]:
    """Read ``path`` with Foxglove's TypeScript reader (check.mjs); its JSON summary plus
    ``returncode``. Fails (never skips) when Node or the npm packages are missing."""
    if shutil.which("node") is None:
        pytest.fail("node is not on PATH: the telemetry tests need Node 20 (see the README)")
    if not (CHECK_DIR / "node_modules" / "@mcap" / "core").is_dir():
        pytest.fail(
            f"{CHECK_DIR}/node_modules is missing: run `make test` (it runs npm install there), "
            f"or `cd {CHECK_DIR.relative_to(REPO)} && npm install`"
        )
    args = ["node", str(CHECK_DIR / "check.mjs"), *(["--stream"] if stream else []), str(path)]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=180, check=False)
    lines = proc.stdout.strip().splitlines()
    if not lines:
        pytest.fail(f"check.mjs printed nothing (exit {proc.returncode}): {proc.stderr[-2000:]}")
    result = json.loads(lines[-1])
    result["returncode"] = proc.returncode
    return result


@pytest.fixture(scope="session")
def node_check() -> Callable[..., dict[str, Any]]:
    return run_node_check
