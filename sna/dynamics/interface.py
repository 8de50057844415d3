"""The interface every dynamics backend shares.

Frames and units, fixed for the whole project:

- World frame: local ENU about the scenario origin (x east, y north, z up), metres. The paper's
  (x, y) plane is ENU's (east, north).
- Attitude: Euler angles of the body frame FRD (x forward, y right, z down) relative to the
  local NED frame, in radians. ``heading_rad`` is the aviation heading (yaw), clockwise from
  north; in ENU the nose points along (sin heading, cos heading).
- Body rates p, q, r about the FRD axes, rad/s.
- Control positions are normalized: aileron, elevator, rudder in [-1, 1] (positive = right roll,
  nose down, nose left, as in JSBSim's sign convention for ``fcs/*-cmd-norm``), throttle in [0, 1].

``AircraftState`` is a ``NamedTuple`` rather than a frozen dataclass on purpose: it is built once
per dynamics step in the hot loop, where a frozen dataclass costs about 2.2 µs against 0.3 µs for
a tuple (measured on the 2-core machines, 22 fields). It is just as immutable.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Protocol, TypeVar

import numpy as np

__all__ = ["SERVO_LAG_S", "SERVO_RATE_NORM_PER_S", "AircraftState", "Dynamics", "SurfaceCommand"]

SERVO_LAG_S = 0.05
"""The control-surface servos' first-order time constant (bandwidth 20 rad/s, 3.2 Hz): a
digital hobby servo of the 0.1 s/60° class for small moves. Flown by the JSBSim adapter and
used by the autopilot's design plant (:mod:`sna.autopilot.design`)."""
SERVO_RATE_NORM_PER_S = 25.0
"""The servos' rate limit in normalized travel per second: full throw (−1 to 1) in 0.08 s,
i.e. 500°/s on a ±20° surface (0.12 s/60°)."""


class AircraftState(NamedTuple):
    """The aircraft's state as the rest of sna sees it: SI units, ENU world frame."""

    t_s: float
    east_m: float
    north_m: float
    up_m: float
    v_east_mps: float
    v_north_mps: float
    v_up_mps: float
    roll_rad: float
    pitch_rad: float
    heading_rad: float
    p_radps: float
    q_radps: float
    r_radps: float
    airspeed_mps: float
    alpha_rad: float
    beta_rad: float
    alt_msl_m: float
    aileron_norm: float
    elevator_norm: float
    rudder_norm: float
    throttle_norm: float
    battery_soc: float
    battery_power_w: float
    energy_used_wh: float

    @property
    def pos_enu_m(self) -> np.ndarray:
        """Position in the world frame, shape (3,)."""
        return np.array((self.east_m, self.north_m, self.up_m))

    @property
    def vel_enu_mps(self) -> np.ndarray:
        """Inertial velocity in the world frame, shape (3,)."""
        return np.array((self.v_east_mps, self.v_north_mps, self.v_up_mps))

    @property
    def groundspeed_mps(self) -> float:
        """Horizontal speed over ground."""
        return math.hypot(self.v_east_mps, self.v_north_mps)

    @property
    def course_rad(self) -> float:
        """Course over ground, clockwise from north, in (-pi, pi]."""
        return math.atan2(self.v_east_mps, self.v_north_mps)

    def is_finite(self) -> bool:
        """True when every field is a finite number."""
        return all(math.isfinite(v) for v in self)


class SurfaceCommand(NamedTuple):
    """Normalized control commands for a 6-DOF backend (see the module docstring for signs)."""

    aileron_norm: float = 0.0
    elevator_norm: float = 0.0
    rudder_norm: float = 0.0
    throttle_norm: float = 0.0


CommandT_contra = TypeVar("CommandT_contra", contravariant=True)


class Dynamics(Protocol[CommandT_contra]):
    """What the simulation loop needs from a dynamics backend, generic in the command it
    takes (:class:`SurfaceCommand` for JSBSim, ``KinematicCommand`` for the twin: each is flown
    by its own pilot, :mod:`sna.autopilot.pilots`)."""

    @property
    def dt_s(self) -> float:
        """The integration step."""
        ...

    def state(self) -> AircraftState:
        """The current state (no stepping)."""
        ...

    def step(self, command: CommandT_contra) -> AircraftState:
        """Advance one integration step with ``command`` held, return the new state.

        Raises :class:`sna.errors.SimulationDiverged` on a non-finite state or a failure of
        the underlying model.
        """
        ...
