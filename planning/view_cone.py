"""The camera's view cone, and clipping a policy's waypoint into it ("look before you leap").

Points are in the heading frame (x forward, y left, z up, centred on the vehicle). The
camera frame is the heading frame pitched up by ``camera_pitch_deg`` about y. A point is
in view when it lies in the pinhole frustum: positive depth ``x_cam``, azimuth
``atan2(y_cam, x_cam)`` within half the horizontal FOV, elevation ``atan2(z_cam, x_cam)``
within half the vertical FOV (a rectangle in the image), and range ``|p|`` within
[min_range_m, max_range_m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flight.frames import pitch_matrix
from flight.types import Waypoint

STAY_RADIUS_M = 0.02
"""Waypoints closer than this to the vehicle mean "stay here" (m)."""
_BOUNDARY_TOLERANCE = 1e-9
"""Relative slack of :func:`in_view`, so clipped points on the boundary count as in view."""


@dataclass(frozen=True)
class ViewCone:
    """The camera's field of view.

    Attributes:
        horizontal_fov_deg: full horizontal field of view, in (0, 180).
        vertical_fov_deg: full vertical field of view, in (0, 180).
        min_range_m: nearest range of an expert's candidate, positive (a policy's nearer
            waypoint is flown as proposed, see :func:`clip_waypoint`).
        max_range_m: farthest range of a waypoint, above ``min_range_m``.
        camera_pitch_deg: camera axis elevation above the heading frame's x axis (positive
            = pitched up), in (-90, 90).
        turn_threshold_deg: horizontal bearings beyond this (e.g. behind) make a turn in
            place; between half the horizontal FOV and 180.
    """

    horizontal_fov_deg: float
    vertical_fov_deg: float
    min_range_m: float
    max_range_m: float
    camera_pitch_deg: float
    turn_threshold_deg: float

    def __post_init__(self) -> None:
        for name in ("horizontal_fov_deg", "vertical_fov_deg"):
            value = getattr(self, name)
            if not 0.0 < value < 180.0:
                raise ValueError(f"ViewCone.{name} must be in (0, 180) deg, got {value}")
        if not 0.0 < self.min_range_m < self.max_range_m < math.inf:
            raise ValueError(
                "ViewCone needs 0 < min_range_m < max_range_m < inf, got "
                f"{self.min_range_m} and {self.max_range_m}"
            )
        if not -90.0 < self.camera_pitch_deg < 90.0:
            raise ValueError(
                f"ViewCone.camera_pitch_deg must be in (-90, 90) deg, got {self.camera_pitch_deg}"
            )
        if not 0.5 * self.horizontal_fov_deg <= self.turn_threshold_deg <= 180.0:
            raise ValueError(
                "ViewCone.turn_threshold_deg must be between half the horizontal FOV and 180 "
                f"deg, got {self.turn_threshold_deg}"
            )


@dataclass(frozen=True)
class ClippedWaypoint:
    """A waypoint after clipping into the view cone.

    Attributes:
        waypoint: the waypoint to fly, heading frame.
        clipped: True when the waypoint differs from the one proposed.
        turn_in_place: True when it is a turn in place towards the proposed waypoint.
    """

    waypoint: Waypoint
    clipped: bool
    turn_in_place: bool


def _camera_axes(cone: ViewCone) -> np.ndarray:
    """Rotation (3x3) whose columns are the camera's x, y, z axes in the heading frame."""
    return pitch_matrix(cone.camera_pitch_deg)


def in_view(
    points_heading: np.ndarray, cone: ViewCone, min_range_m: float | None = None
) -> np.ndarray:
    """Whether heading-frame points (N, 3) (m) lie in the view cone, no nearer than
    ``min_range_m`` (default: the cone's); bool (N,)."""
    points = np.asarray(points_heading, dtype=float)
    camera = points @ _camera_axes(cone)
    depth = camera[..., 0]
    range_m = np.linalg.norm(points, axis=-1)
    slack = 1.0 + _BOUNDARY_TOLERANCE
    tan_h = math.tan(math.radians(0.5 * cone.horizontal_fov_deg)) * slack
    tan_v = math.tan(math.radians(0.5 * cone.vertical_fov_deg)) * slack
    return (
        (depth > 0.0)
        & (np.abs(camera[..., 1]) <= tan_h * depth)
        & (np.abs(camera[..., 2]) <= tan_v * depth)
        & (range_m >= (cone.min_range_m if min_range_m is None else min_range_m) / slack)
        & (range_m <= cone.max_range_m * slack)
    )


def clip_waypoint(waypoint: Waypoint, cone: ViewCone) -> ClippedWaypoint:
    """Clip a heading-frame waypoint into the view cone.

    Inside the cone the waypoint is unchanged, and so is one nearer than ``min_range_m``
    in the cone's directions: a short step is flown as proposed, never pushed out (a
    policy that all but stops before an obstacle is not driven on into it). Otherwise,
    with a horizontal bearing ``atan2(y, x)`` within ``turn_threshold_deg``, its camera
    azimuth and elevation are clamped to the half-FOVs and its range to at most
    ``max_range_m``; its yaw is kept.
    Beyond the threshold it becomes a turn in place: zero offset, yaw = the bearing (rad),
    so the camera looks towards it next. A waypoint with (nearly) zero offset is a turn in
    place by its own yaw: the policy asks to stay where it is.
    """
    position = waypoint.position_m
    if float(np.linalg.norm(position)) < STAY_RADIUS_M:
        stay = Waypoint(np.zeros(3), waypoint.yaw_rad)
        return ClippedWaypoint(stay, clipped=bool(np.any(position)), turn_in_place=True)
    if in_view(position[None], cone, min_range_m=0.0)[0]:
        return ClippedWaypoint(waypoint, clipped=False, turn_in_place=False)
    bearing_rad = math.atan2(position[1], position[0])
    if abs(bearing_rad) > math.radians(cone.turn_threshold_deg):
        return ClippedWaypoint(Waypoint(np.zeros(3), bearing_rad), clipped=True, turn_in_place=True)
    axes = _camera_axes(cone)
    x_cam, y_cam, z_cam = position @ axes
    depth = max(x_cam, 0.0)  # points behind the image plane clamp to the nearest edge
    half_h = math.radians(0.5 * cone.horizontal_fov_deg)
    half_v = math.radians(0.5 * cone.vertical_fov_deg)
    azimuth = min(max(math.atan2(y_cam, depth), -half_h), half_h)
    elevation = min(max(math.atan2(z_cam, depth), -half_v), half_v)
    direction_cam = np.array([1.0, math.tan(azimuth), math.tan(elevation)])
    direction = axes @ direction_cam / np.linalg.norm(direction_cam)
    range_m = min(float(np.linalg.norm(position)), cone.max_range_m)
    return ClippedWaypoint(
        Waypoint(direction * range_m, waypoint.yaw_rad), clipped=True, turn_in_place=False
    )
