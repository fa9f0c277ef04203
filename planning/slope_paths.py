"""Distance to a goal along paths no steeper than a slope limit, and those paths.

The view cone keeps every waypoint within its vertical half-angle of the horizon, so a
route that climbs or dives more steeply (straight down into a slot, straight up over a
bench) cannot be flown one waypoint at a time, however short the steps. The isotropic
geodesic field (:func:`planning.fields.geodesic_distance`) still points down such a
route, and an expert that follows it stops at the foot of the wall with nothing feasible
in view. Here the distance is the length of the shortest path whose every step keeps
``|dz| <= tan(max_slope) * |dxy|``: where the goal is steeply below, it leads the way a
ramp would, back off and down, or round a switchback.

Computed by Dijkstra (``scipy.sparse.csgraph``) on the planning grid coarsened by
``COARSEN`` (a coarse voxel is blocked if any of its voxels is): steps to the 8 level
neighbours and the 8 knight's moves, and one voxel up or down with the horizontal
neighbours at least ``1 / tan(max_slope)`` voxels away. A diagonal step must also find
the voxels beside its midpoint free. Blocked or cut-off coarse voxels take the distance
of the nearest reachable one plus the straight distance to it, so the field stays finite
and smooth where the fine grid is free but its coarse voxel is not.
"""

from __future__ import annotations

import itertools
import weakref
from dataclasses import dataclass

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

from planning.fields import UNREACHABLE_M, ScalarField
from planning.occupancy import FloatArray, IntArray, OccupancyGrid, as_points

COARSEN = 2
"""Planning-grid voxels per coarse voxel edge (0.05 m -> 0.1 m in the simulated scenes)."""

_STEP_GRAPHS: weakref.WeakKeyDictionary[OccupancyGrid, dict[float, sparse.csr_matrix]] = (
    weakref.WeakKeyDictionary()
)
"""The step graph per grid and slope, shared by every goal's search (grids are immutable)."""


@dataclass(frozen=True, eq=False)
class SlopeLimitedPaths:
    """The slope-limited distance to one goal and the shortest paths to it.

    Attributes:
        field: the distance (m) at the coarse voxel centres.
        nearest_reachable: (3, nx, ny, nz) index of the nearest coarse voxel that a
            slope-limited path joins to the goal, per coarse voxel.
        predecessor: flat index, per reachable coarse voxel, of the next voxel on its
            way to the goal (-1 at the goal and where unreachable).
    """

    field: ScalarField
    nearest_reachable: IntArray
    predecessor: IntArray

    def path_from(self, position_m: object) -> FloatArray:
        """The voxel centres (N, 3) of the shortest path from the nearest reachable voxel."""
        field = self.field
        position = as_points(position_m, "position_m")[0]
        shape = field.shape
        voxel = np.round((position - field.origin_m) / field.resolution_m).astype(np.int64)
        voxel = tuple(np.clip(voxel, 0, np.array(shape) - 1))
        node = int(
            np.ravel_multi_index(tuple(self.nearest_reachable[(slice(None), *voxel)]), shape)
        )
        nodes = [node]
        while self.predecessor[node] >= 0:
            node = int(self.predecessor[node])
            nodes.append(node)
        return field.origin_m + field.resolution_m * np.column_stack(np.unravel_index(nodes, shape))


def slope_limited_paths(
    grid: OccupancyGrid, goal_m: object, max_slope_deg: float
) -> SlopeLimitedPaths:
    """Dijkstra from the goal over the coarsened free voxels of ``grid`` (see the module).

    Args:
        grid: occupancy, typically inflated by the vehicle's radius and clearance.
        goal_m: goal position (3,), world frame; snapped to the nearest free coarse voxel.
        max_slope_deg: steepest climb or descent of a step, in (0, 90).

    Raises:
        ValueError: the slope is outside (0, 90) or the grid has no free coarse voxel.
    """
    if not 0.0 < max_slope_deg < 90.0:
        raise ValueError(f"max_slope_deg must lie in (0, 90), got {max_slope_deg}")
    free, origin_m, resolution_m = _coarse_free(grid)
    if not free.any():
        raise ValueError("the grid has no free voxel at the coarse resolution")
    shape = free.shape
    graph = _cached_step_graph(grid, free, resolution_m, max_slope_deg)
    goal = as_points(goal_m, "goal_m")[0]
    goal_index = _nearest_reachable_index(free, (goal - origin_m) / resolution_m)
    distance, predecessor = csgraph.dijkstra(
        graph,
        directed=False,
        indices=int(np.ravel_multi_index(tuple(goal_index), shape)),
        return_predecessors=True,
    )
    distance = distance.reshape(shape)
    reachable = np.isfinite(distance)
    _, nearest = ndimage.distance_transform_edt(~reachable, return_indices=True)
    gap_m = resolution_m * np.linalg.norm(np.indices(shape) - nearest, axis=0)
    values = np.minimum(distance[tuple(nearest)] + gap_m, UNREACHABLE_M)
    return SlopeLimitedPaths(
        ScalarField(origin_m, resolution_m, values),
        nearest.astype(np.int32),
        np.where(predecessor >= 0, predecessor, -1),
    )


def step_offsets(max_slope_tan: float) -> IntArray:
    """The coarse-voxel steps of the graph, (M, 3): level moves and allowed climbs."""
    steps = []
    for step in itertools.product(range(-2, 3), repeat=3):
        dx, dy, dz = step
        if step == (0, 0, 0) or abs(dz) > 1 or np.gcd.reduce(np.abs(step)) != 1:
            continue
        if abs(dz) <= max_slope_tan * np.hypot(dx, dy) + 1e-9:
            steps.append(step)
    return np.array(steps)


def _coarse_free(grid: OccupancyGrid) -> tuple[np.ndarray, FloatArray, float]:
    """Free coarse voxels (none of their voxels occupied), their origin and edge."""
    sizes = [size // COARSEN * COARSEN for size in grid.shape]
    occupied = grid.occupied[: sizes[0], : sizes[1], : sizes[2]]
    blocks = occupied.reshape(
        sizes[0] // COARSEN, COARSEN, sizes[1] // COARSEN, COARSEN, sizes[2] // COARSEN, COARSEN
    )
    origin_m = grid.origin_m + 0.5 * (COARSEN - 1) * grid.resolution_m
    free = np.asarray(~blocks.any(axis=(1, 3, 5)), dtype=bool)
    return free, origin_m, grid.resolution_m * COARSEN


def _cached_step_graph(
    grid: OccupancyGrid, free: np.ndarray, resolution_m: float, max_slope_deg: float
) -> sparse.csr_matrix:
    """:func:`_step_graph`, built once per grid and slope (it does not depend on the goal)."""
    graphs = _STEP_GRAPHS.setdefault(grid, {})
    if max_slope_deg not in graphs:
        graphs[max_slope_deg] = _step_graph(free, resolution_m, np.tan(np.radians(max_slope_deg)))
    return graphs[max_slope_deg]


def _step_graph(free: np.ndarray, resolution_m: float, max_slope_tan: float) -> sparse.csr_matrix:
    """Sparse graph of the allowed steps between free coarse voxels (weights in metres)."""
    shape = np.array(free.shape)
    cells = np.argwhere(free)
    sources, targets, weights = [], [], []
    for step in step_offsets(max_slope_tan):
        ends = cells + step
        ok = np.all((ends >= 0) & (ends < shape), axis=1)
        starts, ends = cells[ok], ends[ok]
        middle = starts + step / 2.0
        ok = free[tuple(ends.T)]
        for beside in (np.floor(middle), np.ceil(middle)):
            ok &= free[tuple(beside.astype(np.int64).T)]
        sources.append(np.ravel_multi_index(tuple(starts[ok].T), free.shape))
        targets.append(np.ravel_multi_index(tuple(ends[ok].T), free.shape))
        weights.append(np.full(int(ok.sum()), resolution_m * float(np.linalg.norm(step))))
    size = free.size
    return sparse.csr_matrix(
        (np.concatenate(weights), (np.concatenate(sources), np.concatenate(targets))),
        shape=(size, size),
    )


def _nearest_reachable_index(reachable: np.ndarray, continuous_index: FloatArray) -> IntArray:
    """The index of the ``reachable`` voxel nearest a (continuous) voxel index."""
    rounded = np.clip(np.round(continuous_index).astype(np.int64), 0, np.array(reachable.shape) - 1)
    if reachable[tuple(rounded)]:
        return rounded
    cells = np.argwhere(reachable)
    return cells[np.argmin(np.linalg.norm(cells - continuous_index, axis=1))]
