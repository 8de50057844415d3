"""Cooperative surveillance (issue 18): an ADS-B receiver, ``kind = "adsb"`` in the scenario's
``[[sensors]]``.

Only obstacles that carry a transponder broadcast: an ``[[obstacles]]`` table with ``adsb =
true`` (default false; trees, masts and the generated forest never do). Each broadcasting
obstacle is one target with its own 24-bit address (``0xA00000 + id``, the ICAO range of the
United States, stated only so that the log reads like one).

Report model (stated, per target and report, in this order):

1. Timing: target ``k`` transmits at ``t = phase_k + j / rate_hz`` (``j`` = 0, 1, ...), its phase
   uniform in one period, drawn once from the target's stream; DO-260B's airborne position and
   velocity squitters go out about twice a second (0.4-0.6 s apart), a receiver decodes 1-2 Hz
   of them: ``rate_hz`` in [0.5, 2].
2. Latency: the report received at ``t`` describes the target at ``t - latency_s`` (default
   0.6 s, the uncompensated latency FAA 14 CFR 91.227(c) allows; total latency <= 2 s there).
3. Reception: a report is received when the target was within ``reception_range_m`` of the
   receiver (3-D distance at ``t``), and is lost with ``dropout_probability`` (a garbled or
   overlapped squitter). A lost report gives no sample: the receiver sees nothing.
4. Position noise, NACp-like: the horizontal error is a circular Gaussian whose 95 % radius is
   the EPU of the NACp category (DO-260B / DO-242A Table 3.2.11a: NACp 8 < 92.6 m, 9 < 30 m,
   10 < 10 m, 11 < 3 m), i.e. ``sigma = EPU / sqrt(2 ln 20)`` per axis (10 m -> 4.1 m);
   vertical noise ``altitude_sigma_m`` (default 2.2 m: the 25 ft quantization of the
   barometric altitude, 7.62 m / sqrt(12)). White noise, report to report (a GNSS error that
   drifts slowly would look steadier; stated simplification).
5. Velocity noise, NACv-like: 95 % horizontal bounds 10, 3, 1, 0.3 m/s for NACv 1-4
   (Table 3.2.12a), Gaussian per axis the same way.

Defaults: NACp 10 (the FAA rule asks NACp >= 8 and NACv >= 1; an SBAS-aided GNSS source reports
10-11: ASSUMED 10), NACv 2, 1 Hz, 5 % lost reports, a 10 km reception range and 0.5 W of power
(both ASSUMED for a small-UAS 1090/978 MHz receiver of the uAvionix pingRX class, a 5 g unit
made for UAVs; its datasheet's range and consumption were not at hand offline. For scale: the
open ADSBee 1421, a dual-band receiver for UAS detect-and-avoid, states about 19 mA at
1.8-3.3 V, under 0.1 W; 0.5 W is the conservative side. Replace them where they matter).

Randomness: target ``k`` (obstacle id ``i``) draws from the named stream ``"sensor.<id>.<i>"``:
one uniform for its phase, then six numbers per transmission (a uniform for the dropout, three
normals for the position, two for the velocity) whether or not it is received, so adding a
target or moving the aircraft never changes another target's numbers.

A report is a sample the loop hands to the strategy like a range return: the receiver's position
as the origin, the unit vector to the reported position as the direction and the distance as the
range (the tracker's hit point is then the reported position), plus the target's address and
reported velocity (:class:`AdsbReport`): the tracker associates it by address
(:mod:`sna.avoidance.detection`). Truth (``truth_obstacle_id``, ``truth_position_enu_m``) is for
evaluation only, as for the laser.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import numpy as np
from pydantic import Field

from sna.config import ConfigModel
from sna.dynamics.interface import AircraftState
from sna.randomness import stream
from sna.sensing.base import SampleBatch
from sna.sensing.faults import Faults
from sna.sensing.laser import interpolate_pose, return_point_enu_m

__all__ = [
    "ADDRESS_BASE",
    "NACP_EPU_M",
    "NACV_BOUND_MPS",
    "AdsbReport",
    "AdsbSample",
    "AdsbSensor",
    "AdsbSpec",
    "sigma_of_95",
    "target_stream_name",
]

NACP_EPU_M = {7: 185.2, 8: 92.6, 9: 30.0, 10: 10.0, 11: 3.0}
"""95 % horizontal position accuracy bound (EPU, m) per NACp (DO-242A Table 3.2.11a)."""
NACV_BOUND_MPS = {1: 10.0, 2: 3.0, 3: 1.0, 4: 0.3}
"""95 % horizontal velocity accuracy bound (m/s) per NACv (DO-242A Table 3.2.12a)."""
ADDRESS_BASE = 0xA00000
"""A target's 24-bit address is this plus its obstacle id."""

_TIME_TOL_S = 1e-9
_VELOCITY_STEP_S = 0.05
Vec3 = tuple[float, float, float]


def sigma_of_95(bound: float) -> float:
    """Per-axis sigma of a circular 2-D Gaussian whose 95 % radius is ``bound``."""
    return bound / math.sqrt(2.0 * math.log(20.0))


def target_stream_name(sensor_id: str, obstacle_id: int) -> str:
    """The named random stream of one target of the receiver ``sensor_id``."""
    return f"sensor.{sensor_id}.{obstacle_id}"


class AdsbSpec(ConfigModel):
    """An ADS-B receiver's table in ``[[sensors]]`` (``kind = "adsb"``)."""

    kind: Literal["adsb"] = "adsb"
    id: str = Field(
        "adsb",
        min_length=1,
        max_length=40,
        pattern=r"^[a-z][a-z0-9_]*$",
        description="names the sensor's topics (/scene/<id>_targets)",
    )
    rate_hz: float = Field(1.0, ge=0.5, le=2.0, description="reports per second per target")
    nacp: int = Field(10, ge=7, le=11, description="position accuracy category (DO-260B)")
    nacv: int = Field(2, ge=1, le=4, description="velocity accuracy category (DO-260B)")
    altitude_sigma_m: float = Field(2.2, ge=0.0, le=50.0, description="vertical noise")
    latency_s: float = Field(0.6, ge=0.0, le=2.0, description="report age at reception")
    dropout_probability: float = Field(0.05, ge=0.0, le=1.0, description="a report is lost")
    reception_range_m: float = Field(10000.0, gt=0.0, le=200000.0, description="3-D range")
    power_w: float = Field(0.5, gt=0.0, le=50.0, description="electrical power (ASSUMED)")
    faults: Faults = Field((), description="scheduled or random faults (sna.sensing.faults)")

    @property
    def position_sigma_m(self) -> float:
        return sigma_of_95(NACP_EPU_M[self.nacp])

    @property
    def velocity_sigma_mps(self) -> float:
        return sigma_of_95(NACV_BOUND_MPS[self.nacv])


class AdsbReport(NamedTuple):
    """What the aircraft's side may read of a report (a :class:`~sna.sensing.laser.
    PerceivedSample` with the address and the reported velocity): reception time, receiver
    position, unit vector to the reported position, its distance, address, velocity (ENU)."""

    t_s: float
    origin_enu_m: Vec3
    direction_enu: Vec3
    range_m: float | None
    address: int
    velocity_enu_mps: Vec3


@dataclass(frozen=True, slots=True)
class AdsbSample:
    """One received report; truth fields (``truth_*``) for evaluation only."""

    t_s: float
    origin_enu_m: Vec3
    direction_enu: Vec3
    range_m: float | None
    address: int
    velocity_enu_mps: Vec3
    truth_obstacle_id: int
    truth_position_enu_m: Vec3
    truth_range_m: float
    dropped: bool = False

    @property
    def has_return(self) -> bool:
        return self.range_m is not None

    @property
    def point_enu_m(self) -> Vec3 | None:
        """The reported position (ENU m)."""
        return return_point_enu_m(self.origin_enu_m, self.direction_enu, self.range_m)

    @property
    def perceived(self) -> AdsbReport:
        return AdsbReport(
            self.t_s,
            self.origin_enu_m,
            self.direction_enu,
            self.range_m,
            self.address,
            self.velocity_enu_mps,
        )


class _Target:
    """One broadcasting obstacle: its truth motion, its stream, its next transmission."""

    __slots__ = ("_j", "address", "obstacle", "period_s", "phase_s", "rng")

    def __init__(self, obstacle: Any, rng: np.random.Generator, rate_hz: float) -> None:
        self.obstacle = obstacle
        self.address = ADDRESS_BASE + int(obstacle.id)
        self.rng = rng
        self.period_s = 1.0 / rate_hz
        self.phase_s = float(rng.random()) * self.period_s
        self._j = 0

    @property
    def next_time_s(self) -> float:
        return self.phase_s + self._j * self.period_s

    def position_enu_m(self, t_s: float) -> Vec3:
        ref = self.obstacle.reference_enu_m
        d = self.obstacle.motion.displacement_enu_m(t_s)
        return (ref[0] + d[0], ref[1] + d[1], ref[2] + d[2])

    def velocity_enu_mps(self, t_s: float) -> Vec3:
        h = _VELOCITY_STEP_S
        a, b = self.position_enu_m(t_s - h), self.position_enu_m(t_s + h)
        return ((b[0] - a[0]) / (2 * h), (b[1] - a[1]) / (2 * h), (b[2] - a[2]) / (2 * h))


class AdsbSensor:
    """A :class:`~sna.sensing.base.Sensor`: every broadcasting obstacle's reports due in a
    dynamics step, in time order (see the module docstring). No beam: ``mount`` is None."""

    kind = "adsb"
    mount = None
    __slots__ = ("id", "power_w", "spec", "targets")

    def __init__(self, spec: AdsbSpec, targets: tuple[_Target, ...]) -> None:
        self.id = spec.id
        self.spec = spec
        self.targets = targets
        self.power_w = spec.power_w

    @classmethod
    def from_spec(cls, spec: AdsbSpec, context: Any) -> AdsbSensor:
        """The receiver of ``spec``; its targets are the scenario's obstacles with ``adsb`` and
        the encounter model's intruders when its ``adsb`` is true."""
        from sna.encounters.model import transponder_ids

        world = context.world
        ids = [o.id for o in context.scenario.obstacles if getattr(o, "adsb", False)]
        ids += transponder_ids(context.scenario)  # intruders of [encounters] with adsb = true
        targets = tuple(
            _Target(
                world.by_id(i), stream(context.seed, target_stream_name(spec.id, i)), spec.rate_hz
            )
            for i in sorted(ids)
        )
        return cls(spec, targets)

    def samples_between(self, before: AircraftState, after: AircraftState) -> SampleBatch:
        """Every report received in ``(before.t_s, after.t_s]``, in time order."""
        due: list[tuple[float, int, _Target]] = []
        horizon = after.t_s + _TIME_TOL_S
        for k, target in enumerate(self.targets):
            while target.next_time_s <= horizon:
                due.append((target.next_time_s, k, target))
                target._j += 1
        due.sort(key=lambda item: (item[0], item[1]))
        samples: list[AdsbSample] = []
        poses: list[AircraftState] = []
        for t_s, _, target in due:
            t = max(t_s, before.t_s)
            pose = interpolate_pose(before, after, t)
            sample = self._report(target, pose, t)
            if sample is not None:
                samples.append(sample)
                poses.append(pose)
        return SampleBatch(self.id, samples, poses)

    def _report(self, target: _Target, pose: AircraftState, t_s: float) -> AdsbSample | None:
        """One transmission at ``t_s``: received (a sample) or not (None). Draws six numbers."""
        spec = self.spec
        rng = target.rng
        u = float(rng.random())
        z = rng.standard_normal(5)
        true_now = target.position_enu_m(t_s)
        origin = (pose.east_m, pose.north_m, pose.up_m)
        if math.dist(origin, true_now) > spec.reception_range_m or u < spec.dropout_probability:
            return None
        t_age = t_s - spec.latency_s
        seen = target.position_enu_m(t_age)
        vel = target.velocity_enu_mps(t_age)
        sp, sv = spec.position_sigma_m, spec.velocity_sigma_mps
        reported = (
            seen[0] + sp * float(z[0]),
            seen[1] + sp * float(z[1]),
            seen[2] + spec.altitude_sigma_m * float(z[2]),
        )
        velocity = (vel[0] + sv * float(z[3]), vel[1] + sv * float(z[4]), vel[2])
        rel = (reported[0] - origin[0], reported[1] - origin[1], reported[2] - origin[2])
        r = math.sqrt(rel[0] ** 2 + rel[1] ** 2 + rel[2] ** 2)
        direction = (rel[0] / r, rel[1] / r, rel[2] / r) if r > 1e-9 else (1.0, 0.0, 0.0)
        return AdsbSample(
            t_s,
            origin,
            direction,
            r,
            target.address,
            velocity,
            int(target.obstacle.id),
            true_now,
            math.dist(origin, true_now),
        )
