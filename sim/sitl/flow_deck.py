"""The Flow deck v2 as the simulated estimator sees it: a height from its downward ranger
and a horizontal position integrated from its optical flow, which drifts.

At ``RATE_HZ`` it gives the estimator a measured position: the true height with the
ranger's noise (within its range), and the true x and y plus a drift that grows as a
random walk (the flow's velocity error, integrated). The firmware's Kalman filter fuses
the ranger and the flow as measurements of height and velocity; fusing their sum as a
position with those errors gives the same kind of estimate: a good height, a slowly
drifting x and y.

Differs from hardware: no optical flow over the simulated floor's texture (the drift does
not depend on it, on the light or on the height), no ranger outliers.
"""

from __future__ import annotations

import math

import numpy as np

from flight.types import VehicleState

RATE_HZ = 100.0
RANGE_M = 4.0  # the VL53L1x's reach
RANGER_STD_M = 0.005
FLOW_DRIFT_M_PER_SQRT_S = 0.02
FLOW_STD_M = 0.05


class FlowDeck:
    """Height and drifting horizontal position for the estimator, at ``RATE_HZ``."""

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._drift_m = np.zeros(2)
        self._last_s: float | None = None

    def measure(self, truth: VehicleState) -> tuple[np.ndarray, np.ndarray] | None:
        """A measured position and its standard deviations (3,), or None between two
        measurements or out of the ranger's reach."""
        now_s = truth.stamp_s
        if self._last_s is not None and now_s - self._last_s < 1.0 / RATE_HZ - 1e-9:
            return None
        dt_s = 0.0 if self._last_s is None else now_s - self._last_s
        self._last_s = now_s
        self._drift_m += self._rng.normal(0.0, FLOW_DRIFT_M_PER_SQRT_S * math.sqrt(dt_s), 2)
        height_m = float(truth.position_m[2])
        if not 0.0 <= height_m <= RANGE_M:
            return None
        measured = truth.position_m + np.array(
            [*self._drift_m, self._rng.normal(0.0, RANGER_STD_M)]
        )
        return measured, np.array([FLOW_STD_M, FLOW_STD_M, RANGER_STD_M])
