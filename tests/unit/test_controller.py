"""Closed-loop tests of the geometric controller on the simulated Crazyflie."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from flight.frames import matrix_to_quat, quat_to_yaw, tilt_rad, wrap_angle
from flight.types import FullStateSetpoint, VehicleState
from sim.controller import GeometricController
from sim.physics import Physics
from sim.vehicle_params import GRAVITY_MPS2, VehicleParams, load_vehicle

SETPOINT_PERIOD_S = 0.01
START_M = np.array([0.0, 0.0, 1.0])

# Step-response bounds (measured with configs/vehicles/cf21.yaml: x and z overshoot < 1 %,
# 5 %-settling ~1.8 s; yaw 90 deg overshoot ~4 %, settling ~0.9 s).
MAX_OVERSHOOT = 0.10
MAX_POSITION_SETTLING_S = 2.5
MAX_YAW_SETTLING_S = 1.5
# Circle tracking with feed-forward at 1.05 m/s (measured RMS ~7 cm, position-only setpoints
# ~60 cm). The error is mostly the identified drag (0.46 m/s^2 at 1 m/s), which the setpoint's
# feed-forward does not contain and which the firmware's controller does not compensate either;
# without drag the same circle is tracked to ~1.5 cm.
MAX_CIRCLE_RMS_ERROR_M = 0.08


@pytest.fixture(scope="module")
def params() -> VehicleParams:
    return load_vehicle("cf21")


def fly(
    physics: Physics, setpoint_at: Callable[[float], FullStateSetpoint], duration_s: float
) -> tuple[np.ndarray, list[VehicleState]]:
    """Stream ``setpoint_at(t)`` at 100 Hz for ``duration_s``; states after each period."""
    times, states = [], []
    start_s = physics.time_s
    for _ in range(round(duration_s / SETPOINT_PERIOD_S)):
        physics.commander.set_setpoint(setpoint_at(physics.time_s - start_s), physics.time_s)
        physics.step_for(SETPOINT_PERIOD_S)
        times.append(physics.time_s - start_s)
        states.append(physics.state())
    return np.array(times), states


def step_metrics(times: np.ndarray, response: np.ndarray, target: float) -> tuple[float, float]:
    """Overshoot (fraction of the step) and 5 %-settling time of a step from 0 to ``target``."""
    normalised = response / target
    overshoot = max(0.0, float(normalised.max()) - 1.0)
    outside = np.flatnonzero(np.abs(normalised - 1.0) > 0.05)
    settling_s = float(times[outside[-1]]) if outside.size else 0.0
    return overshoot, settling_s


def test_hover_holds_position_at_hover_thrust(params: VehicleParams) -> None:
    with Physics(params) as physics:
        physics.reset(START_M, hovering=True)
        fly(physics, lambda _t: FullStateSetpoint.hover(START_M), 2.0)
        error_m = np.linalg.norm(physics.state().position_m - START_M)
        thrusts_n = physics.vehicle.motor_thrusts_n
    assert error_m < 0.01
    hover_n = params.mass_kg * GRAVITY_MPS2 / 4.0
    assert np.all(np.abs(thrusts_n - hover_n) < 0.02 * hover_n)


@pytest.mark.parametrize("axis", [0, 2])
def test_one_metre_position_step(params: VehicleParams, axis: int) -> None:
    goal = START_M.copy()
    goal[axis] += 1.0
    with Physics(params) as physics:
        physics.reset(START_M, hovering=True)
        times, states = fly(physics, lambda _t: FullStateSetpoint.hover(goal), 4.0)
    response = np.array([s.position_m[axis] - START_M[axis] for s in states])
    overshoot, settling_s = step_metrics(times, response, 1.0)
    assert overshoot <= MAX_OVERSHOOT
    assert settling_s <= MAX_POSITION_SETTLING_S
    assert np.linalg.norm(states[-1].position_m - goal) < 0.02
    assert max(np.linalg.norm(s.position_m - START_M) for s in states) < 1.5  # no divergence


def test_yaw_step_of_90_degrees(params: VehicleParams) -> None:
    target_rad = math.pi / 2
    with Physics(params) as physics:
        physics.reset(START_M, hovering=True)
        times, states = fly(physics, lambda _t: FullStateSetpoint.hover(START_M, target_rad), 3.0)
    yaw = np.array([quat_to_yaw(s.quat_xyzw) for s in states])
    overshoot, settling_s = step_metrics(times, yaw, target_rad)
    assert overshoot <= MAX_OVERSHOOT
    assert settling_s <= MAX_YAW_SETTLING_S
    assert max(np.linalg.norm(s.position_m - START_M) for s in states) < 0.02


def circle_setpoint(t_s: float, radius_m: float, omega_radps: float) -> FullStateSetpoint:
    """A full-state setpoint on a horizontal circle around START_M, from analytic derivatives.

    Yaw stays 0. Attitude and body rates follow from differential flatness.
    """
    c, s = math.cos(omega_radps * t_s), math.sin(omega_radps * t_s)
    w = omega_radps
    position = START_M + radius_m * np.array([c - 1.0, s, 0.0])
    velocity = radius_m * w * np.array([-s, c, 0.0])
    acceleration = radius_m * w**2 * np.array([-c, -s, 0.0])
    jerk = radius_m * w**3 * np.array([s, -c, 0.0])
    thrust = acceleration + np.array([0.0, 0.0, GRAVITY_MPS2])
    z_body = thrust / np.linalg.norm(thrust)
    y_body = np.cross(z_body, [1.0, 0.0, 0.0])
    y_body /= np.linalg.norm(y_body)
    x_body = np.cross(y_body, z_body)
    rotation = np.column_stack([x_body, y_body, z_body])
    # d(z_body)/dt = w_body x z_body  ->  p = -h . y_body, q = h . x_body (yaw rate 0).
    h = (jerk - np.dot(z_body, jerk) * z_body) / np.linalg.norm(thrust)
    rates = np.array([-np.dot(h, y_body), np.dot(h, x_body), 0.0])
    return FullStateSetpoint(position, velocity, acceleration, matrix_to_quat(rotation), rates)


def circle_rms_error_m(params: VehicleParams, feed_forward: bool) -> float:
    """RMS position error over the second of two laps of a 0.5 m circle in 3 s (1.05 m/s)."""
    radius_m, omega_radps = 0.5, 2.0 * math.pi / 3.0

    def setpoint_at(t_s: float) -> FullStateSetpoint:
        setpoint = circle_setpoint(t_s, radius_m, omega_radps)
        return setpoint if feed_forward else FullStateSetpoint.hover(setpoint.position_m)

    with Physics(params) as physics:
        physics.reset(START_M, hovering=True)
        times, states = fly(physics, setpoint_at, 6.0)
    errors = [
        np.linalg.norm(state.position_m - circle_setpoint(t, radius_m, omega_radps).position_m)
        for t, state in zip(times, states, strict=True)
        if t > 3.0
    ]
    return math.sqrt(float(np.mean(np.square(errors))))


def test_tracks_a_circle_with_feed_forward(params: VehicleParams) -> None:
    rms_m = circle_rms_error_m(params, feed_forward=True)
    assert rms_m < MAX_CIRCLE_RMS_ERROR_M
    assert rms_m < circle_rms_error_m(params, feed_forward=False) / 5.0


def level_state(
    quat_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0),
) -> VehicleState:
    return VehicleState(0.0, START_M, np.zeros(3), np.array(quat_xyzw), np.zeros(3))


def test_mixer_signs_follow_the_crazyflie_layout(params: VehicleParams) -> None:
    controller = GeometricController(params)
    half = 0.5 * 0.1
    rolled_left_up = level_state((math.sin(half), 0.0, 0.0, math.cos(half)))  # +roll
    thrusts = controller.motor_thrusts_n(rolled_left_up, FullStateSetpoint.hover(START_M), 0.002)
    # Negative roll torque wanted: the right motors (M1, M2) push harder than the left (M3, M4).
    assert min(thrusts[0], thrusts[1]) > max(thrusts[2], thrusts[3])

    controller.reset()
    yawed_left = level_state((0.0, 0.0, math.sin(half), math.cos(half)))  # +yaw
    thrusts = controller.motor_thrusts_n(yawed_left, FullStateSetpoint.hover(START_M), 0.002)
    # Negative yaw torque wanted: the counter-clockwise propellers (M1, M3) push harder.
    assert min(thrusts[0], thrusts[2]) > max(thrusts[1], thrusts[3])


def test_commands_stay_in_the_motor_range_and_roll_beats_yaw(params: VehicleParams) -> None:
    controller = GeometricController(params)
    far_away = FullStateSetpoint.hover(START_M + np.array([50.0, -30.0, 20.0]), yaw_rad=3.0)
    for _ in range(10):
        thrusts = controller.motor_thrusts_n(level_state(), far_away, 0.002)
        assert np.all(thrusts >= 0.0)
        assert np.all(thrusts <= params.max_thrust_per_motor_n)
    fast_roll = VehicleState(
        0.0, START_M, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.array([-40.0, 0.0, 40.0])
    )
    controller.reset()
    thrusts = controller.motor_thrusts_n(fast_roll, FullStateSetpoint.hover(START_M), 0.002)
    # Braking both rates saturates the motors: roll (left motors M3, M4 up) gets all the
    # authority, the yaw correction (M1, M3 up) gives way entirely.
    max_n = params.max_thrust_per_motor_n
    assert thrusts == pytest.approx([0.0, 0.0, max_n, max_n], abs=1e-9)


def test_rejects_a_non_positive_time_step(params: VehicleParams) -> None:
    controller = GeometricController(params)
    with pytest.raises(ValueError, match="dt_s"):
        controller.motor_thrusts_n(level_state(), FullStateSetpoint.hover(START_M), 0.0)


def test_heading_error_wraps(params: VehicleParams) -> None:
    # A yaw setpoint of +179 deg from -179 deg turns 2 deg, not 358.
    with Physics(params) as physics:
        physics.reset(START_M, yaw_rad=math.radians(-179.0), hovering=True)
        target = math.radians(179.0)
        _, states = fly(physics, lambda _t: FullStateSetpoint.hover(START_M, target), 0.5)
    yaws = np.array([quat_to_yaw(s.quat_xyzw) for s in states])
    assert np.max(np.abs(wrap_angle(yaws - target))) < math.radians(3.0)
    assert max(tilt_rad(s.quat_xyzw) for s in states) < 0.05
