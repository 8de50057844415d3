"""The Python API for notebooks and scripts; the command line is a thin layer on it.

::

    import sna

    scenario = sna.load("scenarios/paper_fig7.toml", overrides={"sensor.rate_hz": 50.0})
    run = sna.run(scenario, seed=3, out="logs/fig7-50hz")
    run.result.outcome, run.result.min_separation_m, run.log_path

``overrides`` are dotted scenario paths (as in a campaign's ``[campaign.vary]``), applied to the
file's data before validation, so an override is checked like a typed value.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sna import outputs
from sna.scenario import LoadedScenario, load_scenario
from sna.sim import Observer, RunResult, prepare, run_scenario
from sna.sim.build import run_id_of

__all__ = ["Run", "load", "run"]


@dataclass(frozen=True, slots=True)
class Run:
    """A finished run: its result and, when it was written to a folder, where."""

    result: RunResult
    out_dir: Path | None = None
    moved: tuple[str, ...] = ()
    """Another run's outputs that ``force`` moved to ``out_dir/previous/``."""

    @property
    def result_path(self) -> Path | None:
        return None if self.out_dir is None else self.out_dir / "result.json"

    @property
    def log_path(self) -> Path | None:
        if self.out_dir is None or not (self.out_dir / "run.mcap").exists():
            return None
        return self.out_dir / "run.mcap"


def load(
    path: str | os.PathLike[str], overrides: Mapping[str, Any] | None = None
) -> LoadedScenario:
    """Read and validate a scenario file (raises :class:`sna.errors.ScenarioError`)."""
    loaded = load_scenario(Path(path), dict(overrides) if overrides else None)
    if overrides:
        loaded = LoadedScenario(
            loaded.scenario, loaded.path, loaded.text, tuple(sorted(overrides.items()))
        )
    return loaded


def run(
    scenario: LoadedScenario | str | os.PathLike[str],
    *,
    overrides: Mapping[str, Any] | None = None,
    seed: int | None = None,
    duration_s: float | None = None,
    dynamics: str | None = None,
    out: str | os.PathLike[str] | None = None,
    log: bool = True,
    observers: Sequence[Observer] = (),
    live: Any = None,
    force: bool = False,
) -> Run:
    """Check and fly a scenario (a path or a loaded one). With ``out`` the folder gets
    ``result.json`` and, with ``log``, ``run.mcap``, locked while the run writes
    (:class:`sna.outputs.RunFolder`: earlier outputs of another run are refused, or moved to
    ``previous/`` with ``force``); without ``out`` nothing is written. ``live``:
    a :class:`sna.telemetry.live.LiveStream` that serves the log's messages as it flies."""
    loaded = scenario if isinstance(scenario, LoadedScenario) else load(scenario, overrides)
    if overrides and isinstance(scenario, LoadedScenario):
        merged = {**dict(scenario.overrides), **dict(overrides)}
        loaded = load(scenario.path, merged)
    prepare(loaded, seed, dynamics, duration_s)
    flight: dict[str, Any] = {"seed": seed, "duration_s": duration_s, "dynamics": dynamics}
    if out is None:
        return Run(run_scenario(loaded, **flight, observers=observers))
    out_dir = Path(out)
    run_id = run_id_of(loaded, seed, dynamics, duration_s)
    with outputs.RunFolder(out_dir, run_id, force=force) as folder:  # locked, one run's files
        log_path = folder.file(outputs.LOG_NAME) if log else None
        result = run_scenario(loaded, **flight, log_path=log_path, observers=observers, live=live)
        outputs.write_atomic(folder.file(outputs.RESULT_NAME), result.to_json_text())
    return Run(result, out_dir, folder.moved)
