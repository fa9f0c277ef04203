"""The geofence: a box, or a polygon prism with a floor and a ceiling, the vehicle must stay in.

In a profile (``geofence:``) either ``min_m`` and ``max_m`` (an axis-aligned box), or
``polygon_m`` (the corners in x, y, in order, of a simple polygon) with ``floor_m`` and
``ceiling_m``; and ``margin_m``, how far inside its walls planned waypoints stay.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

PATH_SAMPLES = 32
"""Points per planned segment checked against the fence."""
CLIP_SAMPLES = 64
"""Points along a segment searched when a waypoint is moved inside the fence."""

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


class GeofenceError(ValueError):
    """A start or goal lies outside the fence: nothing may be flown."""


@dataclass(frozen=True)
class Geofence:
    """A prism in the world frame (m): a polygon in x, y from ``floor_m`` to ``ceiling_m``,
    or the box ``min_m``..``max_m``. Every planned segment must stay inside it over its whole
    duration; waypoints are kept ``margin_m`` inside its walls, floor and ceiling."""

    min_m: Vec3 | None = None
    max_m: Vec3 | None = None
    polygon_m: tuple[Vec2, ...] = ()
    floor_m: float | None = None
    ceiling_m: float | None = None
    margin_m: float = 0.2

    def __post_init__(self) -> None:
        box = self.min_m is not None or self.max_m is not None
        prism = bool(self.polygon_m) or self.floor_m is not None or self.ceiling_m is not None
        if box == prism:
            raise ValueError(
                "give either min_m and max_m (a box) or polygon_m, floor_m and ceiling_m"
            )
        if box:
            if self.min_m is None or self.max_m is None:
                raise ValueError("a box needs both min_m and max_m")
            if not all(lo < hi for lo, hi in zip(self.min_m, self.max_m, strict=True)):
                raise ValueError(
                    f"min_m must lie below max_m on every axis, got {self.min_m}, {self.max_m}"
                )
        else:
            if self.floor_m is None or self.ceiling_m is None or len(self.polygon_m) < 3:
                raise ValueError("a prism needs polygon_m (3 corners or more), floor_m, ceiling_m")
            if self.floor_m >= self.ceiling_m:
                raise ValueError(
                    f"floor_m {self.floor_m} must lie below ceiling_m {self.ceiling_m}"
                )
            if abs(_signed_area(self.corners_xy)) < 1e-9:
                raise ValueError("polygon_m encloses no area")
        depth_m = self._inner_depth_m()
        if not 0.0 <= self.margin_m < depth_m:
            raise ValueError(f"margin_m must be in [0, {depth_m:.2f}), got {self.margin_m}")

    @classmethod
    def box(cls, min_m: Vec3, max_m: Vec3, margin_m: float = 0.2) -> Geofence:
        """An axis-aligned box."""
        return cls(min_m=min_m, max_m=max_m, margin_m=margin_m)

    @property
    def corners_xy(self) -> np.ndarray:
        """The polygon's corners (N, 2); a box's four."""
        if self.min_m is not None and self.max_m is not None:
            (x0, y0, _), (x1, y1, _) = self.min_m, self.max_m
            return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
        return np.asarray(self.polygon_m, dtype=float)

    @property
    def z_range_m(self) -> tuple[float, float]:
        """Floor and ceiling."""
        if self.min_m is not None and self.max_m is not None:
            return self.min_m[2], self.max_m[2]
        assert self.floor_m is not None and self.ceiling_m is not None
        return self.floor_m, self.ceiling_m

    def describe(self) -> str:
        """The fence in words, for messages."""
        if self.min_m is not None:
            return f"the box {list(self.min_m)}..{list(self.max_m or ())}"
        low, high = self.z_range_m
        return f"the polygon {[list(c) for c in self.polygon_m]} from z {low} to {high}"

    def contains(self, point_m: Sequence[float] | np.ndarray) -> bool:
        """Whether ``point_m`` lies inside the fence."""
        return bool(self.contains_path(np.asarray(point_m, dtype=float)[None, :3]))

    def contains_path(self, points_m: np.ndarray) -> bool:
        """Whether every row of ``points_m`` (N, 3) lies inside the fence."""
        return bool(self._inside(np.asarray(points_m, dtype=float)[:, :3], 0.0).all())

    def inside_margin(self, point_m: np.ndarray) -> bool:
        """Whether ``point_m`` lies at least ``margin_m`` inside the walls, floor and ceiling."""
        return bool(self._inside(np.asarray(point_m, dtype=float)[None, :3], self.margin_m)[0])

    def clip(self, start_m: np.ndarray, target_m: np.ndarray) -> np.ndarray | None:
        """The waypoint to fly to instead of ``target_m`` from ``start_m``: ``target_m`` if
        the line to it stays ``margin_m`` inside the fence, else the farthest point along
        the line before it leaves that inner region (once it has entered it, if
        ``start_m`` lies outside); None if the line never enters it."""
        start, target = np.asarray(start_m, dtype=float), np.asarray(target_m, dtype=float)
        fractions = np.linspace(0.0, 1.0, CLIP_SAMPLES + 1)
        points = start + fractions[:, None] * (target - start)
        inside = self._inside(points, self.margin_m)
        if not inside.any():
            return None
        first = int(np.argmax(inside))
        outside_after = np.flatnonzero(~inside[first:])
        if outside_after.size == 0:
            return target
        last = first + int(outside_after[0]) - 1
        low, high = fractions[last], fractions[last + 1]
        for _ in range(20):  # bisect the crossing to a millimetre
            middle = (low + high) / 2.0
            if self._inside((start + middle * (target - start))[None, :], self.margin_m)[0]:
                low = middle
            else:
                high = middle
        return start + low * (target - start)

    def _inside(self, points: np.ndarray, inset_m: float) -> np.ndarray:
        """Per row of ``points`` (N, 3): inside the polygon and the z range, ``inset_m`` in."""
        if self.min_m is not None and self.max_m is not None:
            low_m, high_m = self._box_limits_m
            within = (points >= low_m + inset_m) & (points <= high_m - inset_m)
            return np.all(within, axis=1)
        low, high = self.z_range_m
        z = points[:, 2]
        edges = self._edges_m
        inside = (z >= low + inset_m) & (z <= high - inset_m) & _in_polygon(points, edges)
        if inset_m > 0.0:
            inside &= _distance_to_edges(points, edges) >= inset_m
        return inside

    @cached_property
    def _box_limits_m(self) -> tuple[np.ndarray, np.ndarray]:
        """A box's lower and upper corners as arrays."""
        return np.asarray(self.min_m, dtype=float), np.asarray(self.max_m, dtype=float)

    @cached_property
    def _edges_m(self) -> _Edges:
        """The polygon's edges, computed once."""
        return _Edges.of(self.corners_xy)

    def _inner_depth_m(self) -> float:
        """Half the height, or less where the polygon is thinner: the largest sensible margin."""
        low, high = self.z_range_m
        corners = self.corners_xy
        extent = corners.max(axis=0) - corners.min(axis=0)
        return float(min((high - low) / 2.0, extent.min() / 2.0))


def _signed_area(corners: np.ndarray) -> float:
    x, y = corners[:, 0], corners[:, 1]
    return float(0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


@dataclass(frozen=True)
class _Edges:
    """A polygon's edges: start corners (N, 2), edge vectors (N, 2), squared lengths (N,)."""

    start: np.ndarray
    vector: np.ndarray
    length2: np.ndarray

    @classmethod
    def of(cls, corners: np.ndarray) -> _Edges:
        vector = np.roll(corners, -1, axis=0) - corners
        return cls(corners, vector, (vector * vector).sum(axis=1))


def _in_polygon(points: np.ndarray, edges: _Edges) -> np.ndarray:
    """Even-odd rule per point (x, y of each row); points on an edge count as inside."""
    x, y = points[:, 0:1], points[:, 1:2]
    x0, y0 = edges.start[:, 0], edges.start[:, 1]
    dx, dy = edges.vector[:, 0], edges.vector[:, 1]
    straddles = (y0 > y) != (y0 + dy > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        crossing_x = x0 + (y - y0) * dx / dy
    crossings = (straddles & (x < crossing_x)).sum(axis=1)
    on_edge = _distance_to_edges(points, edges) <= 1e-9
    return (crossings % 2 == 1) | on_edge


def _distance_to_edges(points: np.ndarray, edges: _Edges) -> np.ndarray:
    """Per point, the distance in x, y to the nearest edge of the polygon."""
    offset = points[:, None, :2] - edges.start
    along = np.clip((offset * edges.vector).sum(axis=2) / edges.length2, 0.0, 1.0)
    gap = offset - along[:, :, None] * edges.vector
    return np.sqrt((gap * gap).sum(axis=2).min(axis=1))
