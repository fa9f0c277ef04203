"""Rotation and frame conversions: the only module that converts quaternions.

Quaternions are ``(x, y, z, w)``, body to world. The heading frame is the world
frame rotated by the vehicle's yaw about Z and centred on the vehicle.
"""

from __future__ import annotations

import numpy as np

FloatArray = np.ndarray


def quat_to_matrix(quat_xyzw: FloatArray) -> FloatArray:
    """Rotation matrix (3x3, body to world) of a unit quaternion."""
    x, y, z, w = np.asarray(quat_xyzw, dtype=float) / np.linalg.norm(quat_xyzw)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_to_rows(
    quat_xyzw: tuple[float, float, float, float],
) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]:
    """The rotation matrix of :func:`quat_to_matrix` as rows of Python floats, for the
    simulation's per-step code, where numpy's per-call cost would dominate."""
    x, y, z, w = quat_xyzw
    scale = 2.0 / (x * x + y * y + z * z + w * w)
    return (
        (1.0 - scale * (y * y + z * z), scale * (x * y - z * w), scale * (x * z + y * w)),
        (scale * (x * y + z * w), 1.0 - scale * (x * x + z * z), scale * (y * z - x * w)),
        (scale * (x * z - y * w), scale * (y * z + x * w), 1.0 - scale * (x * x + y * y)),
    )


def matrix_to_quat(rotation: FloatArray) -> FloatArray:
    """Unit quaternion ``(x, y, z, w)`` with ``w >= 0`` of a rotation matrix."""
    m = np.asarray(rotation, dtype=float)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * np.sqrt(trace + 1.0)
        quat = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        quat = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        quat = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        quat = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
    q = np.array(quat)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def pitch_matrix(pitch_deg: float) -> FloatArray:
    """Rotation (3x3) about Y that tilts the X axis up by ``pitch_deg``; its columns are
    the tilted frame's axes."""
    pitch = np.radians(pitch_deg)
    c, s = np.cos(pitch), np.sin(pitch)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def quat_multiply(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton product ``a * b`` of ``(x, y, z, w)`` quaternions: ``b``, then ``a``."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def yaw_to_quat(yaw_rad: float) -> FloatArray:
    """Quaternion of a pure rotation by ``yaw_rad`` about world Z."""
    return np.array([0.0, 0.0, np.sin(0.5 * yaw_rad), np.cos(0.5 * yaw_rad)])


def quat_to_yaw(quat_xyzw: FloatArray) -> float:
    """Yaw (rad, ZYX Euler convention) of a quaternion."""
    x, y, z, w = quat_xyzw
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def quat_to_roll_pitch_yaw(quat_xyzw: FloatArray) -> FloatArray:
    """Roll, pitch, yaw (rad, ZYX Euler convention) of a quaternion."""
    x, y, z, w = quat_xyzw
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


def tilt_rad(quat_xyzw: FloatArray) -> float:
    """Angle between the body Z axis and world Z (rad)."""
    x, y, _, _ = quat_xyzw
    cos_tilt = 1 - 2 * (x * x + y * y)
    return float(np.arccos(np.clip(cos_tilt, -1.0, 1.0)))


def wrap_angle(angle_rad: FloatArray | float) -> FloatArray | float:
    """Wrap an angle (or array of angles) into [-pi, pi)."""
    return (np.asarray(angle_rad) + np.pi) % (2 * np.pi) - np.pi


def world_to_heading_matrix(yaw_rad: float) -> FloatArray:
    """Rotation (3x3) taking world-frame vectors into the heading frame of yaw ``yaw_rad``."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def world_to_heading(vector_world: FloatArray, yaw_rad: float) -> FloatArray:
    """Rotate world-frame vectors (..., 3) into the heading frame of yaw ``yaw_rad``."""
    return np.asarray(vector_world) @ world_to_heading_matrix(yaw_rad).T


def heading_to_world(vector_heading: FloatArray, yaw_rad: float) -> FloatArray:
    """Rotate heading-frame vectors (..., 3) of yaw ``yaw_rad`` into the world frame."""
    return np.asarray(vector_heading) @ world_to_heading_matrix(yaw_rad)
