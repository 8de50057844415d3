"""One run: the builder (:mod:`sna.sim.build`), the loop and its rate table
(:mod:`sna.sim.loop`), the observers (:mod:`sna.sim.observers`) and the result
(:mod:`sna.sim.result`).

``run_scenario(loaded)`` flies a loaded scenario; :func:`sna.api.run` is the friendlier entry
point for notebooks and scripts.
"""

from sna.avoidance.strategy import adapted_path_config
from sna.sim.build import BuildContext, aircraft_root, build_backend, build_strategy, prepare
from sna.sim.loop import (
    AIRCRAFT_RADIUS_M,
    COVERAGE_SAMPLE_HZ,
    GROUND_CONTACT_HEIGHT_M,
    Flight,
    RateTable,
    Task,
    run_scenario,
)
from sna.sim.observers import TRACKING_SETTLE_S, LogObserver, MetricsObserver, Observer
from sna.sim.result import Outcome, RunResult, versions

__all__ = [
    "AIRCRAFT_RADIUS_M",
    "COVERAGE_SAMPLE_HZ",
    "GROUND_CONTACT_HEIGHT_M",
    "TRACKING_SETTLE_S",
    "BuildContext",
    "Flight",
    "LogObserver",
    "MetricsObserver",
    "Observer",
    "Outcome",
    "RateTable",
    "RunResult",
    "Task",
    "adapted_path_config",
    "aircraft_root",
    "build_backend",
    "build_strategy",
    "prepare",
    "run_scenario",
    "versions",
]
