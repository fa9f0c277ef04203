"""Distance fields on an occupancy grid: clearance to obstacles and geodesic distance to a goal.

A :class:`ScalarField` holds one value per voxel centre of a grid (same layout as
:class:`planning.occupancy.OccupancyGrid`) and is sampled between centres by trilinear
interpolation. The expert policy scores trajectories with two of them:

- :func:`signed_distance`: metres to the nearest obstacle (negative inside obstacles).
- :func:`geodesic_distance`: the collision-free path length to a goal through free space,
  by the Fast Marching Method (scikit-fmm), and :func:`optimal_heading_rad`, the heading
  of steepest descent of that field.
"""

from __future__ import annotations

import itertools
import math
import weakref
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Generic, TypeVar

import numpy as np
import skfmm
from scipy import ndimage

from planning.occupancy import (
    BoolArray,
    FloatArray,
    OccupancyGrid,
    as_points,
    check_grid_geometry,
)

UNREACHABLE_M = 1e3
"""Geodesic distance given to occupied voxels and to free voxels cut off from the goal (m).

Finite, so that trilinear sampling and gradients stay finite; any value this large means
"no way through" (it exceeds every path in an indoor scene)."""
FAR_M = 1e3
"""Signed distance everywhere in a grid without obstacles (negated in a grid without free
voxels) (m)."""
FMM_ORDER = 2
"""Order of the fast-marching upwind scheme (2: < 1.5 % error in free space, see
:func:`geodesic_distance`)."""
SOURCE_RADIUS_VOXELS = 1.5
"""Radius of the sphere around the goal whose surface starts the fast march (voxels)."""
DEFAULT_CACHE_CAPACITY = 8
"""Goal fields a :class:`GoalFieldCache` keeps by default."""
FieldT = TypeVar("FieldT")


@dataclass(frozen=True, eq=False)
class ScalarField:
    """A scalar per voxel centre of a grid, interpolated trilinearly in between.

    Compared by identity (the arrays make value equality ambiguous). Arrays are copied
    and made read-only on construction.

    Attributes:
        origin_m: world position of the centre of voxel (0, 0, 0), shape (3,).
        resolution_m: voxel edge length (m), positive.
        values: float array of shape (nx, ny, nz), the field at the voxel centres.
        valid: optional bool array of shape (nx, ny, nz): the voxels whose values are
            meaningful for differentiation (:meth:`gradient` never differences across an
            invalid voxel). None means all voxels are valid.
    """

    origin_m: FloatArray
    resolution_m: float
    values: FloatArray
    valid: BoolArray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "origin_m", check_grid_geometry(self.origin_m, self.resolution_m))
        object.__setattr__(self, "resolution_m", float(self.resolution_m))
        values = np.array(self.values, dtype=float)
        if values.ndim != 3 or min(values.shape) < 1:
            raise ValueError(f"values must be a non-empty 3-D array, got shape {values.shape}")
        if not np.all(np.isfinite(values)):
            raise ValueError("values must be finite")
        values.setflags(write=False)
        object.__setattr__(self, "values", values)
        if self.valid is not None:
            valid = np.array(self.valid, dtype=bool)
            if valid.shape != values.shape:
                raise ValueError(f"valid has shape {valid.shape}, values {values.shape}")
            valid.setflags(write=False)
            object.__setattr__(self, "valid", valid)

    @property
    def shape(self) -> tuple[int, int, int]:
        """Number of voxels along x, y and z."""
        nx, ny, nz = self.values.shape
        return (nx, ny, nz)

    def matches(self, grid: OccupancyGrid) -> bool:
        """Whether the field's voxels are exactly those of ``grid`` (same origin, edge, shape)."""
        return (
            self.shape == grid.shape
            and self.resolution_m == grid.resolution_m
            and bool(np.array_equal(self.origin_m, grid.origin_m))
        )

    def sample(self, points_m: object) -> FloatArray:
        """The field at world points by trilinear interpolation between voxel centres.

        Points outside the grid take the value at the nearest point of the box spanned by
        the voxel centres (clamped).

        Args:
            points_m: (N, 3) or (3,) world positions.

        Returns:
            (N,) values.
        """
        return self._interpolate(self.values, as_points(points_m, "points_m"))

    def gradient(self, points_m: object) -> FloatArray:
        """The field's gradient (units per metre, world frame) at world points.

        This is the trilinear interpolation (clamped like :meth:`sample`) of a gradient
        precomputed at the voxel centres by central differences, as ``np.gradient``, except
        that a difference is never taken across an invalid voxel (see ``valid``): there it
        is one-sided, and zero where both neighbours along an axis are invalid or outside.
        Invalid voxels themselves carry a zero gradient, so near obstacles the
        interpolated gradient points the way the valid voxels around the point agree on.

        Args:
            points_m: (N, 3) or (3,) world positions.

        Returns:
            (N, 3) gradients.
        """
        return self._interpolate(self._gradient_volume, as_points(points_m, "points_m"))

    def value_and_gradient_at(self, point_m: FloatArray) -> tuple[float, FloatArray]:
        """:meth:`sample` and :meth:`gradient` at one world point (3,), in one cheap call
        (for walks that sample one point at a time)."""
        sizes = self.shape
        window = []
        weights = []
        for axis in range(3):
            position = (float(point_m[axis]) - float(self.origin_m[axis])) / self.resolution_m
            position = min(max(position, 0.0), sizes[axis] - 1.0)
            lower = min(int(position), max(sizes[axis] - 2, 0))
            fraction = position - lower
            window.append(slice(lower, lower + 2))
            weights.append((1.0 - fraction, fraction) if sizes[axis] > 1 else (1.0,))
        block = self._value_and_gradient_volume[tuple(window)].tolist()
        total = [0.0, 0.0, 0.0, 0.0]
        for wx, plane in zip(weights[0], block, strict=True):
            for wy, row in zip(weights[1], plane, strict=True):
                for wz, entry in zip(weights[2], row, strict=True):
                    weight = wx * wy * wz
                    for index in range(4):
                        total[index] += weight * entry[index]
        return total[0], np.array(total[1:])

    @cached_property
    def _value_and_gradient_volume(self) -> FloatArray:
        """(nx, ny, nz, 4): the value and the gradient at every voxel centre."""
        return np.concatenate([self.values[..., None], self._gradient_volume], axis=-1)

    @cached_property
    def _gradient_volume(self) -> FloatArray:
        """(nx, ny, nz, 3) gradient at the voxel centres, computed on first use."""
        valid = np.ones(self.shape, dtype=bool) if self.valid is None else self.valid
        gradient = np.zeros((*self.shape, 3))
        for axis in range(3):
            gradient[..., axis] = _masked_derivative(self.values, valid, axis, self.resolution_m)
        gradient[~valid] = 0.0
        return gradient

    def _interpolate(self, volume: FloatArray, points: FloatArray) -> FloatArray:
        """Trilinear interpolation of a (nx, ny, nz, ...) volume at (N, 3) world points:
        the eight corners' values gathered from the flattened volume, summed corner by
        corner with weights multiplied x, y, z."""
        sizes = np.array(self.shape)
        continuous = np.clip((points - self.origin_m) / self.resolution_m, 0.0, sizes - 1)
        lower = np.minimum(np.floor(continuous).astype(np.int64), np.maximum(sizes - 2, 0))
        fraction = continuous - lower
        strides = np.array([sizes[1] * sizes[2], sizes[2], 1])
        steps = np.where(sizes > 1, strides, 0)  # the upper corner's offset along each axis
        base = lower @ strides
        flat = volume.reshape(-1, *volume.shape[3:])
        weights = [(1.0 - fraction[:, axis], fraction[:, axis]) for axis in range(3)]
        result = np.zeros((len(points), *volume.shape[3:]))
        for corner in range(8):
            bx, by, bz = (corner & 1, (corner >> 1) & 1, (corner >> 2) & 1)
            weight = weights[0][bx] * weights[1][by] * weights[2][bz]
            corner_values = np.take(
                flat, base + (bx * steps[0] + by * steps[1] + bz * steps[2]), axis=0
            )
            result += weight.reshape(-1, *([1] * (volume.ndim - 3))) * corner_values
        return result


def _masked_derivative(
    values: FloatArray, valid: BoolArray, axis: int, resolution_m: float
) -> FloatArray:
    """Derivative along ``axis``: central where both neighbours are valid, else one-sided."""
    forward = np.zeros_like(values)
    backward = np.zeros_like(values)
    forward_ok = np.zeros_like(valid)
    backward_ok = np.zeros_like(valid)
    head = [slice(None)] * 3
    tail = [slice(None)] * 3
    head[axis] = slice(None, -1)
    tail[axis] = slice(1, None)
    lo, hi = tuple(head), tuple(tail)
    step = values[hi] - values[lo]
    pair_ok = valid[hi] & valid[lo]
    forward[lo] = step
    forward_ok[lo] = pair_ok
    backward[hi] = step
    backward_ok[hi] = pair_ok
    both = forward_ok & backward_ok
    derivative = np.where(forward_ok, forward, 0.0) + np.where(backward_ok, backward, 0.0)
    derivative[both] *= 0.5
    return derivative / resolution_m


def signed_distance(grid: OccupancyGrid) -> ScalarField:
    """Signed distance (m) from each voxel centre to the surface of the occupied voxels.

    Convention (half a voxel): with ``d`` the exact Euclidean distance between the voxel's
    centre and the nearest centre of the other kind (occupied for a free voxel, free for an
    occupied one, ``scipy.ndimage.distance_transform_edt``), the value is ``d - res/2`` in
    free voxels and ``-(d - res/2)`` in occupied ones. For a planar axis-aligned obstacle
    face this is exactly the distance to the face (voxels on either side of it get +res/2
    and -res/2, so the interpolated field is zero on the face); near convex corners and
    edges of obstacles it overestimates the clearance by at most (sqrt(3) - 1)/2 voxels.
    The outside of the grid is not an obstacle here. A grid without occupied voxels gives
    ``FAR_M`` everywhere, one without free voxels ``-FAR_M``.
    """
    occupied = grid.occupied
    res = grid.resolution_m
    if not occupied.any():
        values = np.full(grid.shape, FAR_M)
    elif occupied.all():
        values = np.full(grid.shape, -FAR_M)
    else:
        outside_m = ndimage.distance_transform_edt(~occupied, sampling=res)
        inside_m = ndimage.distance_transform_edt(occupied, sampling=res)
        values = np.where(occupied, 0.5 * res - inside_m, outside_m - 0.5 * res)
    return ScalarField(grid.origin_m, res, values)


def geodesic_distance(grid: OccupancyGrid, goal_m: object) -> ScalarField:
    """Collision-free path length (m) from each voxel centre to the goal, by fast marching.

    The goal is snapped to the centre of its voxel (so a field depends only on the goal's
    voxel, see :class:`GoalFieldCache`). The front starts on the sphere of radius
    ``SOURCE_RADIUS_VOXELS`` voxels around it: ``phi`` is the signed Euclidean distance
    to that sphere, masked by the occupied voxels, and ``skfmm.distance`` (order
    ``FMM_ORDER``) propagates it through the free voxels (6-connected fronts, continuous
    paths, so it approximates the true Euclidean geodesic rather than a grid-path length).
    The field is that distance plus the sphere's radius, and the straight distance within
    the sphere (the goal voxel holds 0); in free space the error against the exact
    distance stays below about 1.5 % (order 2).

    Occupied voxels, and free voxels that no free path connects to the goal, hold
    ``UNREACHABLE_M`` and are marked invalid (so :meth:`ScalarField.gradient` ignores
    them). Pass the grid inflated by the vehicle's radius: the free voxels are then where
    the vehicle's centre may fly, and the distance is that of its shortest way.

    Args:
        grid: occupancy, typically inflated by the vehicle's radius.
        goal_m: goal position (3,), world frame.

    Raises:
        ValueError: the goal lies outside the grid or in an occupied voxel.
    """
    goal_index = _free_goal_index(grid, goal_m)
    return _fast_march(grid, grid.index_to_world(goal_index)[0])


def coarse_geodesic_distance(grid: OccupancyGrid, goal_m: object, factor: int = 2) -> ScalarField:
    """:func:`geodesic_distance` marched on a grid ``factor`` times coarser (``factor**3``
    fewer voxels: 0.75 -> 0.07 s a goal in ``train_0`` at factor 2).

    A coarse voxel is occupied only where all its fine voxels are (:func:`coarsened`), so
    every free fine voxel lies in a free coarse one and no passage closes; obstacles of
    an inflated planning grid are thicker than two coarse voxels, so none opens. The
    source is the centre of the goal's fine voxel (a field depends only on that voxel,
    as :func:`geodesic_distance`'s). One layer of the occupied coarse voxels around the
    reachable ones is given the distance through its nearest reachable neighbour and
    made valid, so that trilinear sampling anywhere in the fine free space reads
    distances and never ``UNREACHABLE_M``.

    Raises:
        ValueError: the goal lies outside the grid or in an occupied (fine) voxel;
            ``factor`` is below 1.
    """
    if factor < 1:
        raise ValueError(f"factor must be at least 1, got {factor}")
    goal_index = _free_goal_index(grid, goal_m)
    source_m = grid.index_to_world(goal_index)[0]
    if factor == 1:
        return _fast_march(grid, source_m)
    return _with_border_layer(_fast_march(coarsened(grid, factor), source_m))


_COARSENED: weakref.WeakKeyDictionary[OccupancyGrid, dict[int, OccupancyGrid]] = (
    weakref.WeakKeyDictionary()
)


def coarsened(grid: OccupancyGrid, factor: int) -> OccupancyGrid:
    """The grid with ``factor``-cubed blocks of voxels as one, occupied only where every
    voxel of its block is (blocks past the grid's far edges count the missing voxels as
    occupied). Kept per grid, which is immutable."""
    kept = _COARSENED.setdefault(grid, {})
    if factor not in kept:
        padded_shape = [-(-size // factor) * factor for size in grid.shape]
        padded = np.ones(padded_shape, dtype=bool)
        padded[tuple(slice(0, size) for size in grid.shape)] = grid.occupied
        nx, ny, nz = (size // factor for size in padded_shape)
        blocks = padded.reshape(nx, factor, ny, factor, nz, factor)
        origin = grid.origin_m + 0.5 * (factor - 1) * grid.resolution_m
        occupied = np.asarray(blocks.all(axis=(1, 3, 5)))
        kept[factor] = OccupancyGrid(origin, grid.resolution_m * factor, occupied)
    return kept[factor]


def _free_goal_index(grid: OccupancyGrid, goal_m: object) -> np.ndarray:
    """The index (3,) of the goal's voxel, which must be free and inside the grid."""
    goal = as_points(goal_m, "goal_m")
    if len(goal) != 1:
        raise ValueError(f"goal_m must be one point, got {len(goal)}")
    goal_index = grid.world_to_index(goal)[0]
    if not grid.index_in_bounds(goal_index[None])[0]:
        raise ValueError(f"goal {goal[0].tolist()} lies outside the grid")
    if grid.occupied[tuple(goal_index)]:
        raise ValueError(
            f"goal {goal[0].tolist()} lies in occupied voxel {goal_index.tolist()} "
            "(of the inflated grid: too close to an obstacle)"
        )
    return goal_index


def _fast_march(grid: OccupancyGrid, source_m: np.ndarray) -> ScalarField:
    """The geodesic distance to ``source_m`` (see :func:`geodesic_distance`)."""
    res = grid.resolution_m
    radius_m = SOURCE_RADIUS_VOXELS * res
    phi = np.full(grid.shape, 2.0 * radius_m)
    centre = np.clip(grid.world_to_index(source_m[None])[0], 0, np.array(grid.shape) - 1)
    reach = int(np.ceil(SOURCE_RADIUS_VOXELS)) + 1
    window = tuple(
        slice(max(index - reach, 0), min(index + reach + 1, size))
        for index, size in zip(centre, grid.shape, strict=True)
    )
    offsets_m = np.meshgrid(
        *(
            grid.origin_m[axis] + res * np.arange(s.start, s.stop) - source_m[axis]
            for axis, s in enumerate(window)
        ),
        indexing="ij",
    )
    phi[window] = np.sqrt(sum(offset**2 for offset in offsets_m)) - radius_m
    occupied = grid.occupied
    try:
        marched = skfmm.distance(np.ma.MaskedArray(phi, occupied), dx=res, order=FMM_ORDER)
        reachable = ~np.ma.getmaskarray(marched)
        distance_m = np.ma.getdata(marched) + radius_m
    except ValueError:
        # No free voxel borders the source sphere: the goal's neighbourhood is enclosed.
        reachable = (phi < 0.0) & ~occupied
        distance_m = phi + radius_m
    # Within the source sphere (its neighbours), the straight distance is exact.
    near_goal = (phi < 0.0) & reachable
    distance_m[near_goal] = phi[near_goal] + radius_m
    values = np.where(reachable, distance_m, UNREACHABLE_M)
    return ScalarField(grid.origin_m, res, values, valid=reachable)


def _with_border_layer(field: ScalarField) -> ScalarField:
    """The field with each invalid voxel next to valid ones (26-neighbours) given the
    smallest neighbour value plus the step to it, and made valid."""
    assert field.valid is not None
    values, valid = field.values, field.valid
    padded = np.pad(np.where(valid, values, np.inf), 1, constant_values=np.inf)
    nx, ny, nz = values.shape
    through = np.full(values.shape, np.inf)
    for di, dj, dk in itertools.product((-1, 0, 1), repeat=3):
        if (di, dj, dk) != (0, 0, 0):
            step_m = field.resolution_m * math.sqrt(di * di + dj * dj + dk * dk)
            shifted = padded[1 + di : 1 + di + nx, 1 + dj : 1 + dj + ny, 1 + dk : 1 + dk + nz]
            np.minimum(through, shifted + step_m, out=through)
    border = ~valid & np.isfinite(through)
    return ScalarField(
        field.origin_m,
        field.resolution_m,
        np.where(border, through, values),
        valid=valid | border,
    )


def optimal_heading_rad(field: ScalarField, points_m: object) -> FloatArray:
    """Horizontal heading of steepest descent of a (geodesic) field at world points.

    ``atan2(-dy, -dx)`` of :meth:`ScalarField.gradient`: the yaw (rad, world frame, from
    +x toward +y) that points the way the distance to the goal falls fastest. 0 where the
    horizontal gradient vanishes (at the goal, inside obstacles).

    Args:
        field: typically from :func:`geodesic_distance`.
        points_m: (N, 3) or (3,) world positions.

    Returns:
        (N,) headings in (-pi, pi].
    """
    gradient = field.gradient(points_m)
    dx, dy = gradient[:, 0], gradient[:, 1]
    return np.where(np.hypot(dx, dy) > 0.0, np.arctan2(-dy, -dx), 0.0)


class GoalFieldCache(Generic[FieldT]):
    """Fields of one grid by goal, computed once per goal voxel (least recently used).

    Args:
        grid: the (inflated) occupancy the fields are computed on.
        capacity: fields kept; the least recently used one is dropped beyond it.
        compute: the field of a goal, ``compute(grid, goal_m)``; by default the geodesic
            distance (:func:`geodesic_distance`).

    Raises:
        ValueError: ``capacity`` is below 1.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        capacity: int = DEFAULT_CACHE_CAPACITY,
        compute: Callable[[OccupancyGrid, object], FieldT] = geodesic_distance,  # type: ignore[assignment]
    ) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be at least 1, got {capacity}")
        self._grid = grid
        self._capacity = capacity
        self._compute = compute
        self._fields: OrderedDict[tuple[int, int, int], FieldT] = OrderedDict()

    @property
    def grid(self) -> OccupancyGrid:
        """The grid the fields are computed on."""
        return self._grid

    def __len__(self) -> int:
        return len(self._fields)

    def get(self, goal_m: object) -> FieldT:
        """The field to ``goal_m``, cached by the goal's voxel.

        Raises:
            ValueError: as ``compute`` (:func:`geodesic_distance` by default).
        """
        i, j, k = (int(index) for index in self._grid.world_to_index(goal_m)[0])
        key = (i, j, k)
        field = self._fields.get(key)
        if field is not None:
            self._fields.move_to_end(key)
            return field
        field = self._compute(self._grid, goal_m)
        self._fields[key] = field
        if len(self._fields) > self._capacity:
            self._fields.popitem(last=False)
        return field
