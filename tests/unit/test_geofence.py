"""The geofence: boxes and polygon prisms, waypoint clipping and whole-path checks."""

from __future__ import annotations

import numpy as np
import pytest

from flight.geofence import Geofence

# An L-shaped room: 4 m x 1 m along x, and 1 m x 3 m up the y axis at its left end.
L_ROOM = Geofence(
    polygon_m=((0.0, 0.0), (4.0, 0.0), (4.0, 1.0), (1.0, 1.0), (1.0, 3.0), (0.0, 3.0)),
    floor_m=0.0,
    ceiling_m=2.0,
    margin_m=0.2,
)


def test_a_box_keeps_waypoints_by_its_margin_and_checks_whole_paths() -> None:
    fence = Geofence.box((-1.0, -1.0, 0.0), (2.0, 1.0, 2.0), margin_m=0.25)
    inside = np.array([0.5, 0.5, 1.0])
    assert fence.clip(np.array([0.0, 0.0, 1.0]), inside) is inside
    clipped = fence.clip(np.array([0.0, 0.0, 1.0]), np.array([3.0, 0.0, 1.0]))
    assert clipped is not None
    np.testing.assert_allclose(clipped, [1.75, 0.0, 1.0], atol=1e-3)
    path = np.array([[0.0, 0.0, 1.0], [1.9, 0.9, 1.9]])
    assert fence.contains_path(path)
    assert not fence.contains_path(np.vstack([path, [2.01, 0.0, 1.0]]))
    assert not fence.contains([0.0, 0.0, -0.01])


def test_a_polygon_prism_knows_its_inside_corner() -> None:
    assert L_ROOM.contains([3.5, 0.5, 1.0])
    assert L_ROOM.contains([0.5, 2.5, 1.0])
    assert not L_ROOM.contains([2.0, 2.0, 1.0])  # the missing square of the L
    assert not L_ROOM.contains([0.5, 0.5, 2.1])
    assert L_ROOM.inside_margin(np.array([0.5, 0.5, 1.0]))
    assert not L_ROOM.inside_margin(np.array([1.1, 1.1, 1.0]))  # 0.1 m from the inner corner
    # A waypoint across the missing square is cut where the line leaves the margin.
    clipped = L_ROOM.clip(np.array([0.5, 2.5, 1.0]), np.array([2.5, 0.5, 1.0]))
    assert clipped is not None
    assert L_ROOM.inside_margin(clipped)
    assert np.linalg.norm(clipped - [0.5, 2.5, 1.0]) < np.linalg.norm([2.0, 2.0])
    # From inside the margin band the line is followed into the inner region first.
    from_band = L_ROOM.clip(np.array([0.1, 0.5, 1.0]), np.array([0.6, 0.5, 1.0]))
    assert from_band is not None and from_band[0] == pytest.approx(0.6)
    # A line that never reaches the inner region is refused.
    assert L_ROOM.clip(np.array([0.1, 0.5, 1.0]), np.array([0.05, 0.5, 1.0])) is None


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"min_m": (0.0, 0.0, 0.0), "max_m": (1.0, -1.0, 1.0)}, "min_m must lie below max_m"),
        ({"min_m": (0.0, 0.0, 0.0), "max_m": (1.0, 1.0, 1.0), "margin_m": 0.6}, "margin_m"),
        ({"min_m": (0.0, 0.0, 0.0)}, "both min_m and max_m"),
        ({}, "either min_m and max_m"),
        ({"polygon_m": ((0.0, 0.0), (1.0, 0.0)), "floor_m": 0.0, "ceiling_m": 2.0}, "3 corners"),
        (
            {"polygon_m": ((0, 0), (1, 0), (1, 1)), "floor_m": 2.0, "ceiling_m": 1.0},
            "floor_m 2.0 must lie below",
        ),
        (
            {"polygon_m": ((0, 0), (1, 1), (2, 2)), "floor_m": 0.0, "ceiling_m": 1.0},
            "no area",
        ),
    ],
)
def test_a_malformed_fence_is_refused(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Geofence(**kwargs)  # type: ignore[arg-type]


def test_a_box_and_the_prism_of_its_corners_agree_everywhere() -> None:
    box = Geofence.box((-1.0, 0.5, 0.0), (3.0, 2.5, 2.0), margin_m=0.25)
    prism = Geofence(
        polygon_m=((-1.0, 0.5), (3.0, 0.5), (3.0, 2.5), (-1.0, 2.5)),
        floor_m=0.0,
        ceiling_m=2.0,
        margin_m=0.25,
    )
    rng = np.random.default_rng(3)
    points = rng.uniform((-1.5, 0.0, -0.3), (3.5, 3.0, 2.3), (400, 3))
    points[:20, 0] = 3.0  # on a wall: inside
    inside = [box.contains(point) for point in points]
    assert inside == [prism.contains(point) for point in points]
    assert 50 < sum(inside) < 350
    margin = [box.inside_margin(point) for point in points]
    assert margin == [prism.inside_margin(point) for point in points]
    assert sum(margin) < sum(inside)
    for start, target in zip(points[:40], points[40:80], strict=True):
        from_box, from_prism = box.clip(start, target), prism.clip(start, target)
        assert (from_box is None) == (from_prism is None)
        if from_box is not None and from_prism is not None:
            assert np.allclose(from_box, from_prism, atol=1e-6)
