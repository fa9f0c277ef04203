"""Tests of planning.flatness: the flat-output sample to full-state setpoint map."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flight.frames import quat_to_matrix, quat_to_yaw, tilt_rad, wrap_angle, yaw_to_quat
from flight.types import FlatState
from planning.flatness import setpoint_from_flat
from planning.minsnap import EndCondition, plan_segment

GRAVITY_MPS2 = 9.81
FD_STEP_S = 1e-4
RATE_TOLERANCE_RADPS = 1e-6
"""Central differences of the attitude at 1e-4 s: truncation error ~1e-8 rad/s here."""


def test_hover_gives_yaw_quaternion_and_zero_rates() -> None:
    setpoint = setpoint_from_flat(FlatState.at_rest([1.0, 2.0, 0.5]))
    np.testing.assert_allclose(setpoint.quat_xyzw, [0.0, 0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_array_equal(setpoint.body_rates_radps, 0.0)
    np.testing.assert_array_equal(setpoint.position_m, [1.0, 2.0, 0.5])
    turned = setpoint_from_flat(FlatState.at_rest(np.zeros(3), yaw_rad=0.7))
    np.testing.assert_allclose(turned.quat_xyzw, yaw_to_quat(0.7), atol=1e-15)
    np.testing.assert_array_equal(turned.body_rates_radps, 0.0)


def test_free_fall_is_rejected() -> None:
    falling = FlatState(np.zeros(3), np.zeros(3), [0.0, 0.0, -GRAVITY_MPS2], np.zeros(3))
    with pytest.raises(ValueError, match="free fall"):
        setpoint_from_flat(falling, GRAVITY_MPS2)


def _attitude(trajectory_sample: FlatState) -> np.ndarray:
    return quat_to_matrix(setpoint_from_flat(trajectory_sample, GRAVITY_MPS2).quat_xyzw)


def test_round_trip_along_a_min_snap_trajectory() -> None:
    start = FlatState(
        [0.0, 0.0, 1.0], [1.0, -0.5, 0.3], [2.0, 3.0, -1.0], [-4.0, 6.0, 2.0], 0.4, 1.2
    )
    trajectory = plan_segment(start, np.array([2.0, 1.5, 1.5, -2.0]), 1.5, EndCondition.REST)
    max_tilt_rad = 0.0
    max_correction_radps = 0.0
    for t_s in np.linspace(0.05, 1.45, 40):
        sample = trajectory.sample(float(t_s))
        setpoint = setpoint_from_flat(sample, GRAVITY_MPS2)
        rotation = quat_to_matrix(setpoint.quat_xyzw)
        # The quaternion's (ZYX) yaw is the sample's yaw.
        assert abs(wrap_angle(quat_to_yaw(setpoint.quat_xyzw) - sample.yaw_rad)) < 1e-9
        # Body Z is along a + g e3.
        thrust = sample.acceleration_mps2 + np.array([0.0, 0.0, GRAVITY_MPS2])
        np.testing.assert_allclose(rotation[:, 2], thrust / np.linalg.norm(thrust), atol=1e-12)
        # Body rates match central differences of the attitude.
        before = _attitude(trajectory.sample(float(t_s) - FD_STEP_S))
        after = _attitude(trajectory.sample(float(t_s) + FD_STEP_S))
        omega_hat = rotation.T @ (after - before) / (2 * FD_STEP_S)
        finite_difference = np.array([omega_hat[2, 1], omega_hat[0, 2], omega_hat[1, 0]])
        np.testing.assert_allclose(
            setpoint.body_rates_radps, finite_difference, atol=RATE_TOLERANCE_RADPS
        )
        max_tilt_rad = max(max_tilt_rad, tilt_rad(setpoint.quat_xyzw))
        firmware_yaw_rate = sample.yaw_rate_radps * rotation[2, 2]
        max_correction_radps = max(
            max_correction_radps, abs(setpoint.body_rates_radps[2] - firmware_yaw_rate)
        )
    # The case is demanding: large tilts, and roll and pitch rates that make the exact
    # yaw-axis rate differ from the firmware's yaw_rate * z_b.z by far more than the tolerance.
    assert max_tilt_rad > math.radians(20.0)
    assert max_correction_radps > 1000 * RATE_TOLERANCE_RADPS
