"""Tests of planning.view_cone: clipping waypoints into the camera's view cone."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flight.types import Waypoint
from planning.view_cone import ViewCone, clip_waypoint, in_view

CONE = ViewCone(
    horizontal_fov_deg=90.0,
    vertical_fov_deg=60.0,
    min_range_m=0.3,
    max_range_m=3.0,
    camera_pitch_deg=10.0,
    turn_threshold_deg=100.0,
)


def _camera_angles_deg(point: np.ndarray) -> tuple[float, float]:
    """Azimuth and elevation of a heading-frame point in the camera pitched up by 10 deg."""
    pitch = math.radians(CONE.camera_pitch_deg)
    x = point[0] * math.cos(pitch) + point[2] * math.sin(pitch)
    z = -point[0] * math.sin(pitch) + point[2] * math.cos(pitch)
    return math.degrees(math.atan2(point[1], x)), math.degrees(math.atan2(z, x))


def test_inside_is_unchanged() -> None:
    waypoint = Waypoint([1.5, 0.4, 0.5], 0.3)
    result = clip_waypoint(waypoint, CONE)
    assert result.waypoint is waypoint
    assert not result.clipped and not result.turn_in_place


def test_outside_is_clamped_onto_the_cone_boundary() -> None:
    sideways = Waypoint([1.0, 1.7, 0.2], -0.4)  # bearing ~60 deg, beyond the 45 deg half-FOV
    result = clip_waypoint(sideways, CONE)
    assert result.clipped and not result.turn_in_place
    azimuth, elevation = _camera_angles_deg(result.waypoint.position_m)
    assert azimuth == pytest.approx(45.0)
    assert abs(elevation) < 30.0
    assert np.linalg.norm(result.waypoint.position_m) == pytest.approx(
        np.linalg.norm([1.0, 1.7, 0.2])
    )
    assert result.waypoint.yaw_rad == -0.4
    assert in_view(result.waypoint.position_m[None], CONE)[0]

    above = Waypoint([1.0, 0.0, 2.0], 0.0)
    azimuth, elevation = _camera_angles_deg(clip_waypoint(above, CONE).waypoint.position_m)
    assert (azimuth, elevation) == (pytest.approx(0.0, abs=1e-9), pytest.approx(30.0))

    below = Waypoint([0.5, -0.3, -4.0], 0.0)  # behind the image plane: clamps to the bottom edge
    azimuth, elevation = _camera_angles_deg(clip_waypoint(below, CONE).waypoint.position_m)
    assert azimuth < 0.0 and elevation == pytest.approx(-30.0)


def test_behind_turns_in_place_towards_the_waypoint() -> None:
    left = clip_waypoint(Waypoint([-2.0, 0.5, 0.0], 0.0), CONE)
    assert left.turn_in_place and left.clipped
    np.testing.assert_array_equal(left.waypoint.position_m, 0.0)
    assert left.waypoint.yaw_rad == pytest.approx(math.atan2(0.5, -2.0))
    assert left.waypoint.yaw_rad > 0.0
    right = clip_waypoint(Waypoint([-2.0, -0.5, 0.0], 0.0), CONE)
    assert right.turn_in_place and right.waypoint.yaw_rad < 0.0


def test_a_near_step_is_flown_as_proposed_not_pushed_out_to_the_minimum_range() -> None:
    near = clip_waypoint(Waypoint([0.05, 0.01, 0.01], 0.2), CONE)
    assert not near.clipped and not near.turn_in_place
    np.testing.assert_array_equal(near.waypoint.position_m, [0.05, 0.01, 0.01])
    steep = clip_waypoint(Waypoint([0.05, 0.0, -0.1], 0.0), CONE)  # below the cone
    assert steep.clipped and not steep.turn_in_place
    assert np.linalg.norm(steep.waypoint.position_m) == pytest.approx(math.hypot(0.05, 0.1))
    assert in_view(steep.waypoint.position_m[None], CONE, min_range_m=0.0)[0]
    assert not in_view(np.array([[0.05, 0.01, 0.01]]), CONE)[0]  # expert candidates: 0.3 m on


def test_range_is_clamped() -> None:
    far = clip_waypoint(Waypoint([8.0, 1.0, 1.0], 0.0), CONE)
    assert np.linalg.norm(far.waypoint.position_m) == pytest.approx(3.0)
    np.testing.assert_allclose(
        far.waypoint.position_m / 3.0, np.array([8.0, 1.0, 1.0]) / math.sqrt(66)
    )


def test_in_view_batch_and_clipped_points_are_in_view() -> None:
    points = np.array([[1.0, 0.0, 0.0], [1.0, 1.1, 0.0], [-1.0, 0.0, 0.0], [5.0, 0.0, 0.5]])
    np.testing.assert_array_equal(in_view(points, CONE), [True, False, False, False])
    rng = np.random.default_rng(20)
    for point in rng.uniform(-4.0, 4.0, (500, 3)):
        result = clip_waypoint(Waypoint(point, 0.0), CONE)
        if not result.turn_in_place:
            assert in_view(result.waypoint.position_m[None], CONE)[0]


def test_cone_validation() -> None:
    with pytest.raises(ValueError, match="horizontal_fov_deg"):
        ViewCone(0.0, 60.0, 0.3, 3.0, 0.0, 100.0)
    with pytest.raises(ValueError, match="min_range_m"):
        ViewCone(90.0, 60.0, 3.0, 3.0, 0.0, 100.0)
    with pytest.raises(ValueError, match="turn_threshold_deg"):
        ViewCone(90.0, 60.0, 0.3, 3.0, 0.0, 30.0)


def test_a_zero_offset_stays_and_turns_by_its_own_yaw() -> None:
    result = clip_waypoint(Waypoint(np.array([0.005, 0.0, 0.0]), 0.4), CONE)
    assert result.turn_in_place and result.clipped
    np.testing.assert_array_equal(result.waypoint.position_m, np.zeros(3))
    assert result.waypoint.yaw_rad == pytest.approx(0.4)
