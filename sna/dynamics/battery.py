"""Battery energy model of the P 200 (JSBSim has none; ../shared/NOTES.md).

A lithium-polymer pack seen as an energy store: the electrical power drawn from it (motor via
the ESC, plus the avionics) integrates into the energy used; the state of charge (SOC) is the
remaining fraction of the usable capacity. Voltage sag and temperature are not modelled: the
propulsion tables are computed at the nominal pack voltage (aircraft/p200/derive_propulsion.py).
When the usable energy is gone the pack is empty and the adapter cuts the motor (thrust ends).

Default pack: 4S 10 Ah (14.8 V nominal, 148 Wh), of which 80 % is usable without damaging the
cells: 118.4 Wh, the "about 118 Wh" of the field notes; mass about 0.95 kg (aircraft/p200).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["DEFAULT_USABLE_CAPACITY_WH", "BatteryPack"]

DEFAULT_USABLE_CAPACITY_WH = 0.8 * 4 * 3.7 * 10.0  # 4S, 3.7 V/cell, 10 Ah, 80 % depth: 118.4 Wh


@dataclass(frozen=True, slots=True)
class BatteryPack:
    """A pack's usable capacity and its state of charge at the start of a flight.

    The pack's state during a flight is one float, ``energy_used_wh`` (energy drawn since the
    start), owned by the caller; the methods are pure functions of it.
    """

    usable_capacity_wh: float = DEFAULT_USABLE_CAPACITY_WH
    initial_soc: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.usable_capacity_wh) and self.usable_capacity_wh > 0.0):
            raise ValueError(f"usable_capacity_wh must be > 0, got {self.usable_capacity_wh}")
        if not (0.0 <= self.initial_soc <= 1.0):
            raise ValueError(f"initial_soc must be in [0, 1], got {self.initial_soc}")

    @property
    def available_wh(self) -> float:
        """Energy that can be drawn from the start of the flight until empty, Wh."""
        return self.usable_capacity_wh * self.initial_soc

    def drain(self, energy_used_wh: float, power_w: float, dt_s: float) -> float:
        """Energy used after drawing ``power_w`` (W, >= 0; negative is treated as 0) for
        ``dt_s`` seconds, capped at :attr:`available_wh`."""
        used = energy_used_wh + max(power_w, 0.0) * dt_s / 3600.0
        return min(used, self.available_wh)

    def soc(self, energy_used_wh: float) -> float:
        """State of charge in [0, 1]: remaining usable energy / usable capacity."""
        return max(0.0, self.available_wh - energy_used_wh) / self.usable_capacity_wh

    def is_empty(self, energy_used_wh: float) -> bool:
        """True once all available energy has been drawn."""
        return energy_used_wh >= self.available_wh

    def endurance_s(self, power_w: float) -> float:
        """Time to empty at a constant draw ``power_w`` (W > 0) from the initial SOC, s."""
        if not power_w > 0.0:
            raise ValueError(f"power_w must be > 0, got {power_w}")
        return self.available_wh * 3600.0 / power_w
