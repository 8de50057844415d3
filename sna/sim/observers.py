"""Observers of a run: they watch, they never feed back (the flight is the same without them).

The loop knows no observer by type: it hands every :class:`Observer` the same calls —

- ``on_start(flight)`` once, before the first step;
- ``on_path(flight, path)`` when a strategy swaps a new path into the follower;
- ``on_events(flight, events)`` with the strategy's detections, advisories and manoeuvres;
- ``on_samples(flight, batch)`` with each sensor's samples of a step;
- ``on_step(flight)`` after each dynamics step, once the loop's own checks have run;
- ``on_finish(flight, result)`` with the result; it may return the result amended;
- ``on_abort(flight)`` instead, when the run stops on a bug or an interrupt.

Each observer keeps its own rates (the log its topics' rates, the metrics the control rate).
:class:`MetricsObserver` measures what ``result.json`` reports; :class:`LogObserver` writes the
MCAP log; its writer also feeds a live stream (encoded once, two sinks). Any other sink is one
more observer.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from sna.avoidance.adapted_path import Advisory, Manoeuvre
from sna.avoidance.detection import Detection
from sna.avoidance.strategy import events_to_json
from sna.dynamics.interface import AircraftState
from sna.paths.bezier import BezierPath
from sna.sensing.base import SampleBatch
from sna.sim.result import Outcome, RunResult, finite_or_none
from sna.world.separation import time_to_go_s as truth_time_to_go_s
from sna.world.shapes import STATIC

if TYPE_CHECKING:
    from sna.sim.loop import Flight

__all__ = ["TRACKING_SETTLE_S", "LogObserver", "MetricsObserver", "Observer", "path_points"]

TRACKING_SETTLE_S = 10.0
"""Tracking errors are counted from this time on (the first seconds join the path)."""


class Observer(Protocol):
    """What the loop calls on every observer (see the module docstring)."""

    def on_start(self, flight: Flight) -> None: ...

    def on_path(self, flight: Flight, path: BezierPath) -> None: ...

    def on_events(self, flight: Flight, events: tuple[Any, ...]) -> None: ...

    def on_samples(self, flight: Flight, batch: SampleBatch) -> None: ...

    def on_step(self, flight: Flight) -> None: ...

    def on_finish(self, flight: Flight, result: RunResult) -> RunResult: ...

    def on_abort(self, flight: Flight) -> None: ...


class MetricsObserver:
    """What ``result.json`` measures: path length, tracking errors after
    ``TRACKING_SETTLE_S`` at the control rate, the truth separations of every step, the scan
    coverage, the avoidance events (detections get their truth obstacle id from the sample they
    came from, for evaluation) and the rejoin error."""

    def __init__(self) -> None:
        self.n = 0
        self.sum_sq_m2 = 0.0
        self.max_xt_m = 0.0
        self.max_alt_m = 0.0
        self.min_separation_m = math.inf
        self.min_clearance_m = math.inf
        self.coverage_n = 0
        self.coverage_sum = 0.0
        self.path_length_m = 0.0
        self.rejoin_error_m = math.nan
        self.last_step_t_s = math.nan
        """Time of the last step observed (events after it come from the run's end)."""
        self.events: list[Any] = []
        # truth, for evaluation: sample time -> (the sample, its pose); the true time to go is
        # computed at the end, for the returns that became detections only
        self.returns: dict[float, tuple[Any, AircraftState]] = {}

    def on_start(self, flight: Flight) -> None:
        """The truth obstacles by id (for the returns' truth)."""
        self._by_id = {o.id: o for o in flight.context.world.obstacles}

    def on_path(self, flight: Flight, path: BezierPath) -> None:
        """A path swap is not measured (its events are)."""

    def on_events(self, flight: Flight, events: tuple[Any, ...]) -> None:
        """Keep the events; a finished manoeuvre records how far from the original path the
        aircraft is at that moment (``rejoin_error_m``). The records the strategy closes at
        the run's end (:meth:`Flight.finish`, after the last step was observed) were still
        open: the aircraft had not rejoined, and the metric is null (nan)."""
        at_finish = flight.state.t_s == self.last_step_t_s
        for event in events:
            self.events.append(event)
            if isinstance(event, Manoeuvre):
                state = flight.state
                self.rejoin_error_m = (
                    math.nan
                    if at_finish
                    else flight.path.closest_point((state.east_m, state.north_m)).distance_m
                )

    def on_samples(self, flight: Flight, batch: SampleBatch) -> None:
        """The truth of every return (the obstacle it hit, the true time to go to it), for the
        detections' ``obstacle_id`` and ``time_to_go_truth_s``."""
        returns = self.returns
        for sample, pose in zip(batch.samples, batch.poses, strict=True):
            if sample.range_m is not None and sample.t_s not in returns:
                returns[sample.t_s] = (sample, pose)

    def on_step(self, flight: Flight) -> None:
        """Path length, tracking (on control steps), separation and clearance, coverage."""
        previous, state = flight.previous, flight.state
        self.last_step_t_s = state.t_s
        # math.dist of the two points, as hypot of the differences (the same vector norm)
        self.path_length_m += math.hypot(
            previous.east_m - state.east_m,
            previous.north_m - state.north_m,
            previous.up_m - state.up_m,
        )
        if flight.control_step and state.t_s >= TRACKING_SETTLE_S - 1e-9:
            guidance = flight.guidance
            self.n += 1
            xt = guidance.cross_track_m
            self.sum_sq_m2 += xt * xt
            self.max_xt_m = max(self.max_xt_m, abs(xt))
            self.max_alt_m = max(self.max_alt_m, abs(guidance.alt_cmd_msl_m - state.alt_msl_m))
        if not flight.separation_floor_m >= self.min_separation_m:  # else it cannot be lower
            self.min_separation_m = min(self.min_separation_m, flight.separation_m)
        clearance_m = flight.clearance_m
        if clearance_m < self.min_clearance_m:  # min(), without its call
            self.min_clearance_m = clearance_m
        if flight.coverage_updated:
            self.coverage_n += 1
            self.coverage_sum += flight.scan_coverage

    def on_abort(self, flight: Flight) -> None:
        """Nothing to keep."""

    def tracking(self) -> tuple[float | None, float | None, float | None]:
        if self.n == 0:
            return None, None, None
        return math.sqrt(self.sum_sq_m2 / self.n), self.max_xt_m, self.max_alt_m

    def on_finish(self, flight: Flight, result: RunResult) -> RunResult:
        """The measured fields and the avoidance events, against the original path."""
        state = flight.state
        rms, max_xt, max_alt = self.tracking()
        finite = state.is_finite()
        grouped = events_to_json(self.events)
        detection_events = [e for e in self.events if isinstance(e, Detection)]
        for detection, event in zip(grouped["detections"], detection_events, strict=True):
            seen = self.returns.get(event.t_s)
            obstacle_id, tau_s = (
                (None, math.inf) if seen is None else _return_truth(self._by_id, *seen)
            )
            detection["obstacle_id"] = obstacle_id
            detection["time_to_go_truth_s"] = finite_or_none(tau_s)
        # the part of the original path the flight covered: up to the final position's
        # closest point (a run ends within the goal radius, short of the path's end)
        flown_on_original_m = flight.path.closest_point((state.east_m, state.north_m)).s_m
        return dataclasses.replace(
            result,
            path_length_m=self.path_length_m,
            energy_used_wh=state.energy_used_wh if finite else math.nan,
            min_separation_m=self.min_separation_m
            if math.isfinite(self.min_separation_m)
            else None,
            min_terrain_clearance_m=self.min_clearance_m,
            mean_scan_coverage=self.coverage_sum / self.coverage_n if self.coverage_n else None,
            rms_cross_track_m=rms,
            max_cross_track_m=max_xt,
            max_altitude_error_m=max_alt,
            # a run that ended on an obstacle or the ground never rejoined: the metric is null
            rejoin_error_m=(
                math.nan
                if result.outcome in (Outcome.COLLISION, Outcome.GROUND_IMPACT)
                else self.rejoin_error_m
            ),
            detections=tuple(grouped["detections"]),
            advisories=tuple(grouped["advisories"]),
            manoeuvres=tuple(grouped["manoeuvres"]),
            extra_path_m=self.path_length_m - flown_on_original_m,
            sensor_faults=_fault_record(flight, result.sim_time_s),
        )


def _fault_record(flight: Flight, end_s: float) -> tuple[dict[str, Any], ...] | None:
    """The fault windows of the run's sensors (ends clipped at the run's end), or None."""
    records = [getattr(s, "record", None) for s in flight.sensors]
    if all(r is None for r in records):
        return None
    return tuple(
        {**w, "start_s": round(w["start_s"], 6), "end_s": round(min(w["end_s"], end_s), 6)}
        for r in records
        if r is not None
        for w in r
        if w["start_s"] <= end_s
    )


def _return_truth(
    by_id: dict[int, Any], sample: Any, pose: AircraftState
) -> tuple[int | None, float]:
    """The truth side of a return: the obstacle it hit and the true time to go to it
    (:func:`sna.world.separation.time_to_go_s`; inf for the ground or terrain)."""
    oid = sample.truth_obstacle_id
    obstacle = by_id.get(oid) if oid is not None else None
    if obstacle is None:
        return oid, math.inf
    tau_s = truth_time_to_go_s(
        obstacle,
        (pose.east_m, pose.north_m, pose.up_m),
        (pose.v_east_mps, pose.v_north_mps, pose.v_up_mps),
        sample.t_s,
    )
    return oid, tau_s


def path_points(path: BezierPath, flight_up_m: float) -> np.ndarray:
    """The path sampled every 10 m as ENU points at the commanded height."""
    points = path.polyline(10.0)
    return np.hstack([points, np.full((len(points), 1), flight_up_m)])


class LogObserver:
    """The MCAP log of :mod:`sna.telemetry`: the scenario, the aircraft at the state topics'
    rates, every sensor's samples, the paths, the danger map when it changed, the obstacles,
    the events and the outcome."""

    def __init__(self, log_path: Path, live: Any = None, run_id: str = "") -> None:
        self.log_path = log_path
        self.run_id = run_id
        self.live = live
        """A :class:`sna.telemetry.live.LiveStream`: the log's writer hands it every message it
        writes (encoded once, two sinks), so the stream is this observer's second sink."""
        self.logger: Any = None
        self._logged_map_version = -1
        self._primary: str | None = None
        self._extra: set[str] = set()
        self._batched: dict[str, int] = {}

    def on_start(self, flight: Flight) -> None:
        """Open the log: the run's metadata, the planned path and the obstacles."""
        from sna.telemetry import GeoOrigin, PathKind, RunLogger, scene_obstacles
        from sna.telemetry.frames import laser_mount_flu

        loaded = flight.context.loaded
        origin = loaded.scenario.origin
        mounts = [(s.id, s.mount) for s in flight.sensors if s.mount is not None]
        # the first laser logs to /laser/...; every other range sensor to /<id>/...
        lasers = [
            (s.id, s.mount) for s in flight.sensors if s.mount is not None and s.kind == "laser"
        ]
        mount: dict[str, Any] = {}
        if lasers:
            mounts.remove(lasers[0])
            self._primary, first = lasers[0]
            offset, quat = laser_mount_flu(
                first.offset_body_m, first.azimuth_rad, first.elevation_rad
            )
            mount = {
                "laser_offset_flu_m": offset,
                "laser_quat_flu": quat,
                "laser_max_range_m": first.max_range_m,
            }
        logger = RunLogger(
            self.log_path,
            origin=GeoOrigin(origin.lat_deg, origin.lon_deg, origin.alt_msl_m),
            live=self.live,
            **mount,
        )
        for sensor_id, extra in mounts:
            logger.add_range_sensor(sensor_id, extra.max_range_m)
            self._extra.add(sensor_id)
        self._adsb = {s.id for s in flight.sensors if s.kind == "adsb"}
        for sensor_id in sorted(self._adsb):
            logger.add_adsb_receiver(sensor_id)
        self._faults = {s.id: 0 for s in flight.sensors if getattr(s, "record", None) is not None}
        # fans and scanners: all their returns as clouds, their beams together
        self._batched = {
            s.id: len(getattr(s, "mounts", (s.mount,)))
            for s in flight.sensors
            if s.id in self._extra and s.kind != "laser"
        }
        overrides = json.dumps(dict(loaded.overrides), sort_keys=True) if loaded.overrides else None
        logger.open(
            seed=flight.context.seed,
            scenario_name=loaded.scenario.name,
            scenario_text=loaded.text,
            scenario_file_name=loaded.path.name,
            metadata={
                "run_id": self.run_id,
                **({"scenario_overrides": overrides} if overrides else {}),
            },
        )
        logger.log_path(
            0.0, "planned", PathKind.PLANNED, path_points(flight.path, flight.flight_up_m)
        )
        world = flight.context.world
        if world.obstacles:
            logger.log_obstacles(0.0, scene_obstacles(world.obstacles, 0.0))
        self._moving = any(o.motion is not STATIC for o in world.obstacles)
        self.logger = logger
        # the next slots of the step's rate-limited topics, kept here: a step with nothing due
        # (most of them) costs a few comparisons (only on_step writes these topics)
        self._epoch_ns = logger.epoch_ns
        self._grid_ns = logger.next_slot_ns("grid")
        self._moving_ns = logger.next_slot_ns("moving")

    def on_path(self, flight: Flight, path: BezierPath) -> None:
        from sna.telemetry import PathKind

        self.logger.log_path(
            flight.state.t_s, "adapted", PathKind.ADAPTED, path_points(path, flight.flight_up_m)
        )

    def on_events(self, flight: Flight, events: tuple[Any, ...]) -> None:
        for event in events:
            _log_event(self.logger, event, flight.state.t_s)

    def on_samples(self, flight: Flight, batch: SampleBatch) -> None:
        logger = self.logger
        if batch.sensor_id == self._primary:
            logger.log_laser_samples(batch.samples)
        elif batch.sensor_id in self._batched:
            logger.log_range_batch(batch.sensor_id, batch.samples, self._batched[batch.sensor_id])
        elif batch.sensor_id in self._extra:
            for sample in batch.samples:
                logger.log_range_sensor(batch.sensor_id, sample)
        elif batch.sensor_id in self._adsb:
            logger.log_adsb_reports(batch.sensor_id, batch.samples)

    def on_step(self, flight: Flight) -> None:
        """The danger map at its log rate when it changed, the state, the moving obstacles."""
        logger = self.logger
        state = flight.state
        t_s = state.t_s
        t_ns = self._epoch_ns + round(t_s * 1e9)  # as the logger's due checks convert it
        if t_ns >= self._grid_ns:
            strategy = flight.strategy
            version = strategy.map_updates
            if version != self._logged_map_version:
                self._logged_map_version = version
                danger = strategy.danger_map()
                if danger is not None:
                    # the strategy's map is Fig. 9's normalized one (1 free); the log shows danger
                    logger.log_normalized_map(t_s, danger[0], danger[1], danger[2])
                    self._grid_ns = logger.next_slot_ns("grid")
        if t_ns >= logger.state_gate_ns:
            _log_state(logger, flight)
        else:
            logger.last_state = state  # nothing due: only where a detection is marked from
        if self._faults:
            _log_faults(logger, flight, self._faults)
        if self._moving and t_ns >= self._moving_ns:
            from sna.telemetry import scene_obstacles

            logger.log_obstacles(t_s, scene_obstacles(flight.context.world.obstacles, t_s))
            self._moving_ns = logger.next_slot_ns("moving")

    def on_finish(self, flight: Flight, result: RunResult) -> RunResult:
        """The outcome and the result's scalar fields, then close the log."""
        from sna.telemetry import EventLevel

        self.logger.log_outcome(
            result.sim_time_s,
            result.outcome.value,
            {
                k: v
                for k, v in result.to_json().items()
                # the events are in the log already, one by one
                if k
                not in (
                    "versions",
                    "scenario",
                    "detections",
                    "advisories",
                    "manoeuvres",
                    "encounter",
                    "daa",
                )
            },
            level=EventLevel.INFO if result.outcome is Outcome.REACHED_GOAL else EventLevel.WARNING,
        )
        self.logger.close()
        return result

    def on_abort(self, flight: Flight) -> None:
        """Leave the log's ``.part`` as far as it was written (``sna inspect --recover``)."""
        if self.logger is not None:
            self.logger.abandon()


def _log_state(logger: Any, flight: Flight) -> None:
    """The state topics due now, with the extras in ``topics.STATE_EXTRA_FIELDS``' order."""
    state = flight.state
    guidance = flight.guidance
    pilot = flight.pilot
    extras = (
        pilot.bank_cmd_rad,
        pilot.pitch_cmd_rad,
        guidance.course_cmd_rad,
        guidance.alt_cmd_msl_m,
        guidance.airspeed_cmd_mps,
        guidance.cross_track_m,
        state.alt_msl_m - guidance.alt_cmd_msl_m,
        state.airspeed_mps - guidance.airspeed_cmd_mps,
        guidance.along_track_m,
        flight.weave.offset_rad,
        flight.alt_offset_m,
        flight.scan_coverage,
    )
    logger.log_state_values(state, [float(v) for v in extras])


def _log_faults(logger: Any, flight: Flight, logged: dict[str, int]) -> None:
    """A warning on the events topic in the step each fault window begins (its times in the
    text)."""
    from sna.telemetry import EventLevel

    for sensor in flight.sensors:
        if sensor.id not in logged:
            continue
        record: list[dict[str, Any]] = getattr(sensor, "record")  # noqa: B009 (a FaultySensor)
        for window in record[logged[sensor.id] :]:
            text = (
                f"fault {window['kind']} on {sensor.id}: "
                f"{window['start_s']:.2f}-{window['end_s']:.2f} s"
            )
            logger.log_event(flight.state.t_s, EventLevel.WARNING, text, source=sensor.id)
        logged[sensor.id] = len(record)


def _log_event(logger: Any, event: Any, t_s: float) -> None:
    if isinstance(event, Detection):
        logger.log_detection(
            event.t_s,
            event.category.value,
            event.range_m,
            direction=event.direction.value,
            obstacle=f"track {event.track_id}",
        )
    elif isinstance(event, Advisory):
        logger.log_advisory(event.t_s, f"{event.level.value}, range {event.range_m:.1f} m")
    elif isinstance(event, Manoeuvre):
        category = "" if event.category is None else f" category {event.category.value}"
        logger.log_manoeuvre(
            t_s,
            "end",
            f"{event.kind.value}{category} {event.direction.value} "
            f"{event.drift_deg:.1f} deg, {event.t_start_s:.2f}-{event.t_end_s:.2f} s",
        )
