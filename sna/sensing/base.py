"""What every sensor is to the loop: a :class:`Sensor` that hands over, once per dynamics step,
every sample due in that step as one :class:`SampleBatch`.

A sensor is registered by ``kind`` in :data:`sna.registry.SENSORS` with its config model (its
table in the scenario's ``[[sensors]]``) and a factory ``factory(spec, context) -> Sensor``.
Samples keep truth and perception apart: a sample's ``perceived`` is what mapping and avoidance
may read; ``truth_obstacle_id`` is for evaluation only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from sna.dynamics.interface import AircraftState

__all__ = ["RangeMount", "SampleBatch", "Sensor"]


class RangeMount(NamedTuple):
    """Where a range sensor sits and looks (for the log's frames): body FRD offset (m), boresight
    azimuth (> 0 right) and elevation (> 0 up) in radians, and its range (m)."""

    offset_body_m: tuple[float, float, float]
    azimuth_rad: float
    elevation_rad: float
    max_range_m: float


class SampleBatch(NamedTuple):
    """The samples of one sensor due in one dynamics step, in time order, each with the
    aircraft's pose at its time. The array views are built on first use only."""

    sensor_id: str
    samples: Sequence[Any]
    poses: Sequence[AircraftState]

    def __len__(self) -> int:
        return len(self.samples)

    @property
    def t_s(self) -> np.ndarray:
        """Sample times (s)."""
        return np.array([s.t_s for s in self.samples], dtype=float)

    @property
    def range_m(self) -> np.ndarray:
        """Measured ranges (m), NaN where a sample has no return."""
        return np.array(
            [math.nan if s.range_m is None else s.range_m for s in self.samples], dtype=float
        )

    @property
    def points_enu_m(self) -> np.ndarray:
        """Return points (ENU m), shape (n, 3); NaN rows where there is no return."""
        rows = [s.point_enu_m or (math.nan, math.nan, math.nan) for s in self.samples]
        return np.array(rows, dtype=float).reshape(len(rows), 3)


@runtime_checkable
class Sensor(Protocol):
    """A sensor of the aircraft, stepped by the loop.

    ``samples_between(before, after)`` returns every sample due in ``(before.t_s, after.t_s]``,
    taken at its exact time from poses interpolated between the two dynamics states.
    ``mount`` is None for a sensor without a beam (nothing to draw in the 3D view).
    """

    id: str
    kind: str

    @property
    def mount(self) -> RangeMount | None: ...

    def samples_between(self, before: AircraftState, after: AircraftState) -> SampleBatch: ...
