"""Flying the P 200 in JSBSim with the pilot that sna.sim uses (AutopilotPilot), for the envelope
and manoeuvre tests: trim, engage, follow a scripted guidance command, record what matters."""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache

import numpy as np

from sna.autopilot.gains import load_gains
from sna.autopilot.laws import AutopilotLimits
from sna.autopilot.pilots import AutopilotPilot
from sna.datasheet import stall_speed
from sna.dynamics.jsbsim_fdm import FdmConfig, JSBSimFDM, Turbulence
from sna.guidance.path_follower import GuidanceCommand

ALT0_MSL_M = 120.0
"""Start height above the (sea-level) ground: where the scenarios fly, inside the turbulence's
low-altitude band (MIL-F-8785C below 1000 ft)."""

STALL_ALPHA_RAD = math.radians(12.0)
"""The lift peak of p200.xml's CL(alpha) table (aero/coefficient/CLalpha, 0.20944 rad)."""

Script = Callable[[float], tuple[float, float, float]]
"""t (s after engagement) -> course command (rad), altitude command (m MSL), airspeed (m/s)."""


@cache
def stall_speed_mps(payload_kg: float) -> float:
    """The model's stall speed at this payload: the lowest speed at which level flight trims."""
    with JSBSimFDM(FdmConfig(payload_kg=payload_kg, origin_alt_msl_m=0.0)) as fdm:
        return stall_speed(fdm)[0]


def _command(course: float, alt: float, speed: float) -> GuidanceCommand:
    # straight-line guidance: no curvature feed-forward; tracking fields unused by the pilot
    return GuidanceCommand(course, 0.0, 0.0, alt, speed, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False)


def fly(
    airspeed_mps: float,
    payload_kg: float,
    script: Script,
    duration_s: float,
    turbulence: Turbulence = Turbulence.NONE,
    seed: int = 0,
    limits: AutopilotLimits | None = None,
) -> dict[str, np.ndarray]:
    """Trim level at ``airspeed_mps`` heading north, engage, fly ``script`` at the control rate
    (the FDM at 120 Hz); return time series (SI, rad) at the FDM rate."""
    gains = load_gains()
    rate_hz = 120.0
    divider = round(rate_hz / gains.control_rate_hz)
    config = FdmConfig(
        payload_kg=payload_kg, origin_alt_msl_m=0.0, turbulence=turbulence, seed=seed
    )
    rows = []
    with JSBSimFDM(config) as fdm:
        trim = fdm.trim(alt_msl_m=ALT0_MSL_M, heading_rad=0.0, airspeed_mps=airspeed_mps)
        pilot = AutopilotPilot(gains, trim.command, limits)
        state = fdm.state()
        pilot.engage(state, _command(*script(0.0)))
        command = trim.command
        for k in range(round(duration_s * rate_hz)):
            if k % divider == 0:
                command = pilot.command(state, _command(*script(k / rate_hz)))
            state = fdm.step(command)
            rows.append(
                (
                    state.t_s,
                    state.alpha_rad,
                    state.beta_rad,
                    state.airspeed_mps,
                    state.alt_msl_m,
                    state.pitch_rad,
                    state.roll_rad,
                    state.course_rad,
                    command.throttle_norm,
                )
            )
    data = np.array(rows)
    names = ("t", "alpha", "beta", "airspeed", "alt", "pitch", "roll", "course", "throttle")
    return {name: data[:, i] for i, name in enumerate(names)}


def moving_mean(x: np.ndarray, window_s: float = 1.0, rate_hz: float = 120.0) -> np.ndarray:
    """Means over every window of ``window_s`` (the issue's "1 s means")."""
    n = round(window_s * rate_hz)
    c = np.cumsum(np.insert(np.asarray(x, dtype=float), 0, 0.0))
    return (c[n:] - c[:-n]) / n
