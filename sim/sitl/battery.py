"""The simulated Crazyflie's 1S LiPo: charge drawn with thrust and time, voltage sag.

The terminal voltage is the open-circuit voltage at the state of charge (a LiPo
discharge curve) minus the current through the internal resistance, low-passed as the
firmware's ``pm.vbat`` is. The current is the electronics' idle draw plus a draw
proportional to the motors' thrust: about 2.3 A at hover, which empties the 250 mAh
cell in about 6.5 minutes, the Crazyflie 2.1's flight time.
"""

from __future__ import annotations

import math

import numpy as np

CAPACITY_AH = 0.25
INTERNAL_RESISTANCE_OHM = 0.12
IDLE_CURRENT_A = 0.1
CURRENT_PER_THRUST_A_PER_N = 7.0
VOLTAGE_FILTER_S = 0.2
CHARGE_CURVE = (
    (0.0, 3.0),
    (0.05, 3.4),
    (0.15, 3.6),
    (0.5, 3.8),
    (0.8, 4.0),
    (1.0, 4.2),
)
"""(state of charge, open-circuit volts)."""


class Battery:
    """Charge, current and the voltage the power management reports."""

    def __init__(self, charge: float = 0.95) -> None:
        self.charge = charge
        self.extra_sag_v = 0.0
        """An added drop (the battery-low fault), volts."""
        self.current_a = IDLE_CURRENT_A
        self.voltage_v = self.open_circuit_v()

    def open_circuit_v(self) -> float:
        """The open-circuit voltage at the present charge."""
        charges, volts = zip(*CHARGE_CURVE, strict=True)
        return float(np.interp(self.charge, charges, volts))

    def step(self, dt_s: float, total_thrust_n: float) -> None:
        """Draw ``dt_s`` seconds of current for ``total_thrust_n`` and update the voltage."""
        self.current_a = IDLE_CURRENT_A + CURRENT_PER_THRUST_A_PER_N * max(total_thrust_n, 0.0)
        self.charge = max(0.0, self.charge - self.current_a * dt_s / 3600.0 / CAPACITY_AH)
        target_v = self.open_circuit_v() - self.current_a * INTERNAL_RESISTANCE_OHM
        target_v -= self.extra_sag_v
        self.voltage_v += (target_v - self.voltage_v) * -math.expm1(-dt_s / VOLTAGE_FILTER_S)

    @property
    def level_percent(self) -> int:
        """The charge the firmware shows (``pm.batteryLevel``), from the voltage."""
        return round(100.0 * min(max((self.voltage_v - 3.0) / 1.2, 0.0), 1.0))
