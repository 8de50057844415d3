"""A campaign in its own process, for the kill-and-resume test:
``python campaign_job.py OUT_DIR TRACE_DIR``."""

from __future__ import annotations

import functools
import sys

from campaign_tasks import JOB_RUNS, JOB_SCENARIO_TEXT, JOB_STRATEGIES, job_spec, traced_task

from sna.campaign import run_campaign


def main(out_dir: str, trace_dir: str) -> int:
    run_fn = functools.partial(traced_task, trace_dir, {}, 0.1)
    run_campaign(
        job_spec(),
        run_fn,
        out_dir,
        runs=JOB_RUNS,
        strategies=JOB_STRATEGIES,
        scenario_text=JOB_SCENARIO_TEXT,
        workers=2,
        resume=False,  # a fresh folder: --resume is refused where there is no campaign
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
