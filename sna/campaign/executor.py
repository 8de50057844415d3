"""Running campaign tasks on ``concurrent.futures`` executors, with fault tolerance.

One runner interface, :func:`run_tasks`, drives any :class:`Backend` that hands out
``concurrent.futures.Executor`` objects: :class:`ProcessBackend` (local worker processes,
``ProcessPoolExecutor``) and :class:`DaskBackend` (an existing Dask distributed cluster through
``distributed.Client(address).get_executor()``; Dask is imported only there).

Fault tolerance, per task (one ``(run index, strategy)`` pair):

* a task whose run function raises is retried once; if the retry fails too it is recorded as
  an ``error`` with the exception's message;
* a task whose worker process dies (SIGKILL, a segfault, ``os._exit``) breaks a local process
  pool (``BrokenProcessPool``: every future of the pool fails at once). The pool is rebuilt and
  the unfinished tasks resubmitted; only the task that died is charged an attempt. Each worker
  notes the task it runs in a marker file named by its pid, and the pool SIGTERMs the other
  workers after a death, so the worker that ended otherwise names the culprit. When that cannot
  be told (a worker killed by SIGTERM from outside, no marker yet), the tasks that were in
  flight are re-run **alone** one by one in a one-worker pool to find it. The culprit is retried
  once, then recorded as an ``error`` naming the signal or exit code. Innocent tasks are never
  charged; no task is lost, and each task yields exactly one outcome. A worker also leaves each
  finished attempt in the marker folder until the campaign has received it, so a task that had
  finished when the pool broke (its result dropped in transit) is not run again.
* with ``task_timeout_s`` (local pools), a worker whose task has run longer (by its pid
  marker's time) is killed: that counts as the task's death, recorded as "timed out".
* workers that die before they start any task (they cannot import the run function), or an
  executor that fails task after task without any run reporting, stop the campaign with
  :class:`CampaignError` instead of recording every run as an error; so does a Dask client
  that lost its scheduler. Rows already stored stay; ``--resume`` continues.
* Dask re-runs a task whose worker died by itself (``distributed.scheduler.allowed-failures``
  times, default 3) before failing it with ``KilledWorker``; that failure then counts as one
  attempt here like any exception.

At most ``backend.slots`` tasks are in flight at once: for a local pool one more than the
workers, so a worker finds its next task queued while this process stores a row (a queued task
caught in a break is an innocent suspect: resubmitted, uncharged).

Results are yielded as they finish (in completion order, not submission order).
"""

from __future__ import annotations

import contextlib
import logging
import math
import multiprocessing
import os
import pickle
import shutil
import signal
import sys
import tempfile
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import (
    FIRST_COMPLETED,
    CancelledError,
    Executor,
    Future,
    ProcessPoolExecutor,
    wait,
)
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Protocol

import numpy as np

from sna.campaign.distributions import Scalar
from sna.errors import CampaignError

__all__ = [
    "RESERVED_FIELDS",
    "Backend",
    "CampaignTask",
    "DaskBackend",
    "ProcessBackend",
    "RunFunction",
    "TaskOutcome",
    "default_workers",
    "normalize_result",
    "run_tasks",
]

log = logging.getLogger(__name__)

RESERVED_FIELDS = frozenset(
    {"index", "seed", "strategy", "attempts", "error", "wall_s", "overrides"}
)
"""Row keys written by the campaign machinery; a run function must not return them."""

_BROKEN_SETTLE_S = 30.0  # how long the other futures of a broken pool may take to fail too
_MAX_STERILE_BREAKS = 3  # a pool that breaks this often without running anything cannot start
_MAX_EXECUTOR_FAILURES = 8  # executor-level failures in a row (no run got to report) = systemic


@dataclass(frozen=True, slots=True)
class CampaignTask:
    """One run of one strategy: what the run function receives.

    ``index`` is the run index (0-based), ``seed`` the run's scenario seed (the same for every
    strategy of the run: common random numbers), ``strategy`` the avoidance strategy's name,
    ``overrides`` the sampled scenario values (dotted path -> value, keys sorted; the same for
    every strategy of the run), ``log_path`` where to write the run's log, or ``None`` when
    logs are not kept.
    """

    index: int
    seed: int
    strategy: str
    overrides: Mapping[str, Scalar] = field(default_factory=dict)
    log_path: str | None = None

    @property
    def key(self) -> tuple[int, str]:
        return (self.index, self.strategy)


RunFunction = Callable[[CampaignTask], Mapping[str, Any]]
"""``run_fn(task) -> result fields``: a picklable (module-level) callable. The mapping must hold
``"outcome"`` (a non-empty string) and may hold any JSON-able fields except
:data:`RESERVED_FIELDS`. It must be a pure function of the task (no wall clock, no global RNG)
for a campaign to be reproducible."""


@dataclass(frozen=True, slots=True)
class TaskOutcome:
    """The final word on one task: its result fields, or the error after the last attempt."""

    task: CampaignTask
    result: dict[str, Any] | None
    error: str | None
    attempts: int
    wall_s: float

    @property
    def ok(self) -> bool:
        return self.error is None


@dataclass(frozen=True, slots=True)
class _Attempt:
    """What one execution of the run function sent back from its worker."""

    result: dict[str, Any] | None
    error: str | None
    detail: str | None
    wall_s: float


def _json_value(value: Any, where: str) -> Any:
    if isinstance(value, Enum):
        value = value.value
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if value is None or isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): _json_value(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_value(v, f"{where}[{i}]") for i, v in enumerate(value)]
    raise TypeError(f"result field {where} is not JSON-able: {type(value).__name__}")


def normalize_result(raw: Mapping[str, Any], task: CampaignTask | None = None) -> dict[str, Any]:
    """Check a run function's return value and turn it into plain JSON values.

    Numpy scalars and arrays become Python numbers and lists, enums their values, tuples lists;
    NaN and infinities become ``None`` (JSON has no NaN). ``index``, ``seed`` and ``strategy``
    equal to ``task``'s are dropped (a run's ``result.json`` carries its seed). Raises
    ``TypeError``/``ValueError`` for a result that is not a mapping, lacks ``"outcome"`` or
    uses a reserved key otherwise.
    """
    if not isinstance(raw, Mapping):
        raise TypeError(f"run function must return a mapping, got {type(raw).__name__}")
    if task is not None:
        echoes = {"index": task.index, "seed": task.seed, "strategy": task.strategy}
        raw = {k: v for k, v in raw.items() if not (k in echoes and v == echoes[k])}
    clash = sorted(str(k) for k in raw if k in RESERVED_FIELDS)
    if clash:
        raise ValueError(f"run function returned reserved field(s): {', '.join(clash)}")
    result = {str(k): _json_value(v, str(k)) for k, v in raw.items()}
    outcome = result.get("outcome")
    if not isinstance(outcome, str) or not outcome:
        raise ValueError(f"run function must return a non-empty string 'outcome', got {outcome!r}")
    return result


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split())
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def _attempt(run_fn: RunFunction, task: CampaignTask, marker_dir: str | None = None) -> _Attempt:
    """Run one task in a worker; never raises for what the run function does.

    With ``marker_dir``, first records which task this worker process runs (the file
    ``marker_dir/<pid>``), so a dead worker's task can be named from its pid.
    """
    if marker_dir is not None:
        with open(os.path.join(marker_dir, str(os.getpid())), "w", encoding="utf-8") as marker:
            marker.write(f"{task.index}\t{task.strategy}")
    start = time.perf_counter()
    try:
        result = normalize_result(run_fn(task), task)
    except (Exception, SystemExit) as error:
        attempt = _Attempt(
            None, _one_line(error), traceback.format_exc(), time.perf_counter() - start
        )
    else:
        attempt = _Attempt(result, None, None, time.perf_counter() - start)
    if marker_dir is not None:  # kept until delivered: a pool that breaks now cannot lose it
        path = _salvage_path(marker_dir, task)
        tmp = f"{path}.{os.getpid()}.tmp"
        with open(tmp, "wb") as handle:
            pickle.dump(attempt, handle)
        os.replace(tmp, path)
    return attempt


def _salvage_path(marker_dir: str, task: CampaignTask) -> str:
    """Where a worker leaves a finished attempt until the campaign has received it."""
    return os.path.join(marker_dir, f"done-{task.index}-{task.strategy.encode().hex()}")


def _salvaged(marker_dir: str | None, task: CampaignTask) -> _Attempt | None:
    """The attempt a worker finished before its pool broke (consumed), or None."""
    if marker_dir is None:
        return None
    path = _salvage_path(marker_dir, task)
    try:
        with open(path, "rb") as handle:
            attempt = pickle.load(handle)
    except (OSError, EOFError, pickle.UnpicklingError):
        return None
    os.unlink(path)
    return attempt if isinstance(attempt, _Attempt) else None


def _delivered(marker_dir: str | None, task: CampaignTask) -> None:
    if marker_dir is not None:
        with contextlib.suppress(OSError):
            os.unlink(_salvage_path(marker_dir, task))


def _watch_parent(parent_pid: int) -> None:
    while True:
        if os.getppid() != parent_pid:
            os._exit(1)
        time.sleep(0.5)


def _worker_init(parent_pid: int | None) -> None:
    """Make a local worker die with its parent (the campaign process, or the fork server that
    dies with it), so a SIGKILLed campaign leaves no orphans: ``PR_SET_PDEATHSIG`` on Linux, a
    watcher thread elsewhere. ``parent_pid`` (when known) catches a parent that died first."""
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(1)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1
        if parent_pid is not None and os.getppid() != parent_pid:  # died before prctl
            os._exit(1)
    else:
        threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()


class Backend(Protocol):
    """Where tasks run: hands out executors; ``slots`` tasks are kept in flight at once."""

    description: str
    local: bool
    """Workers share this machine's file system (a local pool): they leave pid markers and
    finished attempts in a temporary folder of the run."""

    @property
    def slots(self) -> int: ...

    def new_executor(self, workers: int | None = None) -> Executor:
        """A fresh executor (``workers`` = 1 for running a suspect alone)."""
        ...

    def healthy(self) -> bool:
        """False when the executor's infrastructure is gone (a Dask client lost its
        scheduler): then a failure is the campaign's, not the task's."""
        ...

    def close(self) -> None: ...


def default_workers() -> int:
    """The default number of local workers: the machine's cores (``os.cpu_count()``)."""
    return os.cpu_count() or 1


class ProcessBackend:
    """Local worker processes (``ProcessPoolExecutor``).

    ``mp_context`` is the multiprocessing start method: ``"spawn"`` (default: workers start
    clean, safe next to threads, which ``fork`` is not), ``"forkserver"`` or ``"fork"``.
    """

    local = True

    def __init__(self, workers: int | None = None, mp_context: str = "spawn") -> None:
        workers = default_workers() if workers is None else workers
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise CampaignError(f"--workers must be an integer >= 1, got {workers!r}")
        if mp_context not in multiprocessing.get_all_start_methods():
            raise CampaignError(f"unknown multiprocessing start method {mp_context!r}")
        self.workers = workers
        self._context = multiprocessing.get_context(mp_context)
        self.description = f"{workers} local worker process{'es' if workers > 1 else ''}"

    @property
    def slots(self) -> int:
        return self.workers + 1

    def new_executor(self, workers: int | None = None) -> Executor:
        # forkserver workers are children of the fork server (which exits with us), not ours
        parent = None if self._context.get_start_method() == "forkserver" else os.getpid()
        return ProcessPoolExecutor(
            max_workers=workers or self.workers,
            mp_context=self._context,
            initializer=_worker_init,
            initargs=(parent,),
        )

    def healthy(self) -> bool:
        return True

    def close(self) -> None:
        pass

    def __enter__(self) -> ProcessBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class DaskBackend:
    """An existing Dask distributed cluster at ``address`` (``tcp://HOST:PORT``).

    Raises :class:`CampaignError` when the ``dask`` extra is not installed or the scheduler
    does not answer within ``timeout_s``. Tasks are kept in flight two per worker thread.
    """

    local = False

    def __init__(self, address: str, timeout_s: float = 10.0) -> None:
        try:
            import distributed
        except ImportError:
            raise CampaignError(
                "--scheduler needs Dask: install the dask extra (pip install 'sna[dask]')"
            ) from None
        try:
            self._client = distributed.Client(
                address, timeout=timeout_s, set_as_default=False, asynchronous=False
            )
        except Exception as error:  # OSError, TimeoutError, ValueError for a bad address
            raise CampaignError(
                f"cannot reach the Dask scheduler at {address} within {timeout_s:g} s: "
                f"{_one_line(error)}"
            ) from None
        self.address = address
        threads = sum(self._client.nthreads().values())
        self._slots = max(2 * threads, 1)
        self.description = f"Dask scheduler {address} ({threads} worker threads)"

    @property
    def slots(self) -> int:
        return self._slots

    def new_executor(self, workers: int | None = None) -> Executor:
        # pure=False: a retried task gets a new key instead of Dask's cached first attempt.
        return self._client.get_executor(pure=False)

    def healthy(self) -> bool:
        return self._client.status == "running"

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._client.close()


def _error_of(future: Future[Any]) -> BaseException | None:
    """The future's exception (a cancelled future counts as failed), or None."""
    try:
        return future.exception()
    except CancelledError as error:
        return error


def _processes(executor: Executor) -> list[Any]:
    """The worker processes of a local pool (private attribute, read for diagnostics only)."""
    procs = getattr(executor, "_processes", None)
    return list(procs.values()) if isinstance(procs, dict) else []


def _exit_message(code: int) -> str:
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"worker process died: killed by {name}"
    return f"worker process died: exit code {code}"


def _culprits(
    processes: Iterable[Any], marker_dir: str | None, suspects: Iterable[CampaignTask]
) -> dict[tuple[int, str], str]:
    """The suspects whose own worker died, by the worker's pid marker: key -> message.

    After a death the pool SIGTERMs the other workers, so a worker that ended with any other
    code is a culprit. Empty when that cannot be told (no markers, a worker killed by SIGTERM,
    a death before the task started): the caller then runs the suspects alone.
    """
    if marker_dir is None:
        return {}
    keys = {task.key for task in suspects}
    found: dict[tuple[int, str], str] = {}
    for process in processes:
        code = getattr(process, "exitcode", None)
        if code is None or code == -signal.SIGTERM:
            continue
        try:
            with open(os.path.join(marker_dir, str(process.pid)), encoding="utf-8") as marker:
                index, strategy = marker.read().split("\t", 1)
        except (OSError, ValueError):
            return {}
        key = (int(index), strategy)
        if key not in keys:
            return {}
        found[key] = _exit_message(code)
    return found


def _started(marker_dir: str | None, process: Any, task: CampaignTask) -> bool:
    """Whether the (dead) worker ``process`` had started ``task`` (True without markers)."""
    if marker_dir is None:
        return True
    try:
        with open(os.path.join(marker_dir, str(process.pid)), encoding="utf-8") as marker:
            return marker.read() == f"{task.index}\t{task.strategy}"
    except OSError:
        return False


def _death_message(processes: Iterable[Any]) -> str:
    """Why a pool's worker died, from the workers' exit codes (the others were SIGTERMed by the
    pool after the death, so a code other than -SIGTERM names the culprit)."""
    codes = [p.exitcode for p in processes if getattr(p, "exitcode", None) is not None]
    chosen = next((c for c in codes if c != -signal.SIGTERM), codes[0] if codes else None)
    if chosen is None:
        return "worker process died abruptly"
    return _exit_message(chosen)


def _shutdown(executor: Executor | None, *, kill: bool = False) -> None:
    """Shut an executor down; ``kill`` also terminates its workers (on an abnormal exit)."""
    if executor is None:
        return
    processes = _processes(executor)
    if isinstance(executor, ProcessPoolExecutor):
        executor.shutdown(wait=not kill, cancel_futures=True)
    else:  # Dask's ClientExecutor has no cancel_futures; wait=False cancels what is pending
        executor.shutdown(wait=not kill)
    if kill:
        for process in processes:
            with contextlib.suppress(Exception):
                process.terminate()
        for process in processes:
            with contextlib.suppress(Exception):
                process.join(timeout=5.0)
                if process.is_alive():
                    process.kill()
                    process.join(timeout=5.0)


class _Runner:
    """The state of one :func:`run_tasks` call."""

    def __init__(
        self,
        run_fn: RunFunction,
        backend: Backend,
        max_attempts: int,
        task_timeout_s: float | None = None,
    ) -> None:
        self.run_fn = run_fn
        self.backend = backend
        self.max_attempts = max_attempts
        self.task_timeout_s = task_timeout_s
        self.timed_out: dict[tuple[int, str], str] = {}  # key -> message, for killed workers
        self.attempts: dict[tuple[int, str], int] = {}
        self.pending: deque[CampaignTask] = deque()
        self.executor: Executor | None = None
        self.marker_dir: str | None = None
        self.sterile_breaks = 0  # pool breaks in a row that yielded nothing
        self.executor_failures = 0  # executor (not run) failures in a row

    # -- bookkeeping ---------------------------------------------------------------------

    def _failed(self, task: CampaignTask, message: str, wall_s: float) -> TaskOutcome | None:
        """Charge a failed attempt; the final outcome, or None when the task will be retried."""
        n = self.attempts[task.key] = self.attempts.get(task.key, 0) + 1
        if n < self.max_attempts:
            log.warning("run %d %s failed (%s); retrying", task.index, task.strategy, message)
            return None
        log.warning("run %d %s failed %d times: %s", task.index, task.strategy, n, message)
        return TaskOutcome(task, None, message, n, wall_s)

    def _finished(self, task: CampaignTask, attempt: _Attempt) -> TaskOutcome | None:
        self.timed_out.pop(task.key, None)  # it came back after all
        if attempt.error is None:
            n = self.attempts[task.key] = self.attempts.get(task.key, 0) + 1
            return TaskOutcome(task, attempt.result, None, n, attempt.wall_s)
        if attempt.detail:
            log.debug("run %d %s raised:\n%s", task.index, task.strategy, attempt.detail)
        outcome = self._failed(task, attempt.error, attempt.wall_s)
        if outcome is None:
            self.pending.appendleft(task)  # an ordinary exception: retry in the pool
        return outcome

    def _salvage(self, task: CampaignTask, into: list[tuple[CampaignTask, _Attempt]]) -> bool:
        """Recover the finished attempt of a task whose result the broken pool dropped."""
        attempt = _salvaged(self.marker_dir, task)
        if attempt is None:
            return False
        into.append((task, attempt))
        return True

    def _poll_s(self) -> float | None:
        return None if self.task_timeout_s is None else min(1.0, self.task_timeout_s / 4.0)

    def _kill_overdue(self, executor: Executor | None, keys: set[tuple[int, str]]) -> None:
        """SIGKILL the workers of ``executor`` whose task (one of ``keys``) started longer than
        the timeout ago (its pid marker's time); the break that follows charges that task."""
        if self.task_timeout_s is None or self.marker_dir is None or executor is None:
            return
        now = time.time()
        for process in _processes(executor):
            path = os.path.join(self.marker_dir, str(process.pid))
            try:
                started = os.stat(path).st_mtime
                with open(path, encoding="utf-8") as marker:
                    index, strategy = marker.read().split("\t", 1)
            except (OSError, ValueError):
                continue
            key = (int(index), strategy)
            if key in keys and now - started > self.task_timeout_s and process.is_alive():
                self.timed_out[key] = (
                    f"timed out after {self.task_timeout_s:g} s (worker process killed)"
                )
                log.warning("run %d %s: %s", key[0], key[1], self.timed_out[key])
                with contextlib.suppress(OSError):
                    os.kill(process.pid, signal.SIGKILL)

    def _death(self, task: CampaignTask, message: str) -> str:
        """The recorded reason of a task's worker death (a timeout we caused, or ``message``)."""
        return self.timed_out.pop(task.key, message)

    # -- the main loop -------------------------------------------------------------------

    def run(self, tasks: Iterable[CampaignTask]) -> Iterator[TaskOutcome]:
        self.pending.extend(tasks)
        seen = {task.key for task in self.pending}
        if len(seen) != len(self.pending):
            raise CampaignError("a (run index, strategy) pair appears twice in the tasks")
        inflight: dict[Future[_Attempt], CampaignTask] = {}
        self.sterile_breaks = 0
        self.executor_failures = 0
        ok = False
        if self.backend.local:
            self.marker_dir = tempfile.mkdtemp(prefix="sna-campaign-")
        try:
            while self.pending or inflight:
                if self.executor is None:
                    self.executor = self.backend.new_executor()
                broken = self._submit(inflight)
                suspects: list[CampaignTask] = []
                if inflight:
                    done, _ = wait(inflight, timeout=self._poll_s(), return_when=FIRST_COMPLETED)
                    if not done:
                        self._kill_overdue(self.executor, {t.key for t in inflight.values()})
                        continue
                    if any(isinstance(_error_of(f), BrokenProcessPool) for f in done):
                        broken = True
                        wait(inflight, timeout=_BROKEN_SETTLE_S)  # they all fail together
                        done = {f for f in inflight if f.done()}
                        suspects = [inflight.pop(f) for f in list(inflight) if not f.done()]
                    yield from self._collect(done, inflight, suspects)
                if broken:
                    yield from self._after_break(suspects)
            ok = True
        finally:
            _shutdown(self.executor, kill=not ok)
            self.executor = None
            if self.marker_dir is not None:
                shutil.rmtree(self.marker_dir, ignore_errors=True)

    def _submit(self, inflight: dict[Future[_Attempt], CampaignTask]) -> bool:
        """Fill the free worker slots from the pending tasks; True when the pool broke while
        nothing of ours was running (the task goes back to the front)."""
        assert self.executor is not None
        while self.pending and len(inflight) < self.backend.slots:
            task = self.pending.popleft()
            try:
                future = self.executor.submit(_attempt, self.run_fn, task, self.marker_dir)
            except BrokenProcessPool:
                self.pending.appendleft(task)
                return True
            inflight[future] = task
        return False

    def _collect(
        self,
        done: set[Future[_Attempt]],
        inflight: dict[Future[_Attempt], CampaignTask],
        suspects: list[CampaignTask],
    ) -> Iterator[TaskOutcome]:
        """The outcomes of the finished futures; tasks of a broken pool join ``suspects``."""
        for future in done:
            task = inflight.pop(future)
            error = _error_of(future)
            if isinstance(error, BrokenProcessPool):
                suspects.append(task)
                continue
            if error is not None:  # the executor itself failed (e.g. KilledWorker)
                outcome = self._executor_failed(task, error)
            else:
                self.executor_failures = 0
                _delivered(self.marker_dir, task)
                outcome = self._finished(task, future.result())
            if outcome is not None:
                self.sterile_breaks = 0
                yield outcome

    def _executor_failed(self, task: CampaignTask, error: BaseException) -> TaskOutcome | None:
        """A future that failed in the executor, not in the run: give up when the workers are
        gone or keep failing, else charge the task (and queue it again if it may retry)."""
        if not self.backend.healthy():
            raise CampaignError(
                f"lost the workers ({self.backend.description}): "
                f"{_one_line(error)}; finished runs are kept, --resume continues"
            )
        self.executor_failures += 1
        if self.executor_failures >= _MAX_EXECUTOR_FAILURES:
            raise CampaignError(
                f"the workers ({self.backend.description}) fail to run "
                f"anything: {_one_line(error)} (can they import the run "
                "function?); finished runs are kept"
            )
        outcome = self._failed(task, _one_line(error), 0.0)
        if outcome is None:
            self.pending.appendleft(task)
        return outcome

    def _after_break(self, suspects: list[CampaignTask]) -> Iterator[TaskOutcome]:
        """A broken pool: shut it down, keep what finished before the break, and charge the
        task whose worker died (or find it)."""
        assert self.executor is not None
        processes = _processes(self.executor)
        _shutdown(self.executor)  # joins the workers: their exit codes are known after
        self.executor = None
        # a task that finished before the break left its attempt: not re-run
        salvaged: list[tuple[CampaignTask, _Attempt]] = []
        suspects = [t for t in suspects if not self._salvage(t, salvaged)]
        for task, attempt in salvaged:
            outcome = self._finished(task, attempt)
            if outcome is not None:
                self.sterile_breaks = 0
                yield outcome
        if not suspects:
            self.sterile_breaks += 0 if salvaged else 1
            if self.sterile_breaks >= _MAX_STERILE_BREAKS:
                raise CampaignError(
                    "the worker processes keep dying before running anything: "
                    "they cannot start (is the run function importable?)"
                )
            return
        culprits = _culprits(processes, self.marker_dir, suspects)
        yield from self._resolve(suspects, culprits, _death_message(processes))

    def _resolve(
        self, suspects: list[CampaignTask], culprits: Mapping[tuple[int, str], str], message: str
    ) -> Iterator[TaskOutcome]:
        """Charge the task(s) whose worker died; resubmit the innocent ones uncharged.

        ``culprits`` are the suspects known (by their worker's pid) to have died. When none is
        known, each suspect is re-run alone in a one-worker pool to find it; a worker that dies
        there before starting its task (its marker never written) charges nobody, and when
        that keeps happening the workers cannot start at all: :class:`CampaignError`.
        """
        suspects.sort(key=lambda task: task.key)
        if culprits:
            for task in reversed(suspects):
                if task.key in culprits:
                    death = self._death(task, culprits[task.key])
                    log.warning("run %d %s: %s", task.index, task.strategy, death)
                    outcome = self._failed(task, death, 0.0)
                    if outcome is not None:
                        yield outcome
                        continue
                self.pending.appendleft(task)  # innocent, or a culprit's retry
            return
        log.warning("%s; re-running the %d task(s) in flight alone", message, len(suspects))
        alone: deque[CampaignTask] = deque(suspects)
        executor: Executor | None = None
        unborn = 0  # consecutive workers that died before starting their task
        ok = False
        try:
            while alone:
                task = alone.popleft()
                if executor is None:
                    executor = self.backend.new_executor(workers=1)
                future = executor.submit(_attempt, self.run_fn, task, self.marker_dir)
                while not wait([future], timeout=self._poll_s()).done:
                    self._kill_overdue(executor, {task.key})
                error = _error_of(future)
                outcome = None
                salvaged = _salvaged(self.marker_dir, task)
                if salvaged is not None:  # it finished; the pool broke afterwards
                    if isinstance(error, BrokenProcessPool):
                        _shutdown(executor)
                        executor = None
                    outcome = self._finished(task, salvaged)
                elif isinstance(error, BrokenProcessPool):
                    processes = _processes(executor)
                    _shutdown(executor)  # joins the workers: their exit codes are known after
                    executor = None
                    death = self._death(task, _death_message(processes))
                    if not any(_started(self.marker_dir, p, task) for p in processes):
                        unborn += 1
                        if unborn >= _MAX_STERILE_BREAKS:
                            raise CampaignError(
                                f"the worker processes die before they start a run ({death}): "
                                "they cannot start or cannot load the run function"
                            )
                        alone.appendleft(task)  # not its fault: it never ran
                        continue
                    log.warning("run %d %s: %s", task.index, task.strategy, death)
                    outcome = self._failed(task, death, 0.0)
                    if outcome is None:
                        alone.appendleft(task)  # a known killer is retried alone
                elif error is not None:
                    outcome = self._failed(task, _one_line(error), 0.0)
                    if outcome is None:
                        self.pending.appendleft(task)
                else:
                    outcome = self._finished(task, future.result())
                unborn = 0
                if outcome is not None:
                    yield outcome
            ok = True
        finally:
            _shutdown(executor, kill=not ok)


def run_tasks(
    run_fn: RunFunction,
    tasks: Iterable[CampaignTask],
    backend: Backend,
    *,
    max_attempts: int = 2,
    task_timeout_s: float | None = None,
) -> Iterator[TaskOutcome]:
    """Run every task on ``backend``; yield one :class:`TaskOutcome` per task as it finishes.

    ``max_attempts`` = 2 means a failing task is retried once. ``task_timeout_s`` (local pools
    only; ``None``: no limit) kills a worker whose task has run longer, which then counts as
    that task's death ("timed out"). Closing the iterator early cancels the queued tasks and
    terminates local workers.
    """
    if max_attempts < 1:
        raise CampaignError(f"max_attempts must be >= 1, got {max_attempts}")
    if task_timeout_s is not None and not task_timeout_s > 0:
        raise CampaignError(f"the run timeout must be > 0 s, got {task_timeout_s}")
    return _Runner(run_fn, backend, max_attempts, task_timeout_s).run(tasks)
