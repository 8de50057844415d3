"""``run_campaign``: sample, run every (run, strategy) pair, store, report.

The campaign is generic over its run function: ``run_fn(task: CampaignTask) -> Mapping`` is any
picklable callable (a module-level function or a ``functools.partial`` of one) that flies one
run of one strategy and returns its result fields (``"outcome"`` required). The scenario, the
sampler and the strategies are given by the caller; ``sna campaign`` plugs in the real run.
"""

from __future__ import annotations

import logging
import pickle
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sna.campaign.distributions import CampaignSpec
from sna.campaign.executor import (
    Backend,
    CampaignTask,
    DaskBackend,
    ProcessBackend,
    RunFunction,
    TaskOutcome,
    run_tasks,
)
from sna.campaign.progress import Progress
from sna.campaign.report import DEFAULT_FIELDS, write_report
from sna.campaign.seeds import run_seed
from sna.campaign.store import ResultStore, check_folder, identity_for
from sna.errors import CampaignError

__all__ = [
    "CampaignResult",
    "campaign_task",
    "log_path_for",
    "outcome_row",
    "rows_without_wall_clock",
    "run_campaign",
]

log = logging.getLogger(__name__)

_STRATEGY = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")
LOGS_DIR = "logs"


@dataclass(frozen=True, slots=True)
class CampaignResult:
    """A finished campaign: every row sorted by (index, strategy), and the summary."""

    out_dir: Path
    rows: tuple[dict[str, Any], ...]
    summary: dict[str, Any]
    resumed_rows: int
    new_rows: int
    backend: str
    timings_s: dict[str, float]
    """Wall-clock seconds of the phases: ``runs`` (from the first task submitted to the last row
    stored, worker start-up included) and ``report`` (summary, report and plots)."""

    @property
    def errors(self) -> int:
        return sum(1 for row in self.rows if row.get("outcome") == "error")


def log_path_for(out_dir: Path | str, index: int, strategy: str) -> Path:
    """Where the log of run ``index`` of ``strategy`` goes with ``--keep-logs``."""
    return Path(out_dir) / LOGS_DIR / f"run-{index:05d}-{strategy}.mcap"


def campaign_task(
    spec: CampaignSpec, index: int, strategy: str, log_path: Path | str | None = None
) -> CampaignTask:
    """The task of run ``index`` and ``strategy``: its seed and sampled overrides depend on the
    campaign seed and ``index`` only, so ``sna run SCENARIO --campaign-run i`` rebuilds
    exactly the task the campaign ran."""
    seed = run_seed(spec.seed, index)
    return CampaignTask(
        index=index,
        seed=seed,
        strategy=strategy,
        overrides=spec.sample_overrides(seed),
        log_path=None if log_path is None else str(log_path),
    )


def outcome_row(outcome: TaskOutcome) -> dict[str, Any]:
    """The ``results.jsonl`` row of a task's final outcome.

    Machinery fields: ``index``, ``seed``, ``strategy``, ``overrides``, ``attempts``,
    ``error`` (``None`` unless the outcome is ``"error"``) and ``wall_s`` (wall-clock seconds
    of the last attempt; the only field that differs between identical campaigns); then the run
    function's fields, or ``"outcome": "error"`` when every attempt failed.
    """
    task = outcome.task
    row: dict[str, Any] = {
        "index": task.index,
        "seed": task.seed,
        "strategy": task.strategy,
        "overrides": dict(task.overrides),
        "attempts": outcome.attempts,
        "error": outcome.error,
        "wall_s": round(outcome.wall_s, 6),
    }
    if outcome.result is None:
        row["outcome"] = "error"
    else:
        row.update(outcome.result)
    return row


def _check_inputs(runs: int, strategies: Sequence[str], run_fn: RunFunction) -> tuple[str, ...]:
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise CampaignError(f"--runs must be an integer >= 1, got {runs!r}")
    strategies = tuple(strategies)
    if not strategies:
        raise CampaignError("--strategies: give at least one strategy")
    for name in strategies:
        if not isinstance(name, str) or not _STRATEGY.match(name):
            raise CampaignError(f"--strategies: {name!r} is not a strategy name")
    if len(set(strategies)) != len(strategies):
        raise CampaignError(f"--strategies: a strategy is listed twice: {','.join(strategies)}")
    try:
        pickle.dumps(run_fn)
    except Exception as error:
        raise CampaignError(
            f"the run function must be picklable (a module-level function): {error}"
        ) from None
    return strategies


def _pending_tasks(
    spec: CampaignSpec,
    store: ResultStore,
    runs: int,
    strategies: Sequence[str],
    logs_dir: Path | None,
) -> list[CampaignTask]:
    """The (run, strategy) tasks without a row yet, each run's strategies on its one sampled
    seed and overrides; with ``logs_dir`` each task keeps its log there."""
    tasks: list[CampaignTask] = []
    for index in range(runs):
        missing = [s for s in strategies if (index, s) not in store.rows]
        if not missing:
            continue
        base = campaign_task(spec, index, missing[0])
        for strategy in missing:
            log_path = log_path_for(logs_dir, index, strategy) if logs_dir is not None else None
            tasks.append(
                CampaignTask(
                    index,
                    base.seed,
                    strategy,
                    base.overrides,
                    None if log_path is None else str(log_path),
                )
            )
    return tasks


def run_campaign(
    spec: CampaignSpec,
    run_fn: RunFunction,
    out_dir: Path | str,
    *,
    runs: int,
    strategies: Sequence[str],
    scenario_text: str,
    workers: int | None = None,
    resume: bool = False,
    scheduler: str | None = None,
    keep_logs: bool = False,
    progress: bool = False,
    fields: Sequence[tuple[str, str]] = DEFAULT_FIELDS,
    title: str = "Campaign report",
    mp_context: str = "spawn",
    scheduler_timeout_s: float = 10.0,
    max_attempts: int = 2,
    run_timeout_s: float | None = None,
    backend: Backend | None = None,
    inputs_sha256: str = "",
) -> CampaignResult:
    """Run ``runs`` × ``strategies`` tasks of the campaign ``spec`` into ``out_dir``.

    Every strategy of run ``i`` flies the same seed and overrides (common random numbers). Rows
    go to ``out_dir/results.jsonl`` as tasks finish, then ``summary.json``, ``report.md`` and
    ``plots/`` from all rows. The scenario text, seed, ``runs``, ``strategies``, parameters and
    ``inputs_sha256`` (:class:`CampaignIdentity`) identify the campaign; ``resume`` continues a
    folder of the same campaign and refuses any other. ``workers`` local processes (default: the
    cores) or the Dask ``scheduler``; a ``backend`` overrides both. ``run_timeout_s`` (local
    workers): a longer run is a crash (retried once, then ``error``). ``progress``: a bar on a
    terminal's stderr. Bad input, a foreign folder, an unreachable scheduler: CampaignError."""
    strategies = _check_inputs(runs, strategies, run_fn)
    out_dir = Path(out_dir)
    identity = identity_for(
        scenario_text, spec.seed, runs, strategies, repr(spec.parameters), inputs_sha256
    )
    check_folder(out_dir, identity, resume=resume)  # refuse early, write nothing
    owned_backend = backend is None
    if backend is None:
        backend = (
            DaskBackend(scheduler, scheduler_timeout_s)
            if scheduler
            else ProcessBackend(workers, mp_context)
        )
    try:
        with ResultStore(out_dir, identity, resume=resume) as store:
            if keep_logs:
                (out_dir / LOGS_DIR).mkdir(exist_ok=True)
            tasks = _pending_tasks(spec, store, runs, strategies, out_dir if keep_logs else None)
            done, description = store.resumed, backend.description
            log.info(
                "campaign %s: %d rows done, %d to run on %s", out_dir, done, len(tasks), description
            )
            start = time.perf_counter()
            with Progress(runs * len(strategies), store.resumed, enabled=progress) as bar:
                outcomes = run_tasks(
                    run_fn, tasks, backend, max_attempts=max_attempts, task_timeout_s=run_timeout_s
                )
                for outcome in outcomes:
                    row = outcome_row(outcome)
                    store.append(row)
                    bar.update(row["outcome"])
            runs_s, rows = time.perf_counter() - start, store.sorted_rows()
            start = time.perf_counter()
            summary = write_report(
                out_dir, rows, strategies, identity.to_json(), fields, title=title
            )
            return CampaignResult(
                out_dir=out_dir,
                rows=tuple(rows),
                summary=summary,
                resumed_rows=store.resumed,
                new_rows=len(tasks),
                backend=backend.description,
                timings_s={"runs": runs_s, "report": time.perf_counter() - start},
            )
    finally:
        if owned_backend:
            backend.close()


def rows_without_wall_clock(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Rows sorted by (index, strategy) without ``wall_s``: what must be identical between two
    runs of the same campaign (1 or 2 workers, Dask, resumed or not)."""
    return [
        {k: v for k, v in row.items() if k != "wall_s"}
        for row in sorted(rows, key=lambda r: (r["index"], r["strategy"]))
    ]
