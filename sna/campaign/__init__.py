"""Monte Carlo campaigns: many runs sampled from one seed, on local processes or Dask.

``run_campaign(spec, run_fn, out_dir, runs=..., strategies=..., scenario_text=...)`` samples
the per-run scenario overrides (:mod:`~sna.campaign.distributions`), derives per-run seeds
(:mod:`~sna.campaign.seeds`), runs every (run, strategy) pair with retries and crash isolation
(:mod:`~sna.campaign.executor`), appends rows durably (:mod:`~sna.campaign.store`) and writes the
summary and report (:mod:`~sna.campaign.stats`, :mod:`~sna.campaign.report`).
"""

from sna.campaign.distributions import (
    CampaignDefinition,
    CampaignSpec,
    Choice,
    Constant,
    Distribution,
    IntRange,
    Normal,
    Uniform,
    campaign_from_table,
    distribution_from_table,
)
from sna.campaign.executor import CampaignTask, TaskOutcome, run_tasks
from sna.campaign.runner import CampaignResult, campaign_task, rows_without_wall_clock, run_campaign
from sna.campaign.seeds import run_seed, run_seed_sequence

__all__ = [
    "CampaignDefinition",
    "CampaignResult",
    "CampaignSpec",
    "CampaignTask",
    "Choice",
    "Constant",
    "Distribution",
    "IntRange",
    "Normal",
    "TaskOutcome",
    "Uniform",
    "campaign_from_table",
    "campaign_task",
    "distribution_from_table",
    "rows_without_wall_clock",
    "run_campaign",
    "run_seed",
    "run_seed_sequence",
    "run_tasks",
]
