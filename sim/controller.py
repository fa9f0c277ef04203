"""A firmware-like geometric (Mellinger) controller: full-state setpoint -> 4 motor thrusts.

The motor layout and spin directions are those of :mod:`sim.vehicle_params`.

Pure Python floats are used on purpose: with 3-vectors, numpy's per-call overhead would
dominate the simulation's step time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from flight.frames import quat_to_rows, quat_to_yaw
from flight.types import FullStateSetpoint, VehicleState
from sim.vehicle_params import GRAVITY_MPS2, PITCH_SIGNS, ROLL_SIGNS, YAW_SIGNS, VehicleParams

_MIN_NORM = 1e-9

Vec = tuple[float, float, float]


def _unit(x: float, y: float, z: float, fallback: Vec) -> Vec:
    norm = math.sqrt(x * x + y * y + z * z)
    if norm < _MIN_NORM:
        return fallback
    return (x / norm, y / norm, z / norm)


def _cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _clamp(value: float, low: float, high: float) -> float:
    return low if value < low else high if value > high else value


class GeometricController:
    """The Crazyflie firmware's Mellinger controller in SI units, with motor-lag compensation.

    Position loop: ``a = a_ff + kp e_p + kd e_v + ki int(e_p)`` per axis; the desired
    thrust vector is ``a + g e_z`` and the collective thrust its projection on the current
    body z, times the mass. Attitude loop: desired body z along the thrust vector, heading
    from the setpoint's yaw, ``e_R = 0.5 vee(Rd^T R - R^T Rd)``, ``e_w = w - R^T Rd w_d``,
    torque ``J (-kR e_R - kw e_w)``. Mixer: each motor in [0, max]; under saturation roll
    and pitch win over collective thrust, which wins over yaw.

    Differs from the firmware:

    - Everything runs at the rate it is called (the firmware: attitude 500 Hz, position
      100 Hz); gains are SI and mass/inertia-normalised (the firmware's are PWM-scaled).
    - Anti-windup: the integral is clamped per axis, as in the firmware, and also only
      integrates while that axis' error is inside a band (without it, a 1 m step leaves a
      slow tail).
    - Motor-lag compensation, which the firmware lacks. With the identified 0.14 s motor
      time constant a PD attitude loop needs ``kR < kw / tau`` and stays at a few rad/s.
      An internal copy of the first-order motor model, fed with the clamped commands,
      predicts each motor's thrust; the command is chosen so the prediction approaches
      the mixer's target as fast as a motor of ``compensated_motor_time_constant_s``
      would. The prediction starts at the first target after :meth:`reset` (as if the
      motors were already there, true for a hover start).
    """

    def __init__(self, params: VehicleParams) -> None:
        """Build the controller.

        Args:
            params: the vehicle's physical parameters and gains.
        """
        gains = params.gains
        self._mass_kg = params.mass_kg
        self._inertia = params.inertia_kgm2
        self._kp = gains.position_kp_per_s2
        self._kd = gains.position_kd_per_s
        self._ki = gains.position_ki_per_s3
        self._integral_limit = gains.position_integral_limit_m_s
        self._integral_band_m = gains.position_integral_band_m
        self._kr = gains.attitude_kr_per_s2
        self._kw = gains.attitude_kw_per_s
        self._max_thrust_n = params.max_thrust_per_motor_n
        self._motor_tau_s = params.motor_time_constant_s
        self._compensated_tau_s = gains.compensated_motor_time_constant_s
        motor_offset_m = params.arm_length_m / math.sqrt(2.0)
        self._thrust_per_roll_pitch_torque = 0.25 / motor_offset_m
        self._thrust_per_yaw_torque = 0.25 / params.torque_per_thrust_m
        self._integral = [0.0, 0.0, 0.0]
        self._predicted_thrusts_n: list[float] | None = None
        self._lag_dt_s = 0.0
        self._motor_alpha = self._lag_gain = 0.0
        self._setpoint: FullStateSetpoint | None = None
        self._setpoint_values: tuple[list[float], list[float], list[float], list[float], Vec]

    def reset(self) -> None:
        """Clear the position integral and the motor prediction (call when motors stop)."""
        self._integral = [0.0, 0.0, 0.0]
        self._predicted_thrusts_n = None
        self._setpoint = None

    def motor_thrusts_n(
        self, state: VehicleState, setpoint: FullStateSetpoint, dt_s: float
    ) -> np.ndarray:
        """One control step.

        Args:
            state: the vehicle's state (world frame, body rates in the body frame).
            setpoint: the full-state setpoint to track.
            dt_s: time since the previous call (s), for the integral and the motor model.

        Returns:
            Thrust commands of motors M1..M4 (N), each in [0, max_thrust_per_motor_n].

        Raises:
            ValueError: ``dt_s`` is not positive.
        """
        x, y, z, w = state.quat_xyzw.tolist()
        return np.array(
            self.thrusts_from(
                state.position_m.tolist(),
                state.velocity_mps.tolist(),
                quat_to_rows((x, y, z, w)),
                state.body_rates_radps.tolist(),
                setpoint,
                dt_s,
            )
        )

    def thrusts_from(
        self,
        position_m: Sequence[float],
        velocity_mps: Sequence[float],
        rotation_rows: tuple[Vec, Vec, Vec],
        body_rates_radps: Sequence[float],
        setpoint: FullStateSetpoint,
        dt_s: float,
    ) -> list[float]:
        """:meth:`motor_thrusts_n` on the state as Python floats (the simulation's per-step
        path): position and velocity in the world frame, the rows of the body-to-world
        rotation, body rates in the body frame."""
        if not dt_s > 0.0:
            raise ValueError(f"dt_s must be positive, got {dt_s}")
        position, velocity, acceleration, rates_d, heading = self._unpack(setpoint)
        r = rotation_rows
        body_axes: tuple[Vec, Vec, Vec] = (
            (r[0][0], r[1][0], r[2][0]),
            (r[0][1], r[1][1], r[2][1]),
            (r[0][2], r[1][2], r[2][2]),
        )
        thrust_vector = self._thrust_vector(
            position_m, velocity_mps, position, velocity, acceleration, dt_s
        )
        collective_n = self._mass_kg * _dot(thrust_vector, body_axes[2])
        torques = self._torques(body_rates_radps, body_axes, thrust_vector, heading, rates_d)
        targets = self._mix(collective_n, torques)
        return self._compensate_motor_lag(targets, dt_s)

    def _unpack(
        self, setpoint: FullStateSetpoint
    ) -> tuple[list[float], list[float], list[float], list[float], Vec]:
        # Streaming repeats one setpoint object for many physics steps: convert it once.
        if setpoint is not self._setpoint:
            yaw_rad = quat_to_yaw(setpoint.quat_xyzw)
            self._setpoint = setpoint
            self._setpoint_values = (
                setpoint.position_m.tolist(),
                setpoint.velocity_mps.tolist(),
                setpoint.acceleration_mps2.tolist(),
                setpoint.body_rates_radps.tolist(),
                (math.cos(yaw_rad), math.sin(yaw_rad), 0.0),
            )
        return self._setpoint_values

    def _thrust_vector(
        self,
        actual_position: Sequence[float],
        actual_velocity: Sequence[float],
        position: list[float],
        velocity: list[float],
        acceleration: list[float],
        dt_s: float,
    ) -> Vec:
        """Desired mass-normalised thrust vector, world frame (m/s^2)."""
        command = [0.0, 0.0, 0.0]
        for axis in range(3):
            error = position[axis] - actual_position[axis]
            integral = self._integral[axis]
            if -self._integral_band_m < error < self._integral_band_m:
                limit = self._integral_limit[axis]
                integral = _clamp(integral + error * dt_s, -limit, limit)
                self._integral[axis] = integral
            command[axis] = (
                acceleration[axis]
                + self._kp[axis] * error
                + self._kd[axis] * (velocity[axis] - actual_velocity[axis])
                + self._ki[axis] * integral
            )
        return (command[0], command[1], command[2] + GRAVITY_MPS2)

    def _torques(
        self,
        rates: Sequence[float],
        body_axes: tuple[Vec, Vec, Vec],
        thrust_vector: Vec,
        heading: Vec,
        rates_d: list[float],
    ) -> Vec:
        """Body torques (N m) that turn the body z along ``thrust_vector``.

        ``body_axes`` are the columns of R (body x, y, z in the world frame), ``heading``
        the setpoint's heading as a horizontal unit vector.
        """
        z_d = _unit(*thrust_vector, fallback=body_axes[2])
        y_d = _unit(*_cross(z_d, heading), fallback=body_axes[1])
        desired_axes = (_cross(y_d, z_d), y_d, z_d)
        # m[i][j] = (Rd^T R)[i][j]: desired axis i against actual axis j.
        a0, a1, a2 = body_axes
        m = [
            (
                d[0] * a0[0] + d[1] * a0[1] + d[2] * a0[2],
                d[0] * a1[0] + d[1] * a1[1] + d[2] * a1[2],
                d[0] * a2[0] + d[1] * a2[1] + d[2] * a2[2],
            )
            for d in desired_axes
        ]
        error_r = (
            0.5 * (m[2][1] - m[1][2]),
            0.5 * (m[0][2] - m[2][0]),
            0.5 * (m[1][0] - m[0][1]),
        )
        torques = [0.0, 0.0, 0.0]
        for axis in range(3):
            # (R^T Rd w_d)[axis] = sum_j m[j][axis] w_d[j]
            rate_d = m[0][axis] * rates_d[0] + m[1][axis] * rates_d[1] + m[2][axis] * rates_d[2]
            torques[axis] = self._inertia[axis] * (
                -self._kr[axis] * error_r[axis] - self._kw[axis] * (rates[axis] - rate_d)
            )
        return (torques[0], torques[1], torques[2])

    def _mix(self, collective_n: float, torques: Vec) -> list[float]:
        """Motor thrusts (N) in [0, max] for a collective thrust and body torques.

        Roll and pitch come first: if their spread does not fit in [0, max] they are
        scaled down, then the collective thrust is shifted as little as possible to fit
        them, then the yaw torque is scaled down to what the remaining margin allows.
        """
        max_n = self._max_thrust_n
        roll = self._thrust_per_roll_pitch_torque * torques[0]
        pitch = self._thrust_per_roll_pitch_torque * torques[1]
        yaw = self._thrust_per_yaw_torque * torques[2]
        attitude = [ROLL_SIGNS[i] * roll + PITCH_SIGNS[i] * pitch for i in range(4)]
        low, high = min(attitude), max(attitude)
        if high - low > max_n:
            scale = max_n / (high - low)
            attitude = [value * scale for value in attitude]
            low, high = low * scale, high * scale
        base = _clamp(0.25 * collective_n, -low, max_n - high)
        yaw_scale = 1.0
        for i in range(4):
            yaw_part = YAW_SIGNS[i] * yaw
            level = base + attitude[i]
            if yaw_part > 0.0:
                yaw_scale = min(yaw_scale, (max_n - level) / yaw_part)
            elif yaw_part < 0.0:
                yaw_scale = min(yaw_scale, level / -yaw_part)
        yaw_scale = max(yaw_scale, 0.0)
        return [
            _clamp(base + attitude[i] + yaw_scale * YAW_SIGNS[i] * yaw, 0.0, max_n)
            for i in range(4)
        ]

    def _compensate_motor_lag(self, targets: list[float], dt_s: float) -> list[float]:
        """Commands that make the modelled motors approach ``targets`` at the compensated rate."""
        predicted = self._predicted_thrusts_n
        if predicted is None:
            predicted = list(targets)
            self._predicted_thrusts_n = predicted
        if dt_s != self._lag_dt_s:  # the same step every call in the simulation
            self._lag_dt_s = dt_s
            self._motor_alpha = -math.expm1(-dt_s / self._motor_tau_s)
            self._lag_gain = -math.expm1(-dt_s / self._compensated_tau_s) / self._motor_alpha
        motor_alpha, gain = self._motor_alpha, self._lag_gain
        max_n = self._max_thrust_n
        commands = [0.0, 0.0, 0.0, 0.0]
        for i in range(4):
            command = _clamp(predicted[i] + gain * (targets[i] - predicted[i]), 0.0, max_n)
            predicted[i] += motor_alpha * (command - predicted[i])
            commands[i] = command
        return commands
