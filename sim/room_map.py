"""Which room a point is in, and whether a path goes through a doorway: from the scene
file's ``rooms`` and walls, or, for a scene of models, found in its free space.

Found rooms are the regions that narrow passages part at flying heights. In the planning
grid (already shrunk by the vehicle's clearance) the columns free from ``BAND_M[0]`` to
``BAND_M[1]`` are eroded by ``DOOR_HALF_WIDTH_M``: a passage narrower than twice that (a
doorway up to about 1 m wide) closes, a room or a corridor keeps a core. Each core of at
least ``MIN_ROOM_M2`` is a room, and the rest of the floor plan is flooded from the cores
a cell at a time through free space (then through the rest), so every point belongs to
the room it opens onto. A
path goes through a doorway where it passes from one room to another through a column
that is free at flying heights (over a low partition is not through a doorway).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np
from scipy import ndimage

from planning.occupancy import OccupancyGrid
from sim.scene import Scene

BAND_M = (0.5, 1.5)
DOOR_HALF_WIDTH_M = 0.3
MIN_ROOM_M2 = 1.0


class RoomMap(Protocol):
    """Rooms as the episode sampler sees them."""

    names: tuple[str, ...]
    corridors: frozenset[str]

    def room_of(self, point_m: Sequence[float] | np.ndarray) -> str | None:
        """The room holding a point (x, y[, z]); None outside every room."""
        ...

    def through_doorway(self, path: np.ndarray) -> bool:
        """Whether the path (K, 3) goes from one room to another through a doorway."""
        ...

    def has_doorways(self) -> bool:
        """Whether two rooms have a doorway between them."""
        ...


class SceneRooms:
    """The scene file's ``rooms`` and its walls' doorways."""

    def __init__(self, scene: Scene) -> None:
        self._scene = scene
        self.names = tuple(room.name for room in scene.rooms)
        self.corridors = frozenset(room.name for room in scene.rooms if room.kind == "corridor")

    def room_of(self, point_m: Sequence[float] | np.ndarray) -> str | None:
        """The first of the scene's rooms whose region holds the point."""
        return self._scene.room_of(point_m)

    def through_doorway(self, path: np.ndarray) -> bool:
        """Whether the path crosses a wall's plane inside one of its doorways."""
        for door in self._scene.doorways():
            normal = np.asarray(door.normal_xy)
            along = np.array([-normal[1], normal[0]])
            offset = path[:, :2] - np.asarray(door.center_xy_m)
            side = offset @ normal
            crossing = np.flatnonzero(np.sign(side[:-1]) * np.sign(side[1:]) < 0)
            if crossing.size and (np.abs(offset[crossing] @ along) <= door.width_m / 2).any():
                return True
        return False

    def has_doorways(self) -> bool:
        """Whether the walls have doorways and there are two rooms."""
        return bool(self._scene.doorways()) and len(self.names) >= 2


class FoundRooms:
    """Rooms found in a scene's free space (see the module's docstring)."""

    def __init__(self, planning: OccupancyGrid, floor_m: float = 0.0) -> None:
        resolution = planning.resolution_m
        heights = planning.origin_m[2] + np.arange(planning.shape[2]) * resolution
        band = (heights >= floor_m + BAND_M[0]) & (heights <= floor_m + BAND_M[1])
        self._open = np.logical_not(planning.occupied[:, :, band].any(axis=2))
        radius = round(DOOR_HALF_WIDTH_M / resolution)
        offsets = np.arange(-radius, radius + 1)
        disk = offsets[:, None] ** 2 + offsets[None, :] ** 2 <= radius**2
        cores, count = ndimage.label(ndimage.binary_erosion(self._open, disk))
        sizes = ndimage.sum_labels(np.ones_like(cores), cores, range(1, count + 1))
        big = np.flatnonzero(sizes * resolution**2 >= MIN_ROOM_M2) + 1
        labels = np.where(np.isin(cores, big), cores, 0)
        self._labels = _flooded(_flooded(labels, self._open), np.ones_like(self._open))
        self._origin_xy = planning.origin_m[:2]
        self._resolution = resolution
        self.names = tuple(f"room {label}" for label in big)
        self.corridors: frozenset[str] = frozenset()

    def room_of(self, point_m: Sequence[float] | np.ndarray) -> str | None:
        """The room whose part of the floor plan holds the point."""
        label = self._labels_at(np.asarray(point_m, dtype=float)[None, :2])[0]
        return None if label <= 0 else f"room {label}"

    def through_doorway(self, path: np.ndarray) -> bool:
        """Whether the path passes between two rooms where the column is free."""
        cells = self._cells(path[:, :2])
        labels = self._labels_at(path[:, :2])
        change = np.flatnonzero((labels[:-1] != labels[1:]) & (labels[:-1] > 0) & (labels[1:] > 0))
        crossings = cells[change + 1]
        return bool(self._open[crossings[:, 0], crossings[:, 1]].any())

    def has_doorways(self) -> bool:
        """Whether two rooms were found (a passage joins them, or they would be one)."""
        return len(self.names) >= 2

    def _cells(self, xy: np.ndarray) -> np.ndarray:
        cells = np.floor((xy - self._origin_xy) / self._resolution + 0.5).astype(int)
        return np.clip(cells, 0, np.array(self._labels.shape) - 1)

    def _labels_at(self, xy: np.ndarray) -> np.ndarray:
        cells = self._cells(xy)
        return self._labels[cells[:, 0], cells[:, 1]]


def _flooded(labels: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """``labels`` grown a cell at a time into the unlabelled ``allowed`` cells next to
    them (a geodesic flood: a cell takes the label that reaches it first)."""
    labels = labels.copy()
    while True:
        grown = ndimage.grey_dilation(labels, size=(3, 3))
        fresh = (labels == 0) & allowed & (grown > 0)
        if not fresh.any():
            return labels
        labels[fresh] = grown[fresh]


def room_map(scene: Scene, planning: OccupancyGrid) -> RoomMap:
    """The scene's rooms: from its file, or found in ``planning`` for a scene of models
    with no ``rooms``."""
    if scene.assets and not scene.rooms:
        return FoundRooms(planning, scene.interior_bounds()[0][2])
    return SceneRooms(scene)
