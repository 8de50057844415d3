"""Run functions for the campaign tests: small, real work in real worker processes.

They stand in for ``sna.sim``'s run so the machinery is tested on its own: each computes its
result from the task's seed, strategy and overrides (deterministic), and some misbehave on
purpose for chosen run indices (raise, SIGKILL themselves, ``os._exit``, segfault). Module-level
so worker processes (spawned, or on Dask) can import them by name.
"""

from __future__ import annotations

import ctypes
import os
import signal
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from sna.campaign import CampaignTask
from sna.randomness import stream

OUTCOMES = ("reached_goal", "collision", "timeout")


def seeded_result(task: CampaignTask) -> dict[str, Any]:
    """A deterministic result computed from the task (a little numpy work)."""
    rng = stream(task.seed, "test/flight")
    draws = rng.normal(size=2000)
    bonus = 5.0 if task.strategy == "careful" else 0.0
    separation = float(abs(draws[:100].sum())) + bonus + float(task.overrides.get("gap_m", 0.0))
    outcome = OUTCOMES[int(rng.integers(len(OUTCOMES)))] if separation < 12 else "reached_goal"
    return {
        "outcome": outcome,
        "min_separation_m": separation,
        # missing for some runs, as a real run without a detection would report None
        "detection_range_m": None if task.index % 3 == 0 else float(300.0 + draws[0] * 10.0),
        "extra_path_length_m": float(draws.std() * 20.0) if task.strategy != "none" else 0.0,
        "nested": {"samples": [float(x) for x in draws[:3]]},
    }


def seeded_task(task: CampaignTask) -> dict[str, Any]:
    """The well-behaved run function."""
    return seeded_result(task)


def logging_task(task: CampaignTask) -> dict[str, Any]:
    """Writes a small 'log' where the campaign says, when it says so."""
    if task.log_path is not None:
        Path(task.log_path).write_text(f"{task.index} {task.strategy} {task.seed}\n")
    return seeded_result(task)


def _append(path: Path, text: str) -> None:
    with open(path, "a") as handle:
        handle.write(text + "\n")
        handle.flush()


def traced_task(
    trace_dir: str, plan: Mapping[int, str], sleep_s: float, task: CampaignTask
) -> dict[str, Any]:
    """Records every start and completion in ``trace_dir`` (one file per task), sleeps
    ``sleep_s`` so tasks overlap, then behaves as ``plan[task.index]`` says:

    ``raise`` always raises; ``raise_once`` raises on its first start only; ``sigkill`` kills
    its own process with SIGKILL; ``sigkill_once`` does so on its first start only; ``sigterm``
    and ``sigterm_once`` likewise with SIGTERM (the signal the pool uses on the survivors of a
    death, so the culprit cannot be told by exit code); ``exit`` calls ``os._exit(3)``;
    ``segfault`` dereferences NULL; ``hang`` and ``hang_once`` sleep a minute; anything else
    returns normally.
    """
    base = Path(trace_dir) / f"{task.index}-{task.strategy}"
    _append(base.with_suffix(".starts"), str(os.getpid()))
    _append(Path(trace_dir) / "pids", str(os.getpid()))
    time.sleep(sleep_s)
    action = plan.get(task.index, "ok")
    # "once" means the first time the run gets HERE (an earlier start may have been cut short
    # by another task's crash)
    acted = base.with_suffix(".acted")
    first = not acted.exists()
    if action != "ok":
        _append(acted, str(os.getpid()))
    if action == "raise" or (action == "raise_once" and first):
        raise ValueError(f"boom in run {task.index}")
    if action == "sigkill" or (action == "sigkill_once" and first):
        os.kill(os.getpid(), signal.SIGKILL)
    if action == "sigterm" or (action == "sigterm_once" and first):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(10)  # the signal ends the process first
    if action == "hang" or (action == "hang_once" and first):
        time.sleep(60)
    if action == "exit":
        os._exit(3)
    if action == "segfault":
        ctypes.string_at(0)
    result = seeded_result(task)
    _append(base.with_suffix(".done"), str(os.getpid()))
    return result


def starts(trace_dir: str | Path, index: int, strategy: str) -> int:
    path = Path(trace_dir) / f"{index}-{strategy}.starts"
    return len(path.read_text().splitlines()) if path.exists() else 0


def completions(trace_dir: str | Path, index: int, strategy: str) -> int:
    path = Path(trace_dir) / f"{index}-{strategy}.done"
    return len(path.read_text().splitlines()) if path.exists() else 0


def pids(trace_dir: str | Path) -> set[int]:
    path = Path(trace_dir) / "pids"
    return {int(x) for x in path.read_text().split()} if path.exists() else set()


def bad_result_task(task: CampaignTask) -> Any:
    """Returns something that is not a valid result for some runs."""
    if task.index == 0:
        return ["not", "a", "mapping"]
    if task.index == 1:
        return {"min_separation_m": 1.0}  # no outcome
    if task.index == 2:
        return {"outcome": "reached_goal", "seed": task.seed + 1}  # reserved key, other value
    # echoing the task's own seed and strategy is fine (dropped); NaN becomes None
    return {
        "outcome": "reached_goal",
        "value": float("nan"),
        "seed": task.seed,
        "strategy": task.strategy,
    }


# --- watching processes (Linux /proc) ---------------------------------------------------


def child_processes() -> dict[int, str]:
    """Live (non-zombie) children of this process: pid -> command line."""
    me = os.getpid()
    found: dict[int, str] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        state, ppid = fields[0], int(fields[1])
        if ppid == me and state != "Z":
            found[int(entry.name)] = cmdline
    return found


def alive(pid: int) -> bool:
    """True while ``pid`` exists and is not a zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def wait_until(predicate: Callable[[], object], timeout_s: float, interval_s: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval_s)
    return predicate()


# --- the campaign the runner tests (and campaign_job.py) fly ------------------------------

JOB_SCENARIO_TEXT = 'schema_version = 1\nname = "machinery test"\n'
JOB_STRATEGIES = ("none", "careful")
JOB_RUNS = 12


def job_spec() -> Any:
    from sna.campaign import CampaignSpec, Choice, IntRange, Normal, Uniform

    return CampaignSpec(
        {
            "gap_m": Uniform(0.0, 4.0),
            "environment.wind_speed_mps": Normal(3.0, 1.0),
            "obstacles[0].count": IntRange(1, 5),
            "sensor.mode": Choice(("fixed", "weave")),
        },
        seed=2026,
    )


def campaign(out_dir: Path, run_fn: Callable[[CampaignTask], Any] = seeded_task, **kwargs: Any):
    """``run_campaign`` of the test campaign (2 workers unless told otherwise)."""
    options = {
        "runs": JOB_RUNS,
        "strategies": JOB_STRATEGIES,
        "scenario_text": JOB_SCENARIO_TEXT,
        "workers": 2,
    }
    options.update(kwargs)
    spec = options.pop("spec", job_spec())
    from sna.campaign import run_campaign

    return run_campaign(spec, run_fn, out_dir, **options)


class DiesOnArrival:
    """Pickles fine here; unpickling it in a worker calls ``os._exit(5)``: the worker dies
    before it can start any run (like a worker that cannot import the run function)."""

    def __reduce__(self) -> tuple[Any, tuple[int]]:
        return (os._exit, (5,))


def payload_task(payload: object, task: CampaignTask) -> dict[str, Any]:
    return seeded_result(task)


class FailsOnArrival:
    """Pickles fine here; unpickling it in a worker raises ZeroDivisionError."""

    def __reduce__(self) -> tuple[Any, tuple[int, int]]:
        import operator

        return (operator.truediv, (1, 0))


def sleepy_task(delays_s: Mapping[int, float], task: CampaignTask) -> dict[str, Any]:
    """Sleeps ``delays_s[task.index]`` (default 0) and returns the seeded result."""
    time.sleep(delays_s.get(task.index, 0.0))
    return seeded_result(task)
