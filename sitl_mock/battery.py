"""Battery state: energy in joules, state of charge, voltage and current under load.

Energy is the truth (drained by the shared energy model's power, charged at the pad's power);
the voltage follows the state of charge along a LiPo open-circuit curve scaled to the profile's
nominal voltage, minus an internal-resistance sag under load; the current is power / voltage.

Examples
--------
>>> from companion.core.energy import PAPER_PROFILE
>>> b = Battery.full(PAPER_PROFILE)
>>> b.drain(200.0, 10.0)
>>> round(b.consumed_mah, 1)
34.3
>>> 0.99 < b.soc < 1.0
True
"""

from __future__ import annotations

import bisect

from companion.core.energy import DroneProfile

# Open-circuit voltage per cell of a LiPo against state of charge (typical discharge curve).
_SOC = (0.0, 0.05, 0.10, 0.20, 0.30, 0.40, 0.50, 0.60, 0.70, 0.80, 0.90, 1.0)
_CELL_V = (3.27, 3.61, 3.69, 3.73, 3.77, 3.79, 3.82, 3.87, 3.92, 3.97, 4.08, 4.20)
_NOMINAL_CELL_V = 3.8
INTERNAL_RESISTANCE_OHM = 0.05
"""Whole-pack internal resistance used for the voltage sag under load."""


def open_circuit_v(nominal_v: float, soc: float) -> float:
    """Open-circuit pack voltage at state of charge ``soc`` (0..1) for a pack of ``nominal_v``."""
    s = min(1.0, max(0.0, soc))
    i = bisect.bisect_right(_SOC, s) - 1
    i = min(max(i, 0), len(_SOC) - 2)
    f = (s - _SOC[i]) / (_SOC[i + 1] - _SOC[i])
    cell = _CELL_V[i] + f * (_CELL_V[i + 1] - _CELL_V[i])
    return nominal_v * cell / _NOMINAL_CELL_V


class Battery:
    """One vehicle's battery (mutable simulation state)."""

    def __init__(self, capacity_j: float, nominal_v: float, capacity_mah: float, soc: float):
        if capacity_j <= 0.0:
            raise ValueError(f"battery capacity must be positive, got {capacity_j!r} J")
        self.capacity_j = capacity_j
        self.nominal_v = nominal_v
        self.capacity_mah = capacity_mah
        self.energy_j = capacity_j * min(1.0, max(0.0, soc))
        self.power_w = 0.0
        """Present draw (positive) or charge (negative) power."""
        self.consumed_mah = 0.0
        """Charge drawn since start (not reduced by charging, like an autopilot's counter)."""
        self.consumed_j = 0.0

    @classmethod
    def full(cls, profile: DroneProfile, soc: float = 1.0) -> Battery:
        """A battery of the profile's size at ``soc``."""
        return cls(
            profile.battery_capacity_j,
            profile.battery_voltage_v,
            profile.battery_capacity_mah,
            soc,
        )

    @property
    def soc(self) -> float:
        """State of charge, 0..1."""
        return self.energy_j / self.capacity_j

    @property
    def remaining_pct(self) -> float:
        """State of charge in percent."""
        return 100.0 * self.soc

    @property
    def empty(self) -> bool:
        """No energy left."""
        return self.energy_j <= 0.0

    @property
    def voltage_v(self) -> float:
        """Terminal voltage: open-circuit at this SoC minus the sag of the present draw."""
        ocv = open_circuit_v(self.nominal_v, self.soc)
        current = self.power_w / max(ocv, 1e-3)
        top = open_circuit_v(self.nominal_v, 1.0)  # a charger holds the pack at its full voltage
        return min(top, max(0.0, ocv - INTERNAL_RESISTANCE_OHM * current))

    @property
    def current_a(self) -> float:
        """Current (positive when discharging, negative when charging)."""
        v = self.voltage_v
        return self.power_w / v if v > 1e-3 else 0.0

    def drain(self, power_w: float, dt_s: float) -> None:
        """Draw ``power_w`` for ``dt_s`` seconds (stops at empty)."""
        self.power_w = max(0.0, power_w)
        energy = min(self.energy_j, self.power_w * dt_s)
        current = self.current_a
        self.energy_j -= energy
        self.consumed_j += energy
        if self.power_w > 0.0:
            self.consumed_mah += current * (energy / self.power_w) / 3.6
        if self.energy_j <= 0.0:
            self.energy_j = 0.0

    def charge(self, power_w: float, dt_s: float) -> None:
        """Charge at ``power_w`` for ``dt_s`` seconds (stops at full)."""
        room = self.capacity_j - self.energy_j
        add = min(room, max(0.0, power_w) * dt_s)
        self.power_w = -add / dt_s if dt_s > 0.0 else 0.0
        self.energy_j += add

    def idle(self) -> None:
        """No draw, no charge."""
        self.power_w = 0.0
