"""Shared fixtures of the telemetry tests: a synthetic flight log and the Node reference reader."""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

HERE = Path(__file__).resolve().parent
CHECK_DIR = HERE / "mcap_check"
FLIGHT_SCRIPT = HERE / "flight_log.py"
REPO = HERE.parents[1]


def _load_flight_module() -> ModuleType:
    # Loaded by file path: pytest's importlib mode does not put this folder on sys.path.
    spec = importlib.util.spec_from_file_location("sna_tests_flight_log", FLIGHT_SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


FLIGHT = _load_flight_module()


@pytest.fixture(scope="session")
def flight() -> ModuleType:
    """The synthetic flight module (``steady_turn``, ``write_flight``, constants)."""
    return FLIGHT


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


def run_flight_subprocess(out: Path, *args: str, hash_seed: str = "0") -> int:
    """Write a synthetic flight log in a fresh interpreter; its exit code."""
    env = {"PYTHONHASHSEED": hash_seed, "PATH": "/usr/bin:/bin"}
    proc = subprocess.run(
        [sys.executable, str(FLIGHT_SCRIPT), str(out), *args],
        env=env,
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    if proc.returncode not in (0, -9):
        pytest.fail(f"flight_log.py failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return proc.returncode


@pytest.fixture(scope="session")
def flight_subprocess() -> Callable[..., int]:
    return run_flight_subprocess


@pytest.fixture(scope="session")
def flight_20s(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished 20 s synthetic flight log (written once per session)."""
    path = tmp_path_factory.mktemp("flight") / "run.mcap"
    FLIGHT.write_flight(path, 20.0)
    return path
