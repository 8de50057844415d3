"""Campaign runs of sna scenarios: the bridge between the generic campaign machinery
(:mod:`sna.campaign.runner`) and the simulation (:mod:`sna.sim`).

A campaign is a scenario file with a ``[campaign]`` section. Run ``i`` flies the scenario with
the run seed ``run_seed(campaign.seed, i)`` and the overrides sampled for that seed
(``[campaign.vary]``: dotted scenario paths); every strategy flies the same run (common random
numbers) with ``avoidance.strategy`` set to it. :func:`campaign_run` is what a worker calls;
``sna run SCENARIO --campaign-run i`` calls the same function, so it replays run ``i`` exactly.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from sna.campaign.distributions import CampaignDefinition, campaign_from_table
from sna.campaign.executor import CampaignTask
from sna.campaign.runner import campaign_task
from sna.errors import CampaignError, ScenarioError
from sna.registry import STRATEGIES
from sna.scenario import LoadedScenario, parse_scenario

__all__ = [
    "STRATEGY_PATH",
    "campaign_definition",
    "campaign_inputs_sha256",
    "campaign_run",
    "compile_kernels",
    "loaded_for_task",
    "task_for_run",
]

STRATEGY_PATH = "avoidance.strategy"


def campaign_definition(loaded: LoadedScenario) -> CampaignDefinition:
    """The scenario's ``[campaign]`` section, checked against the scenario itself: run 0's
    sampled overrides must make a valid scenario (so a misspelt path fails before a campaign
    starts, naming the path)."""
    table = tomllib.loads(loaded.text).get("campaign")
    if table is None:
        raise CampaignError(f"{loaded.path}: campaign: the scenario has no [campaign] section")
    try:
        definition = campaign_from_table(table)
    except CampaignError as error:
        raise CampaignError(f"{loaded.path}: {error}") from None
    for strategy in definition.strategies or ():
        _check_strategy(loaded, strategy)
    probe = campaign_task(definition.spec, 0, "none")
    try:
        loaded_for_task(loaded.text, str(loaded.path), probe)
    except ScenarioError as error:
        raise CampaignError(f"{error.problems[0]} (as set by [campaign.vary])") from None
    except (KeyError, IndexError, TypeError) as error:
        raise CampaignError(
            f"{loaded.path}: campaign.vary: a path does not exist in the scenario ({error!s})"
        ) from None
    return definition


def _check_strategy(loaded: LoadedScenario, strategy: str) -> None:
    if strategy not in STRATEGIES:  # the registry of strategies
        known = ", ".join(STRATEGIES.kinds())
        raise CampaignError(f"{loaded.path}: strategies: must be among {known}, got {strategy!r}")


_KERNEL_MODULES = (
    "sna.paths.bezier",
    "sna.world.raycast",
    "sna.world.separation",
    "sna.sensing.coverage",
    "sna.sensing.laser_batch",
    "sna.mapping.distance",
    "sna.mapping.occupancy",
    "sna.mapping.incremental",
    "sna.avoidance.grid_search",
    "sna.encounters.cpa_kernel",
)


def compile_kernels() -> None:
    """Compile every numba kernel of a flight now (several seconds, once). Called in the
    campaign's parent before its workers fork, so that they inherit the compiled code instead
    of each compiling it again or loading it from the disk cache (:mod:`sna.kernel_cache`)."""
    import importlib

    for name in _KERNEL_MODULES:
        importlib.import_module(name).compile_kernels()


def loaded_for_task(text: str, source: str, task: CampaignTask) -> LoadedScenario:
    """The scenario of ``task``: its overrides and strategy applied, then validated."""
    overrides: dict[str, Any] = dict(task.overrides)
    overrides[STRATEGY_PATH] = task.strategy
    return LoadedScenario(
        parse_scenario(text, source, overrides),
        Path(source),
        text,
        tuple(sorted(overrides.items())),
    )


def campaign_inputs_sha256(loaded: LoadedScenario) -> str:
    """What a campaign's rows depend on besides its scenario text and parameters: the files its
    runs read (:func:`sna.sim.build.input_files_sha256`) and the library versions."""
    import hashlib
    import json

    from sna.sim.build import input_files_sha256
    from sna.sim.result import versions

    record = {"files": input_files_sha256(loaded), "versions": versions()}
    return hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()


def campaign_run(text: str, source: str, task: CampaignTask) -> dict[str, Any]:
    """Fly one campaign task (in a worker): the run's result fields (``versions`` and the
    echoed ``scenario`` name aside)."""
    from sna.sim import run_scenario

    loaded = loaded_for_task(text, source, task)
    log_path = None if task.log_path is None else Path(task.log_path)
    if log_path is not None:
        log_path.parent.mkdir(parents=True, exist_ok=True)
    result = run_scenario(loaded, seed=task.seed, log_path=log_path)
    fields = result.to_json()
    fields.pop("versions", None)
    fields.pop("scenario", None)
    detections = fields.get("detections") or []
    fields["detection_range_m"] = detections[0]["range_m"] if detections else None
    return fields


def task_for_run(loaded: LoadedScenario, index: int, strategy: str | None) -> CampaignTask:
    """The task a campaign ran as run ``index`` (``strategy`` default: the scenario's own)."""
    definition = campaign_definition(loaded)
    if index < 0:
        raise CampaignError(f"--campaign-run: must be >= 0, got {index}")
    strategy = loaded.scenario.avoidance.strategy if strategy is None else strategy
    _check_strategy(loaded, strategy)
    return campaign_task(definition.spec, index, strategy)
