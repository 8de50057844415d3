"""Pilots: one guidance command in, the command of a given dynamics backend out.

Both backends are flown by the same guidance (:mod:`sna.guidance.path_follower`): the JSBSim
model through the designed autopilot cascade (:class:`AutopilotPilot`), the kinematic twin
through the same proportional course-to-bank law as the autopilot's course loop, whose bank the
twin then follows with the roll loop's closed-loop time constant (:class:`KinematicPilot`).
"""

from __future__ import annotations

import math
from typing import Protocol

from sna.autopilot.gains import AutopilotGains
from sna.autopilot.laws import Autopilot, AutopilotLimits
from sna.dynamics.interface import AircraftState, SurfaceCommand
from sna.dynamics.kinematic import KinematicCommand
from sna.guidance.path_follower import GuidanceCommand

__all__ = ["AutopilotPilot", "KinematicPilot", "Pilot"]

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_atan2 = math.atan2
_fmod = math.fmod
_new_tuple = tuple.__new__


class Pilot(Protocol):
    """Turns guidance into the backend's command; the attitude commands are logged."""

    @property
    def bank_cmd_rad(self) -> float: ...

    @property
    def pitch_cmd_rad(self) -> float: ...

    def engage(self, aircraft: AircraftState, guidance: GuidanceCommand) -> None: ...

    def command(
        self, aircraft: AircraftState, guidance: GuidanceCommand, alt_offset_m: float = 0.0
    ) -> SurfaceCommand | KinematicCommand: ...


class AutopilotPilot:
    """The 6-DOF backend's pilot: the designed cascade of :mod:`sna.autopilot.laws`."""

    __slots__ = ("autopilot", "trim")

    def __init__(
        self,
        gains: AutopilotGains,
        trim: SurfaceCommand,
        limits: AutopilotLimits | None = None,
    ) -> None:
        self.autopilot = Autopilot(gains, 1.0 / gains.control_rate_hz, limits)
        self.trim = trim

    @property
    def bank_cmd_rad(self) -> float:
        return self.autopilot.bank_cmd_rad

    @property
    def pitch_cmd_rad(self) -> float:
        return self.autopilot.pitch_cmd_rad

    def engage(self, aircraft: AircraftState, guidance: GuidanceCommand) -> None:
        self.autopilot.engage(
            aircraft,
            self.trim,
            course_cmd_rad=guidance.course_cmd_rad,
            alt_cmd_msl_m=guidance.alt_cmd_msl_m,
            airspeed_cmd_mps=guidance.airspeed_cmd_mps,
            bank_ff_rad=guidance.bank_ff_rad,
        )

    def command(
        self, aircraft: AircraftState, guidance: GuidanceCommand, alt_offset_m: float = 0.0
    ) -> SurfaceCommand:
        # Autopilot.step with positional arguments; guidance fields by index: 0 course_cmd,
        # 1 bank_ff, 3 alt_cmd, 4 airspeed_cmd (GuidanceCommand's field order).
        return self.autopilot._step(
            aircraft, guidance[0], guidance[3] + alt_offset_m, guidance[4], guidance[1]
        )


class KinematicPilot:
    """The twin's pilot: ``bank = bank_ff + kp_course · wrap(χc − χ)``, limited."""

    __slots__ = ("bank_cmd_rad", "bank_limit_rad", "course_kp")

    pitch_cmd_rad = math.nan  # the twin has no pitch loop

    def __init__(self, gains: AutopilotGains, limits: AutopilotLimits | None = None) -> None:
        limits = AutopilotLimits() if limits is None else limits
        self.course_kp = gains.course.kp
        self.bank_limit_rad = limits.bank_limit_rad
        self.bank_cmd_rad = 0.0

    def engage(self, aircraft: AircraftState, guidance: GuidanceCommand) -> None:
        self.bank_cmd_rad = aircraft.roll_rad

    def command(
        self, aircraft: AircraftState, guidance: GuidanceCommand, alt_offset_m: float = 0.0
    ) -> KinematicCommand:
        # guidance fields by index: 0 course_cmd, 1 bank_ff, 3 alt_cmd, 4 airspeed_cmd;
        # aircraft.course_rad and wrap_angle inlined (same arithmetic)
        error = _fmod(guidance[0] - _atan2(aircraft[4], aircraft[5]) + _PI, _TWO_PI)
        if error <= 0.0:
            error += _TWO_PI
        bank = guidance[1] + self.course_kp * (error - _PI)
        limit = self.bank_limit_rad
        bank = -limit if bank < -limit else (limit if bank > limit else bank)
        self.bank_cmd_rad = bank
        return _new_tuple(KinematicCommand, (bank, guidance[4], guidance[3] + alt_offset_m, 0.0))
