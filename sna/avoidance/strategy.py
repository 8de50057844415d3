"""The avoidance strategy interface the simulation loop talks to (issue 6, section 6).

Contract with the loop (the only place that knows time):

1. for every laser sample, in time order: ``strategy.on_sample(sample.perceived, pose)`` with the
   aircraft's state at the sample's time (never the truth fields of the sample);
2. at each guidance step: ``decision = strategy.update(state)``; when ``decision.path`` is not
   None, swap it into the path follower (``sna.guidance.path_follower.swap_path``); add
   ``decision.altitude_offset_m`` to the mission's altitude command; append
   ``decision.events`` to the run's record;
3. at the end of the run: ``strategy.finish(t_s)`` returns the records still open (a drift, a
   rejoin or a climb in progress), ended at ``t_s``.

:func:`events_to_json` groups events into the result's ``detections``, ``advisories`` and
``manoeuvres`` lists (the loop adds ``obstacle_id`` to detections from the truth side).

Strategies: ``none`` (:class:`NoAvoidance`) and ``adapted_path`` (:class:`AdaptedPathStrategy`,
section IV.A). ``distance_transform`` and ``combined`` (IV.B, the map and replanning) implement the
same :class:`Strategy` protocol in their own modules; :data:`sna.registry.STRATEGIES` names them
all (the one list of strategies: the schema, the CLI and campaigns read it).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from sna.avoidance.adapted_path import (
    AdaptedPathConfig,
    Advisory,
    AvoidanceState,
    Event,
    Manoeuvre,
    avoidance_finish,
    avoidance_on_sample,
    avoidance_start,
    avoidance_update,
)
from sna.avoidance.categories import CategoryTable, Direction
from sna.avoidance.detection import Detection, DetectionConfig
from sna.dynamics.interface import AircraftState
from sna.paths.bezier import BezierPath
from sna.sensing.laser import PerceivedSample

if TYPE_CHECKING:
    from sna.scenario import Scenario
    from sna.sim.build import BuildContext

DangerMap = tuple[np.ndarray, tuple[float, float], float]
"""A strategy's danger map for the log: (values 0..1 [row north, col east], ENU origin of
cell (0, 0)'s south-west corner, cell size in m)."""

__all__ = [
    "AdaptedPathStrategy",
    "BaseStrategy",
    "DangerMap",
    "Decision",
    "Event",
    "NoAvoidance",
    "Strategy",
    "adapted_path_config",
    "build_adapted_path",
    "build_none",
    "event_to_json",
    "events_to_json",
]


class Decision(NamedTuple):
    """What a strategy tells the loop at one update."""

    path: BezierPath | None
    """A new path to swap into the follower, or None to keep the current one."""
    altitude_offset_m: float
    """Metres to add to the mission's altitude command (>= 0; vertical avoidance)."""
    events: tuple[Event, ...]
    """Detections, advisories and finished manoeuvre records since the last update, in order."""


_NO_DECISION = Decision(None, 0.0, ())
_new_tuple = tuple.__new__


@runtime_checkable
class Strategy(Protocol):
    """A pluggable avoidance strategy: explicit state inside, perceived samples in.

    ``initial_path``: the path to fly from t = 0 (an offline plan), or None for the planned
    one. ``map_updates`` counts changes of the strategy's map and ``danger_map()`` returns it
    for the log (None for a strategy without a map). :class:`BaseStrategy` has all defaults.
    """

    @property
    def initial_path(self) -> BezierPath | None: ...

    @property
    def map_updates(self) -> int: ...

    def danger_map(self) -> DangerMap | None: ...

    def on_sample(self, sample: PerceivedSample, aircraft: AircraftState) -> None:
        """Take one laser sample (perceived fields only) with the aircraft's state at its time."""
        ...

    def update(self, aircraft: AircraftState) -> Decision:
        """Decide at the aircraft's current state."""
        ...

    def finish(self, t_s: float) -> tuple[Event, ...]:
        """End of the run: the manoeuvre records still open, ended at ``t_s``."""
        ...


class BaseStrategy:
    """Defaults of the :class:`Strategy` protocol for a strategy without a map or an offline
    plan: subclass it and override what the strategy does."""

    @property
    def initial_path(self) -> BezierPath | None:
        """No offline plan: fly the planned path."""
        return None

    @property
    def map_updates(self) -> int:
        """No map: it never changes."""
        return 0

    def danger_map(self) -> DangerMap | None:
        """No map to log."""
        return None


class NoAvoidance(BaseStrategy):
    """Strategy ``none``: never deviates, never warns (the baseline of campaigns)."""

    def on_sample(self, sample: PerceivedSample, aircraft: AircraftState) -> None:
        """Ignore the sample."""

    def update(self, aircraft: AircraftState) -> Decision:
        """No path, no offset, no events."""
        return _NO_DECISION

    def finish(self, t_s: float) -> tuple[Event, ...]:
        """Nothing is ever open."""
        return ()


class AdaptedPathStrategy(BaseStrategy):
    """Strategy ``adapted_path``: section IV.A (:mod:`sna.avoidance.adapted_path`), a thin
    holder of the pure manager's :class:`~sna.avoidance.adapted_path.AvoidanceState`."""

    __slots__ = ("config", "state")

    def __init__(self, original: BezierPath, config: AdaptedPathConfig | None = None) -> None:
        self.config = AdaptedPathConfig() if config is None else config
        self.state: AvoidanceState = avoidance_start(original)

    def on_sample(self, sample: PerceivedSample, aircraft: AircraftState) -> None:
        """Classify, track and decide on one perceived return (a sample without one only
        tells the tracker where space is free)."""
        self.state = avoidance_on_sample(self.state, sample, aircraft, self.config)

    def update(self, aircraft: AircraftState) -> Decision:
        """Hand out the queued decisions; rejoin / climb bookkeeping."""
        self.state, out = avoidance_update(self.state, aircraft, self.config)
        # AvoidanceOutput's fields are Decision's (path, offset, events): tuple.__new__ skips
        # the NamedTuple's keyword handling (once per control tick)
        return _new_tuple(Decision, out)

    def finish(self, t_s: float) -> tuple[Event, ...]:
        """Close the open records at ``t_s``."""
        self.state, events = avoidance_finish(self.state, t_s)
        return events


def adapted_path_config(scenario: Scenario) -> AdaptedPathConfig:
    """Section IV.A's configuration from the scenario's ``[avoidance]`` (Table 2 in degrees,
    converted here)."""
    spec = scenario.avoidance
    table = CategoryTable.from_degrees(
        near_m=spec.near_m,
        far_m=spec.far_m,
        drift_i_deg=spec.drift_i_deg,
        drift_ii_deg=spec.drift_ii_deg,
        drift_iii_deg=spec.drift_iii_deg,
        ra_time_to_go_s=spec.ra_time_to_go_s,
        ta_time_to_go_s=spec.ta_time_to_go_s,
    )
    return AdaptedPathConfig(
        table=table,
        detection=DetectionConfig(ground_ref_up_m=0.0),
        kappa_threshold_1pm=spec.kappa_threshold_1pm,
        default_side=Direction(spec.default_side),
        clearance_m=spec.clearance_m,
        pull_up_time_s=spec.pull_up_time_s,
        climb_rate_mps=spec.climb_rate_mps,
        max_drift_rad=math.radians(spec.max_deviation_deg),
        bank_limit_rad=scenario.autopilot.bank_limit_rad,
    )


def build_none(context: BuildContext) -> NoAvoidance:
    """The registry's factory of strategy ``none``."""
    return NoAvoidance()


def build_adapted_path(context: BuildContext) -> AdaptedPathStrategy:
    """The registry's factory of strategy ``adapted_path`` around the planned path."""
    return AdaptedPathStrategy(context.path, adapted_path_config(context.scenario))


def _num(value: float) -> float | None:
    return round(float(value), 6) if math.isfinite(value) else None


def _vec(value: tuple[float, ...]) -> list[float]:
    return [round(float(c), 6) for c in value]


def event_to_json(event: Event) -> dict[str, Any]:
    """One event as the JSON-ready dict of result.json (keys of issue 6, section 7; infinite
    values become null)."""
    if isinstance(event, Detection):
        return {
            "t_s": _num(event.t_s),
            "range_m": _num(event.range_m),
            "category": event.category.value,
            "direction": event.direction.value,
            "kappa_per_m": _num(event.kappa_per_m),
            "position_enu_m": _vec(event.position_enu_m),
            "hit_enu_m": _vec(event.hit_enu_m),
            "track_id": int(event.track_id),
            "time_to_go_s": _num(event.time_to_go_s),
            "moving": bool(event.moving),
        }
    if isinstance(event, Advisory):
        return {"t_s": _num(event.t_s), "level": event.level.value, "range_m": _num(event.range_m)}
    if isinstance(event, Manoeuvre):
        return {
            "t_start_s": _num(event.t_start_s),
            "t_end_s": _num(event.t_end_s),
            "kind": event.kind.value,
            "category": None if event.category is None else event.category.value,
            "direction": event.direction.value,
            "drift_deg": _num(event.drift_deg),
        }
    raise TypeError(f"not an avoidance event: {event!r}")


def events_to_json(events: tuple[Event, ...] | list[Event]) -> dict[str, list[dict[str, Any]]]:
    """Events grouped into ``detections``, ``advisories`` and ``manoeuvres`` (each in order)."""
    out: dict[str, list[dict[str, Any]]] = {"detections": [], "advisories": [], "manoeuvres": []}
    for event in events:
        key = (
            "detections"
            if isinstance(event, Detection)
            else "advisories"
            if isinstance(event, Advisory)
            else "manoeuvres"
        )
        out[key].append(event_to_json(event))
    return out
