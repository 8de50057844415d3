"""The same campaign on a real Dask cluster: a scheduler and two worker processes on 127.0.0.1."""

from __future__ import annotations

import functools
import json
import os
import socket
import sys
import threading
from pathlib import Path

import pytest
from campaign_tasks import (
    JOB_RUNS,
    JOB_STRATEGIES,
    FailsOnArrival,
    campaign,
    child_processes,
    payload_task,
    pids,
    starts,
    traced_task,
    wait_until,
)

from sna.campaign import rows_without_wall_clock
from sna.campaign.executor import DaskBackend
from sna.errors import CampaignError

distributed = pytest.importorskip("distributed", reason="the dask extra is installed by make test")


@pytest.fixture(scope="module")
def cluster():
    before = set(child_processes())
    with distributed.LocalCluster(
        host="127.0.0.1",
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address="127.0.0.1:0",  # any free port: never a clash on 8787
        silence_logs=40,
    ) as local:
        yield local
    assert wait_until(lambda: set(child_processes()) <= before, 10.0), "Dask workers left behind"


def test_a_dask_campaign_equals_the_local_one(reference_campaign, cluster, tmp_path) -> None:
    trace = tmp_path / "trace"
    trace.mkdir()
    run_fn = functools.partial(traced_task, str(trace), {3: "raise"}, 0.02)
    on_dask = campaign(tmp_path / "dask", run_fn, scheduler=cluster.scheduler_address)
    assert "Dask scheduler" in on_dask.backend
    assert len(on_dask.rows) == JOB_RUNS * len(JOB_STRATEGIES)
    expected = rows_without_wall_clock(reference_campaign.rows)
    got = rows_without_wall_clock(on_dask.rows)
    for want, row in zip(expected, got, strict=True):
        if row["index"] == 3:  # raised on every attempt: retried once, then an error row
            assert row["outcome"] == "error" and row["attempts"] == 2
            assert row["error"] == "ValueError: boom in run 3"
            assert starts(trace, 3, row["strategy"]) == 2
        else:
            assert row == want
    ran_in = pids(trace)  # both Dask worker processes ran tasks, this process none
    assert len(ran_in) == 2 and os.getpid() not in ran_in


def test_workers_that_cannot_load_the_run_function_stop_the_campaign(cluster, tmp_path) -> None:
    run_fn = functools.partial(payload_task, FailsOnArrival())
    with pytest.raises(CampaignError, match="fail to run anything"):
        campaign(tmp_path / "out", run_fn, scheduler=cluster.scheduler_address)
    rows = (tmp_path / "out" / "results.jsonl").read_text().splitlines()
    assert len(rows) < JOB_RUNS * len(JOB_STRATEGIES)  # stopped early, not a file of errors


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_an_unreachable_scheduler_is_a_clear_error(tmp_path: Path) -> None:
    address = f"tcp://127.0.0.1:{_free_port()}"
    with pytest.raises(CampaignError, match="cannot reach the Dask scheduler at tcp://127"):
        DaskBackend(address, timeout_s=1.0)
    with pytest.raises(CampaignError, match="cannot reach"):
        campaign(tmp_path / "out", scheduler=address, scheduler_timeout_s=1.0)
    assert not (tmp_path / "out").exists()


def test_a_missing_dask_extra_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` fails
    with pytest.raises(CampaignError, match=r"install the dask extra"):
        DaskBackend("tcp://127.0.0.1:1", timeout_s=1.0)


def test_losing_the_scheduler_stops_the_campaign_and_keeps_the_rows(tmp_path: Path) -> None:
    out, trace = tmp_path / "out", tmp_path / "trace"
    trace.mkdir()
    before = set(child_processes())
    local = distributed.LocalCluster(
        host="127.0.0.1",
        n_workers=1,
        threads_per_worker=1,
        processes=True,
        dashboard_address="127.0.0.1:0",  # any free port: never a clash on 8787
        silence_logs=50,
    )
    results = out / "results.jsonl"

    def close_after_two_rows() -> None:
        wait_until(lambda: results.exists() and len(results.read_bytes().splitlines()) >= 2, 60)
        local.close()

    closer = threading.Thread(target=close_after_two_rows)
    closer.start()
    try:
        run_fn = functools.partial(traced_task, str(trace), {}, 0.1)
        with pytest.raises(CampaignError, match="lost the workers"):
            campaign(out, run_fn, scheduler=local.scheduler_address, scheduler_timeout_s=5.0)
    finally:
        closer.join(timeout=60)
        local.close()
    rows = results.read_text().splitlines()
    assert len(rows) >= 2
    assert all(json.loads(line)["outcome"] != "error" for line in rows)
    assert wait_until(lambda: set(child_processes()) <= before, 10.0), "Dask workers left behind"
