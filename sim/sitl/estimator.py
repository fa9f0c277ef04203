"""The simulated Crazyflie's state estimator: the truth plus an error that mocap corrects.

The firmware's Kalman filter fuses the IMU with the poses the ground station forwards
(``extpose``). Here the estimate is the simulator's truth plus a position and yaw
error. Without measurements the error grows, as dead reckoning on a biased
accelerometer and gyro does; each measurement pulls it in with a scalar Kalman gain
per axis, and the variances the firmware logs (``kalman.varPX`` ...) follow the same
filter. A reset (``kalman.resetEstimation``, or boot) puts the estimate at
``kalman.initialX/Y/Z/Yaw`` with a large variance, as the firmware does.

Differs from the firmware: roll and pitch are the truth (the IMU makes them observable
onboard), and the measurement noise is taken from ``locSrv.extPosStdDev`` and
``locSrv.extQuatStdDev`` as given, with no outlier rejection.
"""

from __future__ import annotations

import numpy as np

from flight.frames import quat_multiply, quat_to_yaw, wrap_angle, yaw_to_quat
from flight.types import VehicleState

INITIAL_VARIANCE_M2 = 1.0
INITIAL_YAW_VARIANCE_RAD2 = 0.1
POSITION_PROCESS_NOISE_M2_PER_S = 2e-3
YAW_PROCESS_NOISE_RAD2_PER_S = 1e-4
ACCEL_BIAS_MPS2 = 0.08
"""Size of the uncorrected accelerometer bias: about 0.16 m of drift after 2 s."""
GYRO_BIAS_RADPS = 0.01


class ExternalPoseEstimator:
    """Position and yaw error of the onboard estimate, grown by dead reckoning and
    corrected by external poses."""

    def __init__(self, rng: np.random.Generator) -> None:
        direction = rng.normal(size=3)
        self._accel_bias_mps2 = ACCEL_BIAS_MPS2 * direction / np.linalg.norm(direction)
        self._gyro_bias_radps = GYRO_BIAS_RADPS * float(rng.choice((-1.0, 1.0)))
        self._error_m = np.zeros(3)
        self._velocity_error_mps = np.zeros(3)
        self._yaw_error_rad = 0.0
        self.variance_m2 = np.full(3, INITIAL_VARIANCE_M2)
        self._yaw_variance_rad2 = INITIAL_YAW_VARIANCE_RAD2

    def reset(self, truth: VehicleState, initial_m: np.ndarray, initial_yaw_rad: float) -> None:
        """Restart at ``initial_m`` and ``initial_yaw_rad``, whatever the truth is."""
        self._error_m = np.asarray(initial_m, dtype=float) - truth.position_m
        self._velocity_error_mps = np.zeros(3)
        self._yaw_error_rad = float(wrap_angle(initial_yaw_rad - quat_to_yaw(truth.quat_xyzw)))
        self.variance_m2 = np.full(3, INITIAL_VARIANCE_M2)
        self._yaw_variance_rad2 = INITIAL_YAW_VARIANCE_RAD2

    def predict(self, dt_s: float) -> None:
        """Dead-reckon ``dt_s`` seconds: the error integrates the biases."""
        self._velocity_error_mps = self._velocity_error_mps + self._accel_bias_mps2 * dt_s
        self._error_m = self._error_m + self._velocity_error_mps * dt_s
        self._yaw_error_rad += self._gyro_bias_radps * dt_s
        self.variance_m2 = self.variance_m2 + POSITION_PROCESS_NOISE_M2_PER_S * dt_s
        self._yaw_variance_rad2 += YAW_PROCESS_NOISE_RAD2_PER_S * dt_s

    def correct_position(
        self, truth: VehicleState, measured_m: np.ndarray, std_m: float | np.ndarray
    ) -> None:
        """Fuse one measured position (world frame) with standard deviation ``std_m``
        (one for all axes, or one per axis)."""
        gain = self.variance_m2 / (self.variance_m2 + std_m**2)
        innovation = np.asarray(measured_m, dtype=float) - (truth.position_m + self._error_m)
        self._error_m = self._error_m + gain * innovation
        self._velocity_error_mps = self._velocity_error_mps * (1.0 - gain)
        self.variance_m2 = (1.0 - gain) * self.variance_m2

    def correct_yaw(self, truth: VehicleState, measured_yaw_rad: float, std_rad: float) -> None:
        """Fuse one measured heading with standard deviation ``std_rad``."""
        gain = self._yaw_variance_rad2 / (self._yaw_variance_rad2 + std_rad**2)
        estimate = quat_to_yaw(truth.quat_xyzw) + self._yaw_error_rad
        self._yaw_error_rad += gain * float(wrap_angle(measured_yaw_rad - estimate))
        self._yaw_variance_rad2 *= 1.0 - gain

    def estimate(self, truth: VehicleState) -> VehicleState:
        """The onboard estimate of ``truth``."""
        quat = quat_multiply(yaw_to_quat(self._yaw_error_rad), truth.quat_xyzw)
        return VehicleState(
            stamp_s=truth.stamp_s,
            position_m=truth.position_m + self._error_m,
            velocity_mps=truth.velocity_mps + self._velocity_error_mps,
            quat_xyzw=quat,
            body_rates_radps=truth.body_rates_radps,
        )
