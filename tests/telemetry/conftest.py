"""Shared fixtures of the telemetry tests: a synthetic flight log (the Node reference reader
is in the root conftest, for every test that writes a log)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest

HERE = Path(__file__).resolve().parent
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
