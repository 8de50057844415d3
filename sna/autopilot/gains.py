"""The autopilot's gains: the output of the design script, loaded at run time.

The file ``aircraft/p200/autopilot_gains.json`` is written by
``aircraft/p200/design_autopilot.py`` (which calls :func:`sna.autopilot.design.design_autopilot`)
and read here. Units: each loop maps its error (rad, m or m/s) to its output (normalized
command, rad of bank or pitch, or throttle fraction); ``ki`` per second, ``kd`` times seconds
(applied to the measured body rate).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sna.errors import AircraftFileError

__all__ = [
    "GAINS_FILE_VERSION",
    "AutopilotGains",
    "LoopGains",
    "YawDamperGains",
    "default_gains_path",
    "load_gains",
    "load_kinematic_twin",
    "save_gains",
]

GAINS_FILE_VERSION = 2


@dataclass(frozen=True, slots=True)
class LoopGains:
    """``out = kp·e + ki·∫e − kd·rate`` (see :mod:`sna.autopilot.design` for each loop's sign)."""

    kp: float
    ki: float = 0.0
    kd: float = 0.0


@dataclass(frozen=True, slots=True)
class YawDamperGains:
    """``rudder = k_r · τs/(τs + 1) · r + k_beta · β + k_ari · (aileron − aileron trim)``: the
    washout yaw damper (time constant ``washout_s``), sideslip feedback (β measured; on the
    aircraft the lateral accelerometer, a_y ∝ β) and the aileron-rudder interconnect."""

    k_r: float
    washout_s: float = 1.0
    k_beta: float = 0.0
    k_ari: float = 0.0


@dataclass(frozen=True, slots=True)
class AutopilotGains:
    """Every loop's gains, the control rate they were designed for and the design speeds."""

    control_rate_hz: float
    design_airspeeds_mps: tuple[float, ...]
    yaw_damper: YawDamperGains
    roll: LoopGains
    course: LoopGains
    pitch: LoopGains
    altitude: LoopGains
    """TECS outer loop: climb-rate command ``hdot_c = kp (h_c − h)``, m/s per m."""
    airspeed: LoopGains
    """TECS outer loop: acceleration command ``vdot_c = kp (V_c − V)``, m/s² per m/s."""
    energy: LoopGains
    """TECS total energy rate loop: throttle from ``(γc − γ) + (V̇c − V̇)/g`` (rad)."""
    balance: LoopGains
    """TECS energy balance loop: pitch command (rad) from ``(γc − γ) − (V̇c − V̇)/g``."""
    vdot_filter_s: float = 0.3
    """Time constant of the low-pass on the TECS's airspeed rate, s."""
    energy_ff: float = 0.0
    """Throttle per rad of flight-path command (feed-forward of the TECS energy loop)."""
    balance_ff: float = 0.0
    """Pitch per rad of flight-path command (feed-forward of the TECS balance loop)."""

    @classmethod
    def zero(
        cls, control_rate_hz: float, design_airspeeds_mps: tuple[float, ...]
    ) -> AutopilotGains:
        """All loops open (the starting point of a design)."""
        nil = LoopGains(0.0)
        return cls(
            control_rate_hz,
            design_airspeeds_mps,
            YawDamperGains(0.0),
            *(nil,) * 7,
        )

    def replace(self, **changes: Any) -> AutopilotGains:
        return dataclasses.replace(self, **changes)

    def to_json(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        data["design_airspeeds_mps"] = list(self.design_airspeeds_mps)
        return {"version": GAINS_FILE_VERSION, **data}


def default_gains_path() -> Path:
    """``aircraft/p200/autopilot_gains.json`` of this checkout."""
    from sna.dynamics.jsbsim_fdm import default_aircraft_root

    return default_aircraft_root() / "p200" / "autopilot_gains.json"


def save_gains(gains: AutopilotGains, path: Path, extra: dict[str, Any] | None = None) -> None:
    """Write ``gains`` (plus ``extra`` records such as the achieved margins) as stable JSON."""
    data = gains.to_json()
    if extra:
        data.update(extra)
    path.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")


def load_gains(path: Path | None = None) -> AutopilotGains:
    """Read a gains file; a missing or malformed file is an :class:`AircraftFileError`."""
    path = default_gains_path() if path is None else Path(path)
    try:
        data = json.loads(_read(path))
    except ValueError as error:
        raise AircraftFileError(f"{path}: not a valid gains file: {error}") from None
    try:
        if data.get("version") != GAINS_FILE_VERSION:
            raise ValueError(f"version must be {GAINS_FILE_VERSION}, got {data.get('version')!r}")
        gains = AutopilotGains(
            control_rate_hz=float(data["control_rate_hz"]),
            design_airspeeds_mps=tuple(float(v) for v in data["design_airspeeds_mps"]),
            yaw_damper=YawDamperGains(**data["yaw_damper"]),
            roll=LoopGains(**data["roll"]),
            course=LoopGains(**data["course"]),
            pitch=LoopGains(**data["pitch"]),
            altitude=LoopGains(**data["altitude"]),
            airspeed=LoopGains(**data["airspeed"]),
            energy=LoopGains(**data["energy"]),
            balance=LoopGains(**data["balance"]),
            vdot_filter_s=float(data["vdot_filter_s"]),
            energy_ff=float(data["energy_ff"]),
            balance_ff=float(data["balance_ff"]),
        )
    except (KeyError, TypeError, ValueError, AttributeError) as error:
        raise AircraftFileError(f"{path}: not a valid gains file: {error!s}") from None
    values = [v for f in dataclasses.fields(gains) for v in _numbers(getattr(gains, f.name))]
    if not all(math.isfinite(v) for v in values):
        raise AircraftFileError(f"{path}: not a valid gains file: non-finite gain")
    return gains


def load_kinematic_twin(path: Path | None = None) -> dict[str, float]:
    """The kinematic twin's parameters derived by the design script from the P 200 model
    (``KinematicParams`` keyword arguments: time constants, climb and roll-rate limits, power)."""
    path = default_gains_path() if path is None else Path(path)
    try:
        twin = json.loads(_read(path))["kinematic_twin"]
        values = {str(k): float(v) for k, v in twin.items()}
    except (ValueError, KeyError, TypeError, AttributeError) as error:
        raise AircraftFileError(f"{path}: no valid kinematic_twin section: {error!s}") from None
    if not all(math.isfinite(v) and v > 0.0 for v in values.values()):
        raise AircraftFileError(f"{path}: kinematic_twin values must be finite and > 0")
    return values


def _read(path: Path) -> str:
    """The gains file's text: a regular file of at most ``MAX_GAINS_BYTES`` (sna.files)."""
    from sna.files import read_text
    from sna.limits import MAX_GAINS_BYTES

    if not path.exists() and not path.is_symlink():
        raise AircraftFileError(f"{path}: no such file (run aircraft/p200/design_autopilot.py)")
    return read_text(path, max_bytes=MAX_GAINS_BYTES, error=AircraftFileError, what="gains file")


def _numbers(value: Any) -> list[float]:
    if dataclasses.is_dataclass(value):
        return [float(getattr(value, f.name)) for f in dataclasses.fields(value)]
    if isinstance(value, tuple):
        return [float(v) for v in value]
    return [float(value)]
