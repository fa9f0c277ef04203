"""Differential flatness: a flat-output sample to a full-state setpoint.

The attitude is built from the thrust direction and the yaw: ``z_b = (a + g e3)/|a + g e3|``,
``x_b = normalize(y_c x z_b)`` with ``y_c = [-sin yaw, cos yaw, 0]`` and ``y_b = z_b x x_b``.
This is the construction whose ZYX yaw (:func:`flight.frames.quat_to_yaw`) equals the
sample's yaw exactly, also when roll and pitch are both non-zero. (The firmware's
``pptraj`` builds ``y_b = normalize(z_b x x_c)`` instead, whose ZYX yaw is off by about
roll x pitch.)

Body rates follow from the derivative of the body axes: with thrust per mass
``f = |a + g e3|`` and ``h_w = (j - (z_b . j) z_b)/f`` (the derivative of ``z_b``),
``p = -h_w . y_b`` and ``q = h_w . x_b`` as in the firmware, and the exact yaw-axis rate of
this construction ``r = (yaw_rate x_c . x_b + (y_c . z_b) q)/(y_c . y_b)``; the firmware's
``yaw_rate z_b.z`` drops the second term, which is of order pitch x roll rate.
"""

from __future__ import annotations

import math

import numpy as np

from flight.frames import matrix_to_quat
from flight.types import FlatState, FullStateSetpoint

GRAVITY_MPS2 = 9.81
MIN_THRUST_MPS2 = 1e-3
"""Below this thrust per mass (m/s^2) the attitude is undefined (free fall)."""
MIN_AXIS_NORM = 1e-6
"""Below this ``|y_c x z_b|`` the body Z axis lies along the heading's lateral axis."""


def setpoint_from_flat(sample: FlatState, gravity_mps2: float = GRAVITY_MPS2) -> FullStateSetpoint:
    """The full-state setpoint that tracks a flat-output sample.

    Args:
        sample: position (m), velocity (m/s), acceleration (m/s^2), jerk (m/s^3), yaw
            (rad) and yaw rate (rad/s), world frame.
        gravity_mps2: gravitational acceleration (m/s^2), along -Z.

    Returns:
        The setpoint: position, velocity and acceleration copied, attitude from the thrust
        direction and yaw, body rates (rad/s) from jerk and yaw rate.

    Raises:
        ValueError: in free fall (``|a + g e3|`` below :data:`MIN_THRUST_MPS2`) or when the
            body Z axis would lie along the heading's lateral axis (90 degrees of roll).
    """
    # Python floats: with 3-vectors, numpy's per-call cost would dominate (a setpoint a tick).
    ax, ay, az = sample.acceleration_mps2.tolist()
    tx, ty, tz = ax, ay, az + gravity_mps2
    thrust_mps2 = math.sqrt(tx * tx + ty * ty + tz * tz)
    if thrust_mps2 < MIN_THRUST_MPS2:
        raise ValueError(
            f"free fall: |a + g e3| = {thrust_mps2:.3g} m/s^2 < {MIN_THRUST_MPS2} m/s^2, "
            "the attitude is undefined"
        )
    z_b = (tx / thrust_mps2, ty / thrust_mps2, tz / thrust_mps2)
    cos_yaw, sin_yaw = math.cos(sample.yaw_rad), math.sin(sample.yaw_rad)
    x_c = (cos_yaw, sin_yaw, 0.0)
    y_c = (-sin_yaw, cos_yaw, 0.0)
    x_axis = _cross(y_c, z_b)
    x_norm = math.sqrt(_dot(x_axis, x_axis))
    if x_norm < MIN_AXIS_NORM:
        raise ValueError("the body Z axis lies along the heading's lateral axis (90 deg roll)")
    x_b = (x_axis[0] / x_norm, x_axis[1] / x_norm, x_axis[2] / x_norm)
    y_b = _cross(z_b, x_b)
    jerk = sample.jerk_mps3.tolist()
    along = _dot(z_b, jerk)
    h_w = tuple((jerk[i] - along * z_b[i]) / thrust_mps2 for i in range(3))
    roll_rate = -_dot(h_w, y_b)
    pitch_rate = _dot(h_w, x_b)
    # y_c . y_b equals |y_c x z_b|.
    yaw_rate = (sample.yaw_rate_radps * _dot(x_c, x_b) + _dot(y_c, z_b) * pitch_rate) / x_norm
    rotation = np.array([x_b, y_b, z_b]).T
    return FullStateSetpoint(
        position_m=sample.position_m,
        velocity_mps=sample.velocity_mps,
        acceleration_mps2=sample.acceleration_mps2,
        quat_xyzw=matrix_to_quat(rotation),
        body_rates_radps=np.array([roll_rate, pitch_rate, yaw_rate]),
    )


Vec = tuple[float, ...]


def _cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
