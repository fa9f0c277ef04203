"""A* shortest paths on the free voxels of an occupancy grid, and line-of-sight shortcuts.

The search runs on the 26-connected free voxels (face, edge and corner neighbours) with
Euclidean step costs in metres. A diagonal step may pass between two occupied voxels that
only share an edge or a corner with it: search an inflated grid (see
:meth:`planning.occupancy.OccupancyGrid.inflated`) so that such gaps are no real gaps.
"""

from __future__ import annotations

import heapq
import itertools
import math
import weakref

import numpy as np
from scipy import ndimage

from planning.fields import ScalarField
from planning.occupancy import FloatArray, OccupancyGrid, as_points

FIELD_HEURISTIC_WEIGHT = 1.1
"""Weight on a :class:`ScalarField` heuristic (bounds the path's excess length, see
:func:`astar`)."""


_BLOCKED_BYTES: weakref.WeakKeyDictionary[OccupancyGrid, bytes] = weakref.WeakKeyDictionary()
_FIELD_VOLUMES: weakref.WeakKeyDictionary[ScalarField, FloatArray] = weakref.WeakKeyDictionary()
"""Per grid and per goal field, what every search on them reads (both are immutable)."""


class NoPathError(ValueError):
    """No collision-free path joins the start and the goal on the grid."""


def astar(
    grid: OccupancyGrid,
    start_m: object,
    goal_m: object,
    heuristic: ScalarField | None = None,
) -> FloatArray:
    """The shortest 26-connected path of free voxel centres from start to goal.

    Args:
        grid: occupancy (typically inflated by the vehicle's radius).
        start_m: start position (3,), world frame; the path begins at its voxel's centre.
        goal_m: goal position (3,), world frame; the path ends at its voxel's centre.
        heuristic: optional estimate of the remaining distance (m), e.g. the goal's
            :func:`planning.fields.geodesic_distance`; read at voxel centres (directly when
            it has the grid's voxels, else sampled once at every centre) and weighted by
            ``FIELD_HEURISTIC_WEIGHT`` (weighted A*). The geodesic field is up to about 8 %
            shorter than any grid path (paths through voxel centres zig-zag), so unweighted
            it would leave a wide band of near-ties around the path to expand; weighted,
            A* expands little more than the path, which is then at most 10 % (typically
            under 1 %) longer than the shortest. Without a field, the heuristic is the exact
            26-connected distance in empty space (the 3-D octile distance: never less than
            the Euclidean distance, never more than the true cost), the path is a shortest
            one, and the search first checks (by labelling the components of the free
            voxels) that the goal can be reached at all.

    Returns:
        (K, 3) world positions of voxel centres, the start's first and the goal's last
        (K = 1 when both share a voxel).

    Raises:
        NoPathError: the start or the goal is outside the grid or in an occupied voxel, or
            no free path joins them.
    """
    start = as_points(start_m, "start_m")[0]
    goal = as_points(goal_m, "goal_m")[0]
    start_index = _free_index(grid, start, "start")
    goal_index = _free_index(grid, goal, "goal")
    if start_index == goal_index:
        return grid.index_to_world(np.array(start_index))
    if heuristic is None and not _connected(grid, start_index, goal_index):
        raise NoPathError(f"no free path from start {start.tolist()} to goal {goal.tolist()}")

    padded_shape = tuple(size + 2 for size in grid.shape)
    blocked = _BLOCKED_BYTES.get(grid)
    if blocked is None:
        blocked = _BLOCKED_BYTES[grid] = np.pad(grid.occupied, 1, constant_values=True).tobytes()
    estimate = _heuristic_volume(grid, goal_index, heuristic).ravel().data  # fast float reads
    start_node = int(np.ravel_multi_index(tuple(i + 1 for i in start_index), padded_shape))
    goal_node = int(np.ravel_multi_index(tuple(i + 1 for i in goal_index), padded_shape))
    neighbours = _neighbour_steps(padded_shape, grid.resolution_m)

    cost = {start_node: 0.0}
    parent = {start_node: start_node}
    heap: list[tuple[float, float, int]] = [(estimate[start_node], -0.0, start_node)]
    push, pop = heapq.heappush, heapq.heappop
    while heap:
        _, negative_cost, node = pop(heap)
        if node == goal_node:
            break
        node_cost = -negative_cost
        if node_cost > cost[node]:
            continue  # a stale entry: the node was reached more cheaply since
        for offset, step_m in neighbours:
            neighbour = node + offset
            if blocked[neighbour]:
                continue
            new_cost = node_cost + step_m
            if new_cost < cost.get(neighbour, math.inf):
                cost[neighbour] = new_cost
                parent[neighbour] = node
                push(heap, (new_cost + estimate[neighbour], -new_cost, neighbour))
    else:
        raise NoPathError(f"no free path from start {start.tolist()} to goal {goal.tolist()}")

    nodes = [goal_node]
    while nodes[-1] != start_node:
        nodes.append(parent[nodes[-1]])
    indices = np.column_stack(np.unravel_index(np.array(nodes[::-1]), padded_shape)) - 1
    return grid.index_to_world(indices)


def shortcut(grid: OccupancyGrid, path_m: object) -> FloatArray:
    """Drop the points of a path that straight free segments can skip (line of sight).

    Greedy: from each kept point, the next kept point is the last one of the run of
    following points that it sees. A segment counts as free when points sampled along it
    at most half a voxel apart all lie in free voxels (so a segment may clip the corner
    of an occupied voxel by less than half a voxel: use an inflated grid).

    Args:
        grid: occupancy the path was planned on.
        path_m: (K, 3) world positions, e.g. from :func:`astar`.

    Returns:
        (L, 3) positions, L <= K: a subsequence with the same first and last points.
    """
    path = _as_path(path_m)
    kept = [0]
    while kept[-1] < len(path) - 1:
        anchor = kept[-1]
        reach = anchor + 1
        while reach + 1 < len(path) and _segment_free(grid, path[anchor], path[reach + 1]):
            reach += 1
        kept.append(reach)
    return path[kept]


def path_length_m(path_m: object) -> float:
    """Length (m) of the polyline through (K, 3) world positions (0 for a single point)."""
    path = _as_path(path_m)
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def _as_path(path_m: object) -> FloatArray:
    path = np.asarray(path_m, dtype=float)
    if path.ndim != 2 or path.shape[1] != 3 or len(path) < 1:
        raise ValueError(f"a path must have shape (K, 3) with K >= 1, got {path.shape}")
    return path


def _free_index(grid: OccupancyGrid, point: FloatArray, name: str) -> tuple[int, int, int]:
    """The voxel index of ``point``, which must be a free voxel of the grid."""
    index = grid.world_to_index(point)
    if not grid.index_in_bounds(index)[0]:
        raise NoPathError(f"{name} {point.tolist()} lies outside the grid")
    i, j, k = (int(value) for value in index[0])
    if grid.occupied[i, j, k]:
        raise NoPathError(f"{name} {point.tolist()} lies in occupied voxel {[i, j, k]}")
    return (i, j, k)


def _connected(
    grid: OccupancyGrid, start_index: tuple[int, int, int], goal_index: tuple[int, int, int]
) -> bool:
    """Whether the two free voxels lie in one 26-connected component of free voxels."""
    labels, _ = ndimage.label(~grid.occupied, structure=np.ones((3, 3, 3), dtype=bool))
    return bool(labels[start_index] == labels[goal_index])


def _heuristic_volume(
    grid: OccupancyGrid, goal_index: tuple[int, int, int], heuristic: ScalarField | None
) -> FloatArray:
    """Remaining-distance estimates (m) at the voxel centres, padded by one voxel all round.

    A field with the grid's voxels is weighted and padded once and kept with the field.
    """
    if heuristic is None:
        a, b, c = (
            np.abs(np.arange(size) - goal).astype(float)
            for size, goal in zip(grid.shape, goal_index, strict=True)
        )
        a, b, c = a[:, None, None], b[None, :, None], c[None, None, :]
        large = np.maximum(np.maximum(a, b), c)
        small = np.minimum(np.minimum(a, b), c)
        middle = (a + b + c) - large - small
        # Octile: (large - middle) straight, (middle - small) face-diagonal, small corner steps.
        volume = (
            large + (math.sqrt(2.0) - 1.0) * middle + (math.sqrt(3.0) - math.sqrt(2.0)) * small
        ) * grid.resolution_m
    elif heuristic.matches(grid):
        cached = _FIELD_VOLUMES.get(heuristic)
        if cached is None:
            cached = _padded(FIELD_HEURISTIC_WEIGHT * heuristic.values)
            cached.setflags(write=False)
            _FIELD_VOLUMES[heuristic] = cached
        return cached
    else:
        all_indices = np.indices(grid.shape).reshape(3, -1).T
        centres_m = grid.index_to_world(all_indices)
        volume = FIELD_HEURISTIC_WEIGHT * heuristic.sample(centres_m).reshape(grid.shape)
    return _padded(volume)


def _padded(volume: FloatArray) -> FloatArray:
    """``volume`` padded by one voxel all round with its edge values (contiguous floats)."""
    return np.ascontiguousarray(np.pad(volume, 1, mode="edge"), dtype=float)


def _neighbour_steps(padded_shape: tuple[int, ...], resolution_m: float) -> list[tuple[int, float]]:
    """Flat-index offsets and step lengths (m) of the 26 neighbours in the padded grid."""
    _, size_y, size_z = padded_shape
    steps = []
    for di, dj, dk in itertools.product((-1, 0, 1), repeat=3):
        if (di, dj, dk) != (0, 0, 0):
            offset = (di * size_y + dj) * size_z + dk
            steps.append((offset, resolution_m * math.sqrt(di * di + dj * dj + dk * dk)))
    return steps


def _segment_free(grid: OccupancyGrid, a_m: FloatArray, b_m: FloatArray) -> bool:
    """Whether points at most half a voxel apart along segment a-b all lie in free voxels."""
    samples = max(1, math.ceil(float(np.linalg.norm(b_m - a_m)) / (0.5 * grid.resolution_m)))
    t = np.linspace(0.0, 1.0, samples + 1)[:, None]
    return not grid.is_occupied(a_m + t * (b_m - a_m)).any()
