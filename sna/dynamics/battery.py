"""Battery model of the P 200 (JSBSim has none; ../shared/NOTES.md): a lithium-polymer pack
with an open-circuit voltage that falls with the state of charge and an internal resistance.

The pack is one series string of ``cells`` cells. Its state during a flight is the charge drawn
since the start, ``charge_used_ah``, owned by the caller; the methods are pure functions of it.

- Open-circuit voltage per cell against the absolute state of charge ``z`` (1 full, 0 empty):
  the fit of Chen & Rincón-Mora (2006), "Accurate electrical battery model capable of predicting
  runtime and I-V performance", IEEE Trans. Energy Conversion 21(2), 504-511, eq. (1), for a
  lithium-ion polymer cell: ``V_oc = -1.031 exp(-35 z) + 3.685 + 0.2156 z - 0.1178 z^2
  + 0.3201 z^3`` (4.10 V full, 3.80 V at half charge, 3.73 V at the 20 % floor).
- Internal resistance: the pack's DC resistance ``internal_resistance_ohm`` (default 0.024 ohm:
  4 cells of about 6 mOhm, the DC-IR of 10 Ah-class LiPo cells; wiring is in the motor model's
  resistance). At a terminal power ``P`` the terminal voltage solves ``V = V_oc - R P / V``:
  ``V = (V_oc + sqrt(V_oc^2 - 4 R P)) / 2``, and the current ``I = P / V`` drains the charge.
  The sag therefore costs twice: the cell's voltage falls as it empties (less thrust at full
  throttle, more current for the same power) and ``I^2 R`` heats the pack.
- Usable charge: ``usable_fraction`` of the rated capacity (80 %: the cells are not discharged
  below 20 %); the pack is empty when it is drawn. ``initial_soc`` is the fraction of the usable
  charge in the pack at the start (1: full).

Default pack: 4S 10 Ah (14.8 V nominal, 148 Wh rated), mass about 0.95 kg (aircraft/p200).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass, field

__all__ = [
    "DEFAULT_CAPACITY_AH",
    "DEFAULT_USABLE_CAPACITY_WH",
    "NOMINAL_CELL_V",
    "BatteryPack",
    "Discharge",
    "cell_ocv_v",
]

NOMINAL_CELL_V = 3.7
"""Nominal voltage of a lithium-polymer cell; the propulsion tables are computed at 4 x this."""

DEFAULT_CAPACITY_AH = 10.0
DEFAULT_USABLE_CAPACITY_WH = 0.8 * 4 * NOMINAL_CELL_V * DEFAULT_CAPACITY_AH
"""118.4 Wh: the usable charge at the nominal voltage (the pack's label figure, kept for the
kinematic twin's parameter and for comparison; the energy a flight can draw depends on its
currents, see :meth:`BatteryPack.endurance_s`)."""


def cell_ocv_v(z: float) -> float:
    """Open-circuit voltage of one cell (V) at absolute state of charge ``z`` in [0, 1]
    (Chen & Rincón-Mora 2006, eq. 1)."""
    z = 0.0 if z < 0.0 else (1.0 if z > 1.0 else z)  # min(max(z, 0), 1), NaN kept, fewer calls
    return -1.031 * math.exp(-35.0 * z) + 3.685 + 0.2156 * z - 0.1178 * z * z + 0.3201 * z**3


@dataclass(frozen=True, slots=True)
class BatteryPack:
    """A pack's cells, capacity, resistance and its charge at the start of a flight."""

    capacity_ah: float = DEFAULT_CAPACITY_AH
    initial_soc: float = 1.0
    cells: int = 4
    internal_resistance_ohm: float = 0.024
    usable_fraction: float = 0.8
    _usable_ah: float = field(init=False, repr=False, compare=False)
    _available_ah: float = field(init=False, repr=False, compare=False)
    _floor: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.capacity_ah) and self.capacity_ah > 0.0):
            raise ValueError(f"capacity_ah must be > 0, got {self.capacity_ah}")
        if not (0.0 <= self.initial_soc <= 1.0):
            raise ValueError(f"initial_soc must be in [0, 1], got {self.initial_soc}")
        if self.cells < 1:
            raise ValueError(f"cells must be >= 1, got {self.cells}")
        if not (math.isfinite(self.internal_resistance_ohm) and self.internal_resistance_ohm >= 0):
            raise ValueError(
                f"internal_resistance_ohm must be >= 0, got {self.internal_resistance_ohm}"
            )
        if not (0.0 < self.usable_fraction <= 1.0):
            raise ValueError(f"usable_fraction must be in (0, 1], got {self.usable_fraction}")
        # derived once: the step's arithmetic reads them every dynamics step
        usable = self.usable_fraction * self.capacity_ah
        object.__setattr__(self, "_usable_ah", usable)
        object.__setattr__(self, "_available_ah", usable * self.initial_soc)
        object.__setattr__(self, "_floor", 1.0 - self.usable_fraction)

    @classmethod
    def with_usable_wh(cls, usable_wh: float, initial_soc: float = 1.0) -> BatteryPack:
        """The default 4S pack sized so that its usable charge at the nominal voltage is
        ``usable_wh`` (the scenario's and the twin's ``battery_capacity_wh``)."""
        if not (math.isfinite(usable_wh) and usable_wh > 0.0):
            raise ValueError(f"usable capacity must be > 0 Wh, got {usable_wh}")
        return cls(capacity_ah=usable_wh / (0.8 * 4 * NOMINAL_CELL_V), initial_soc=initial_soc)

    @property
    def nominal_voltage_v(self) -> float:
        return self.cells * NOMINAL_CELL_V

    @property
    def usable_capacity_ah(self) -> float:
        return self._usable_ah

    @property
    def available_ah(self) -> float:
        """Charge that can be drawn from the start of the flight until empty, Ah."""
        return self._available_ah

    @property
    def usable_capacity_wh(self) -> float:
        """The usable charge at the nominal voltage, Wh (a label figure)."""
        return self.usable_capacity_ah * self.nominal_voltage_v

    def absolute_soc(self, charge_used_ah: float) -> float:
        """The cells' state of charge (1 full, 0 empty) after drawing ``charge_used_ah``."""
        return self._floor + (self._available_ah - charge_used_ah) / self.capacity_ah

    def open_circuit_v(self, charge_used_ah: float) -> float:
        return self.cells * cell_ocv_v(self.absolute_soc(charge_used_ah))

    def terminal_voltage_v(self, charge_used_ah: float, power_w: float) -> float:
        """Terminal voltage (V) while delivering ``power_w`` (W; <= 0 is the open circuit).
        Beyond the pack's maximum power (``V_oc^2 / 4R``) the voltage is held at ``V_oc / 2``."""
        ocv = self.open_circuit_v(charge_used_ah)
        if power_w <= 0.0 or self.internal_resistance_ohm == 0.0:
            return ocv
        disc = ocv * ocv - 4.0 * self.internal_resistance_ohm * power_w
        return 0.5 * (ocv + math.sqrt(disc)) if disc > 0.0 else 0.5 * ocv

    def drain(self, charge_used_ah: float, power_w: float, dt_s: float) -> float:
        """Charge used after delivering ``power_w`` (W; negative is treated as 0: the small
        regenerated power is not credited) for ``dt_s`` seconds, capped at
        :attr:`available_ah`."""
        if power_w <= 0.0:
            return charge_used_ah
        amps = power_w / self.terminal_voltage_v(charge_used_ah, power_w)
        return min(charge_used_ah + amps * dt_s / 3600.0, self._available_ah)

    def soc(self, charge_used_ah: float) -> float:
        """State of charge in [0, 1] as the aircraft reports it: remaining usable charge /
        usable capacity."""
        return max(0.0, self._available_ah - charge_used_ah) / self._usable_ah

    def is_empty(self, charge_used_ah: float) -> bool:
        """True once all available charge has been drawn."""
        return charge_used_ah >= self._available_ah

    def _delivered_wh(self, power_w: float, steps: int) -> list[float]:
        """The energy delivered at a constant terminal power ``power_w`` (W > 0) by the ends
        of ``steps`` equal parts of the initial charge, from 0 (the terminal voltage of each
        part at its middle)."""
        if not power_w > 0.0:
            raise ValueError(f"power_w must be > 0, got {power_w}")
        dq = self.available_ah / steps
        energies = [0.0]
        for k in range(steps):
            energies.append(energies[-1] + dq * self.terminal_voltage_v((k + 0.5) * dq, power_w))
        return energies

    def endurance_s(self, power_w: float, steps: int = 400) -> float:
        """Time to empty at a constant terminal power ``power_w`` (W > 0) from the initial
        charge, s: the charge integrated in ``steps`` equal parts (midpoint rule in charge)."""
        return self.energy_wh(power_w, steps) * 3600.0 / power_w

    def energy_wh(self, power_w: float, steps: int = 400) -> float:
        """Energy delivered at the terminals until empty at a constant ``power_w``, Wh."""
        return self._delivered_wh(power_w, steps)[-1]

    def soc_at_constant_power(self, power_w: float, steps: int = 400) -> Callable[[float], float]:
        """The reported state of charge as a function of the energy delivered (Wh) at a
        constant terminal power ``power_w`` (W > 0): a table of ``steps`` charge intervals,
        interpolated linearly; 0 once the pack is empty, negative beyond it (by the last
        interval's slope), as the kinematic twin's energy runs on."""
        energies = self._delivered_wh(power_w, steps)
        dq = self.available_ah / steps
        socs = [self.soc(k * dq) for k in range(steps + 1)]
        slope = (socs[-1] - socs[-2]) / (energies[-1] - energies[-2])
        last = len(energies) - 1

        def soc_of(energy_wh: float) -> float:
            i = bisect.bisect_right(energies, energy_wh) - 1
            if i >= last:
                return socs[-1] + (energy_wh - energies[-1]) * slope
            e0 = energies[i]
            return socs[i] + (energy_wh - e0) * (socs[i + 1] - socs[i]) / (energies[i + 1] - e0)

        return soc_of


class Discharge:
    """A pack's discharge stepped at a constant power per step (the JSBSim adapter's battery,
    once per dynamics step): :meth:`step` gives the same numbers as :meth:`BatteryPack.drain`
    followed by :meth:`BatteryPack.terminal_voltage_v` and :meth:`BatteryPack.soc` at the new
    charge, bit for bit, in fewer calls, and computes the open-circuit voltage of a charge once:
    the voltage a step leaves under its power is computed at the charge the next step drains
    from, so that step reuses its open-circuit voltage."""

    __slots__ = (
        "_available_ah",
        "_capacity_ah",
        "_cells",
        "_floor",
        "_four_r",
        "_ocv_q",
        "_ocv_v",
        "_r_zero",
        "_usable_ah",
    )

    def __init__(self, pack: BatteryPack) -> None:
        self._cells = pack.cells
        self._floor = pack._floor
        self._available_ah = pack._available_ah
        self._capacity_ah = pack.capacity_ah
        self._usable_ah = pack._usable_ah
        # 4.0 * R * P in terminal_voltage_v multiplies left to right: (4.0 * R) first
        self._four_r = 4.0 * pack.internal_resistance_ohm
        self._r_zero = pack.internal_resistance_ohm == 0.0
        self._ocv_q = math.nan  # the charge whose open-circuit voltage is _ocv_v (none yet)
        self._ocv_v = math.nan

    def _ocv(self, charge_used_ah: float) -> float:
        """:meth:`BatteryPack.open_circuit_v`, remembered for the last charge asked."""
        if charge_used_ah == self._ocv_q:
            return self._ocv_v
        ocv = self._cells * cell_ocv_v(
            self._floor + (self._available_ah - charge_used_ah) / self._capacity_ah
        )
        self._ocv_q, self._ocv_v = charge_used_ah, ocv
        return ocv

    def step(
        self, charge_used_ah: float, power_w: float, dt_s: float
    ) -> tuple[float, float, float]:
        """One step at ``power_w`` (W) for ``dt_s`` (s) from ``charge_used_ah`` (Ah): the new
        charge used (:meth:`BatteryPack.drain`), the terminal voltage at it under ``power_w``
        (:meth:`BatteryPack.terminal_voltage_v`) and the reported state of charge there
        (:meth:`BatteryPack.soc`)."""
        # the arithmetic and the tests of drain and terminal_voltage_v (NaN power included)
        open_circuit = power_w <= 0.0 or self._r_zero
        if not power_w <= 0.0:
            # the charge the last step ended at: its open-circuit voltage is known
            ocv = self._ocv_v if charge_used_ah == self._ocv_q else self._ocv(charge_used_ah)
            if open_circuit:
                volts = ocv
            else:
                disc = ocv * ocv - self._four_r * power_w
                volts = 0.5 * (ocv + math.sqrt(disc)) if disc > 0.0 else 0.5 * ocv
            charge_used_ah += power_w / volts * dt_s / 3600.0
            if charge_used_ah > self._available_ah:
                charge_used_ah = self._available_ah
        ocv = self._ocv(charge_used_ah)
        if open_circuit:
            volts = ocv
        else:
            disc = ocv * ocv - self._four_r * power_w
            volts = 0.5 * (ocv + math.sqrt(disc)) if disc > 0.0 else 0.5 * ocv
        left = self._available_ah - charge_used_ah
        return charge_used_ah, volts, (left if left > 0.0 else 0.0) / self._usable_ah
