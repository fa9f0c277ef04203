"""A voxel occupancy grid of the world: which cubes of space hold an obstacle.

Voxel ``(i, j, k)`` is the axis-aligned cube of edge ``resolution_m`` centred at
``origin_m + resolution_m * (i, j, k)`` in the world frame (Z up). Points outside the grid
count as occupied, so anything that plans on the grid stays inside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

IntArray = np.ndarray
FloatArray = np.ndarray
BoolArray = np.ndarray

_DISTANCE_TOLERANCE = 1e-9
"""Relative slack (in voxels) of distance comparisons, so a radius of k voxels includes k."""


def as_points(points: object, name: str = "points") -> FloatArray:
    """``points`` as a float (N, 3) array; a single point of shape (3,) becomes (1, 3).

    Raises:
        ValueError: not of shape (3,) or (N, 3), or not finite.
    """
    array = np.asarray(points, dtype=float)
    given_shape = array.shape
    if array.ndim == 1:
        array = array.reshape(1, -1)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3) or (3,), got {given_shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite")
    return array


def check_grid_geometry(origin_m: object, resolution_m: float) -> FloatArray:
    """Validate a grid's origin and voxel edge; returns the origin as a read-only (3,) array.

    Raises:
        ValueError: the origin is not a finite 3-vector, or the resolution is not positive.
    """
    origin = np.array(origin_m, dtype=float)
    if origin.shape != (3,) or not np.all(np.isfinite(origin)):
        raise ValueError(f"origin_m must be a finite 3-vector, got {origin_m!r}")
    if not (np.isfinite(resolution_m) and resolution_m > 0.0):
        raise ValueError(f"resolution_m must be positive and finite, got {resolution_m}")
    origin.setflags(write=False)
    return origin


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """Occupied voxels of an axis-aligned box of space (world frame, see module docstring).

    Compared by identity (the arrays make value equality ambiguous). The arrays are copied
    and made read-only on construction.

    Attributes:
        origin_m: world position of the centre of voxel (0, 0, 0), shape (3,).
        resolution_m: voxel edge length (m), positive.
        occupied: bool array of shape (nx, ny, nz), True where the voxel holds an obstacle.
    """

    origin_m: FloatArray
    resolution_m: float
    occupied: BoolArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "origin_m", check_grid_geometry(self.origin_m, self.resolution_m))
        object.__setattr__(self, "resolution_m", float(self.resolution_m))
        occupied = np.array(self.occupied, dtype=bool)
        if occupied.ndim != 3 or min(occupied.shape) < 1:
            raise ValueError(f"occupied must be a non-empty 3-D array, got shape {occupied.shape}")
        occupied.setflags(write=False)
        object.__setattr__(self, "occupied", occupied)

    @property
    def shape(self) -> tuple[int, int, int]:
        """Number of voxels along x, y and z."""
        nx, ny, nz = self.occupied.shape
        return (nx, ny, nz)

    @property
    def bounds_min_m(self) -> FloatArray:
        """World position of the grid's lower outer corner (faces of the first voxels)."""
        return self.origin_m - 0.5 * self.resolution_m

    @property
    def bounds_max_m(self) -> FloatArray:
        """World position of the grid's upper outer corner (faces of the last voxels)."""
        return self.origin_m + (np.array(self.shape) - 0.5) * self.resolution_m

    def world_to_index(self, points_m: object) -> IntArray:
        """Indices of the voxels containing world points (may lie outside the grid).

        Args:
            points_m: (N, 3) or (3,) world positions.

        Returns:
            (N, 3) int array: the nearest voxel centre's indices.
        """
        points = as_points(points_m, "points_m")
        return np.floor((points - self.origin_m) / self.resolution_m + 0.5).astype(np.int64)

    def index_to_world(self, indices: object) -> FloatArray:
        """World positions (N, 3) of voxel centres given as (N, 3) or (3,) integer indices."""
        array = np.asarray(indices)
        given_shape = array.shape
        if array.ndim == 1:
            array = array.reshape(1, -1)
        if array.ndim != 2 or array.shape[1] != 3:
            raise ValueError(f"indices must have shape (N, 3) or (3,), got {given_shape}")
        return self.origin_m + array.astype(float) * self.resolution_m

    def index_in_bounds(self, indices: IntArray) -> BoolArray:
        """Whether each row of (N, 3) voxel indices lies inside the grid."""
        return np.all((indices >= 0) & (indices < np.array(self.shape)), axis=1)

    def in_bounds(self, points_m: object) -> BoolArray:
        """Whether each (N, 3) or (3,) world point lies in a voxel of the grid; (N,) bool."""
        return self.index_in_bounds(self.world_to_index(points_m))

    def is_occupied(self, points_m: object) -> BoolArray:
        """Whether each world point lies in an occupied voxel; outside the grid counts as occupied.

        Args:
            points_m: (N, 3) or (3,) world positions.

        Returns:
            (N,) bool.
        """
        indices = self.world_to_index(points_m)
        inside = self.index_in_bounds(indices)
        result = np.ones(len(indices), dtype=bool)
        i, j, k = indices[inside].T
        result[inside] = self.occupied[i, j, k]
        return result

    def inflated(self, radius_m: float) -> OccupancyGrid:
        """The grid with every voxel within ``radius_m`` of an occupied voxel occupied too.

        Distances are between voxel centres (an exact Euclidean distance transform), so a
        single occupied voxel grows into the ball of voxels whose centres lie within
        ``radius_m`` of its centre. The grid's outside does not inflate (only occupied
        voxels do), although :meth:`is_occupied` treats it as occupied.

        Raises:
            ValueError: ``radius_m`` is negative or not finite.
        """
        if not (np.isfinite(radius_m) and radius_m >= 0.0):
            raise ValueError(f"radius_m must be non-negative and finite, got {radius_m}")
        if radius_m < self.resolution_m or not self.occupied.any() or self.occupied.all():
            return self
        distance_m = ndimage.distance_transform_edt(~self.occupied, sampling=self.resolution_m)
        within = distance_m <= radius_m + _DISTANCE_TOLERANCE * self.resolution_m
        return OccupancyGrid(self.origin_m, self.resolution_m, within)

    def cropped(self, low_m: object, high_m: object) -> OccupancyGrid:
        """The part of the grid from the voxel holding ``low_m`` to the one holding
        ``high_m`` (clipped to the grid; at least one voxel per axis)."""
        low, high = (self.world_to_index(corner)[0] for corner in (low_m, high_m))
        sizes = np.array(self.shape)
        first = np.clip(low, 0, sizes - 1)
        last = np.clip(high, first, sizes - 1)
        window = tuple(slice(a, b + 1) for a, b in zip(first, last, strict=True))
        origin = self.origin_m + first * self.resolution_m
        return OccupancyGrid(origin, self.resolution_m, self.occupied[window])

    def free_points(self) -> FloatArray:
        """World positions (M, 3) of the centres of all free voxels."""
        return self.index_to_world(np.argwhere(~self.occupied))
