"""The fault-tolerant runner on real worker processes."""

from __future__ import annotations

import functools
import os
import signal
from pathlib import Path

import pytest
from campaign_tasks import (
    DiesOnArrival,
    alive,
    bad_result_task,
    completions,
    payload_task,
    pids,
    seeded_result,
    seeded_task,
    sleepy_task,
    starts,
    traced_task,
    wait_until,
)

from sna.campaign.executor import (
    CampaignTask,
    ProcessBackend,
    _attempt,
    _death_message,
    _salvaged,
    normalize_result,
    run_tasks,
)
from sna.campaign.seeds import run_seed
from sna.errors import CampaignError


def make_tasks(n: int, strategies: tuple[str, ...] = ("none",)) -> list[CampaignTask]:
    return [
        CampaignTask(i, run_seed(11, i), s, {"gap_m": float(i)})
        for i in range(n)
        for s in strategies
    ]


def by_key(outcomes):
    outcomes = list(outcomes)
    keys = [o.task.key for o in outcomes]
    assert len(keys) == len(set(keys)), "a task yielded twice"
    return {o.task.key: o for o in outcomes}


def test_every_task_yields_the_result_of_calling_it_directly() -> None:
    tasks = make_tasks(6, ("none", "careful"))
    outcomes = by_key(run_tasks(seeded_task, tasks, ProcessBackend(2)))
    assert set(outcomes) == {t.key for t in tasks}
    for task in tasks:
        outcome = outcomes[task.key]
        assert outcome.ok and outcome.attempts == 1 and outcome.wall_s > 0
        assert outcome.result == normalize_result(seeded_result(task))


def test_results_come_as_they_finish_not_in_submission_order() -> None:
    run_fn = functools.partial(sleepy_task, {0: 1.0})
    order = [o.task.index for o in run_tasks(run_fn, make_tasks(5), ProcessBackend(2))]
    assert sorted(order) == [0, 1, 2, 3, 4]
    assert order[-1] == 0  # the slow first task finishes last while the other worker goes on


def test_a_raising_task_is_retried_once_then_recorded_as_error(tmp_path: Path) -> None:
    plan = {1: "raise", 2: "raise_once"}
    run_fn = functools.partial(traced_task, str(tmp_path), plan, 0.0)
    outcomes = by_key(run_tasks(run_fn, make_tasks(4), ProcessBackend(2)))
    failed = outcomes[(1, "none")]
    assert not failed.ok and failed.result is None and failed.attempts == 2
    assert failed.error == "ValueError: boom in run 1"
    assert starts(tmp_path, 1, "none") == 2
    retried = outcomes[(2, "none")]
    assert retried.ok and retried.attempts == 2 and starts(tmp_path, 2, "none") == 2
    for index in (0, 3):
        assert outcomes[(index, "none")].attempts == 1
        assert starts(tmp_path, index, "none") == 1


def test_worker_deaths_are_charged_to_the_task_that_died_only(tmp_path: Path) -> None:
    plan = {1: "sigkill", 4: "segfault", 6: "exit", 8: "sigkill_once"}
    tasks = make_tasks(10)
    run_fn = functools.partial(traced_task, str(tmp_path), plan, 0.15)
    outcomes = by_key(run_tasks(run_fn, tasks, ProcessBackend(2)))
    assert set(outcomes) == {t.key for t in tasks}
    expected_errors = {
        1: "worker process died: killed by SIGKILL",
        4: "worker process died: killed by SIGSEGV",
        6: "worker process died: exit code 3",
    }
    for index, message in expected_errors.items():
        outcome = outcomes[(index, "none")]
        assert (outcome.ok, outcome.error, outcome.attempts) == (False, message, 2)
        assert completions(tmp_path, index, "none") == 0
    survivor = outcomes[(8, "none")]
    assert survivor.ok and survivor.attempts == 2
    assert completions(tmp_path, 8, "none") == 1
    for task in tasks:
        if task.index in plan:
            continue
        outcome = outcomes[task.key]
        # innocent neighbours of a crash are never charged an attempt and yield once. One that
        # the pool terminated mid-run (after a neighbour died) is run again, uncharged, once per
        # such crash; when it had finished, its attempt is salvaged instead (see the salvage
        # test): only a termination in the microseconds between its return and the salvage
        # write re-runs a finished run.
        assert outcome.ok and outcome.attempts == 1, task.key
        assert 1 <= completions(tmp_path, *task.key) <= starts(tmp_path, *task.key)
        assert starts(tmp_path, *task.key) <= 1 + len(plan)
        assert outcome.result == normalize_result(seeded_result(task))
    for pid in pids(tmp_path):
        assert wait_until(lambda pid=pid: not alive(pid), 5.0), f"worker {pid} still alive"


def test_an_ambiguous_death_is_attributed_by_running_the_suspects_alone(tmp_path: Path) -> None:
    plan = {1: "sigterm", 4: "sigterm_once"}
    run_fn = functools.partial(traced_task, str(tmp_path), plan, 0.1)
    outcomes = by_key(run_tasks(run_fn, make_tasks(6), ProcessBackend(2)))
    dead = outcomes[(1, "none")]
    assert (dead.error, dead.attempts) == ("worker process died: killed by SIGTERM", 2)
    assert starts(tmp_path, 1, "none") >= 2
    # a death that does not repeat alone cannot be pinned on anyone: nobody is charged
    flaky = outcomes[(4, "none")]
    assert flaky.ok and flaky.attempts in (1, 2)
    for index in (0, 2, 3, 5):
        outcome = outcomes[(index, "none")]
        assert outcome.ok and outcome.attempts == 1
        assert completions(tmp_path, index, "none") >= 1  # re-run if cut short, uncharged


def test_a_finished_attempt_is_salvaged_once_from_the_marker_folder(tmp_path: Path) -> None:
    task = make_tasks(1)[0]
    attempt = _attempt(seeded_task, task, str(tmp_path))
    assert (tmp_path / str(os.getpid())).read_text() == "0\tnone"  # the pid marker
    salvaged = _salvaged(str(tmp_path), task)
    assert salvaged == attempt and salvaged.result == normalize_result(seeded_result(task))
    assert _salvaged(str(tmp_path), task) is None  # consumed
    assert sorted(p.name for p in tmp_path.iterdir()) == [str(os.getpid())]


def test_a_single_worker_pool_charges_its_only_task(tmp_path: Path) -> None:
    run_fn = functools.partial(traced_task, str(tmp_path), {0: "sigkill_once", 2: "sigkill"}, 0.0)
    outcomes = by_key(run_tasks(run_fn, make_tasks(3), ProcessBackend(1)))
    assert outcomes[(0, "none")].ok and outcomes[(0, "none")].attempts == 2
    assert outcomes[(1, "none")].ok and outcomes[(1, "none")].attempts == 1
    assert outcomes[(2, "none")].error == "worker process died: killed by SIGKILL"
    assert starts(tmp_path, 1, "none") == 1 and starts(tmp_path, 2, "none") == 2


def test_workers_that_cannot_start_stop_the_campaign_instead_of_failing_every_run() -> None:
    run_fn = functools.partial(payload_task, DiesOnArrival())
    with pytest.raises(CampaignError, match=r"die before they start a run \(.*exit code 5\)"):
        list(run_tasks(run_fn, make_tasks(4), ProcessBackend(2)))


@pytest.mark.parametrize("start_method", ["fork", "forkserver"])
def test_other_start_methods_attribute_deaths_too(tmp_path: Path, start_method: str) -> None:
    run_fn = functools.partial(traced_task, str(tmp_path), {1: "sigkill"}, 0.05)
    with ProcessBackend(2, start_method) as backend:
        outcomes = by_key(run_tasks(run_fn, make_tasks(4), backend))
    assert outcomes[(1, "none")].error == "worker process died: killed by SIGKILL"
    assert all(outcomes[(i, "none")].attempts == 1 for i in (0, 2, 3))


def test_a_run_over_the_timeout_is_killed_retried_and_recorded(tmp_path: Path) -> None:
    # One worker: with two, killing one hung task breaks the pool under the other, which is
    # then a neighbour re-run without charge whenever its own timeout falls in the next poll
    # (a race with the machine's load); one hang at a time makes every kill a timeout.
    plan = {1: "hang", 3: "hang_once"}
    run_fn = functools.partial(traced_task, str(tmp_path), plan, 0.0)
    outcomes = by_key(run_tasks(run_fn, make_tasks(5), ProcessBackend(1), task_timeout_s=0.8))
    hung = outcomes[(1, "none")]
    assert (hung.error, hung.attempts) == ("timed out after 0.8 s (worker process killed)", 2)
    assert outcomes[(3, "none")].ok and outcomes[(3, "none")].attempts == 2
    for index in (0, 2, 4):
        assert outcomes[(index, "none")].ok and outcomes[(index, "none")].attempts == 1
    with pytest.raises(CampaignError, match="timeout must be > 0"):
        run_tasks(seeded_task, [], ProcessBackend(1), task_timeout_s=0)


def test_invalid_results_are_errors_with_a_clear_message() -> None:
    outcomes = by_key(run_tasks(bad_result_task, make_tasks(4), ProcessBackend(2)))
    assert "must return a mapping" in outcomes[(0, "none")].error
    assert "'outcome'" in outcomes[(1, "none")].error
    assert "reserved field(s): seed" in outcomes[(2, "none")].error
    last = outcomes[(3, "none")]
    assert last.ok and last.result == {"outcome": "reached_goal", "value": None}


def test_closing_the_iterator_early_stops_the_workers(tmp_path: Path) -> None:
    run_fn = functools.partial(traced_task, str(tmp_path), {}, 0.3)
    iterator = run_tasks(run_fn, make_tasks(8), ProcessBackend(2))
    first = next(iterator)
    assert first.ok
    iterator.close()
    workers = pids(tmp_path)
    assert workers
    for pid in workers:
        assert wait_until(lambda pid=pid: not alive(pid), 5.0), f"worker {pid} still alive"
    assert sum(completions(tmp_path, i, "none") for i in range(8)) < 8


def test_duplicate_tasks_and_bad_settings_are_refused() -> None:
    task = make_tasks(1)[0]
    with pytest.raises(CampaignError, match="twice"):
        list(run_tasks(seeded_task, [task, task], ProcessBackend(1)))
    with pytest.raises(CampaignError, match="workers"):
        ProcessBackend(0)
    with pytest.raises(CampaignError, match="max_attempts"):
        run_tasks(seeded_task, [task], ProcessBackend(1), max_attempts=0)


class _FakeProcess:
    def __init__(self, exitcode: int | None) -> None:
        self.exitcode = exitcode


def test_death_message_names_the_culprit_not_the_terminated_neighbours() -> None:
    term = -signal.SIGTERM
    assert _death_message([_FakeProcess(term), _FakeProcess(-9)]) == (
        "worker process died: killed by SIGKILL"
    )
    assert _death_message([_FakeProcess(term)]) == "worker process died: killed by SIGTERM"
    assert _death_message([_FakeProcess(7)]) == "worker process died: exit code 7"
    assert _death_message([]) == "worker process died abruptly"
    assert os.getpid() > 0
