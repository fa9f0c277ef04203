"""The expert's maps of a scene, built from the physics world and cached on disk.

The scene is loaded into a bare PyBullet client and voxelised from its collision
geometry (so assets and user meshes count); the grid is cached under
``$CF_NAV_CACHE/maps`` (default ``~/.cache/cf-nav/maps``) keyed by the scene's content
(:func:`sim.scene_content.scene_sha256`: its settings and every file it depends on).
The maps derived from it (the inflated planning grid, the obstacle distance) are kept in
memory per scene and clearance, so the flights of one process share them.
"""

from __future__ import annotations

import functools
import hashlib
from functools import partial
from pathlib import Path

import numpy as np
import pybullet as p
from scipy import ndimage

from flight.atomic_write import atomic_write
from flight.cache import cache_root
from flight.sim_profile import SimProfile
from planning.expert import ExpertMaps
from planning.fields import GoalFieldCache, ScalarField, coarse_geodesic_distance, signed_distance
from planning.occupancy import OccupancyGrid
from sim.scene import Scene
from sim.scene_build import build_scene
from sim.scene_content import scene_sha256
from sim.vehicle_params import load_vehicle
from sim.voxelise import occupancy_from_world

MAP_RESOLUTION_M = 0.05
MAP_FORMAT = 2  # bump when the voxelisation changes, to invalidate caches
OPEN_CHECK_LOW_M = 0.4  # free space from this height up must be enclosed (episodes start above)
SCENE_MAPS_KEPT = 32  # scenes whose derived maps one process keeps (16-21 MB each here)


def maps_dir() -> Path:
    """The maps' cache folder (read from the environment at each call, as the root)."""
    return cache_root() / "maps"


def obstacle_grid(scene: Scene, resolution_m: float = MAP_RESOLUTION_M) -> OccupancyGrid:
    """The scene's obstacles (floor, walls, ceiling, furniture) as voxels, from the cache."""
    key = hashlib.sha256(f"{MAP_FORMAT}:{resolution_m}:{scene_sha256(scene)}".encode()).hexdigest()
    key = key[:20]
    path = maps_dir() / f"{scene.name}-{key}.npz"
    if path.exists():
        with np.load(path) as data:
            return OccupancyGrid(data["origin_m"], float(data["resolution_m"]), data["occupied"])
    grid = _voxelise(scene, resolution_m)
    with atomic_write(path) as partial:
        np.savez_compressed(
            partial, origin_m=grid.origin_m, resolution_m=grid.resolution_m, occupied=grid.occupied
        )
    return grid


def expert_maps(
    scene: Scene, vehicle_radius_m: float, margin_m: float, field_coarsening: int = 1
) -> tuple[ExpertMaps, OccupancyGrid]:
    """The expert's maps of ``scene`` and the raw obstacle grid they come from.

    The planning grid (A* and Fast Marching) is inflated by the vehicle's radius plus
    ``margin_m``, so the paths the expert follows keep that clearance; its goal fields are
    marched on a grid ``field_coarsening`` times coarser. Each call gets its own cache of
    goal fields; the grids and the obstacle distance are shared (immutable).
    """
    raw, planning, obstacle_distance = _scene_maps(scene, vehicle_radius_m + margin_m)
    maps = ExpertMaps(
        planning_grid=planning,
        obstacle_distance=obstacle_distance,
        goal_fields=GoalFieldCache(
            planning, compute=partial(coarse_geodesic_distance, factor=field_coarsening)
        ),
        vehicle_radius_m=vehicle_radius_m,
    )
    return maps, raw


@functools.lru_cache(maxsize=SCENE_MAPS_KEPT)
def _scene_maps(
    scene: Scene, inflation_m: float
) -> tuple[OccupancyGrid, OccupancyGrid, ScalarField]:
    """The raw grid, the grid inflated by ``inflation_m`` and the raw obstacle distance.

    Raises:
        ValueError: free space at flying heights reaches the map's side (open to the void).
    """
    raw = obstacle_grid(scene)
    planning = raw.inflated(inflation_m)
    check_enclosed(scene, planning)
    return raw, planning, signed_distance(raw)


def check_enclosed(scene: Scene, planning: OccupancyGrid) -> None:
    """Refuse a scene whose flyable space is open to the void: a free region of the
    planning grid, between ``OPEN_CHECK_LOW_M`` and its top, that reaches the side of the
    map (a missing wall, rooms or bounds drawn past the walls).

    Raises:
        ValueError: naming the scene and a free point on the map's side.
    """
    low, high = (np.asarray(corner) for corner in scene.interior_bounds())
    centres = [
        planning.origin_m[axis] + np.arange(size) * planning.resolution_m
        for axis, size in enumerate(planning.shape)
    ]
    layers = (centres[2] >= OPEN_CHECK_LOW_M) & (centres[2] <= high[2] - planning.resolution_m)
    free = ~planning.occupied & layers[None, None, :]
    labels, _ = ndimage.label(free)
    border = np.zeros(free.shape, dtype=bool)
    border[[0, -1], :, :] = border[:, [0, -1], :] = True
    open_labels = np.unique(labels[border & free])
    within = [(c >= lo) & (c <= hi) for c, lo, hi in zip(centres, low, high, strict=True)][:2]
    interior = within[0][:, None, None] & within[1][None, :, None]
    reached = free & interior & np.isin(labels, open_labels)
    if not reached.any():
        return  # only the margin round the outside of the walls touches the side
    exits = np.argwhere(border & np.isin(labels, np.unique(labels[reached])))
    index = exits[np.argmin(np.abs(centres[2][exits[:, 2]] - 1.0))]  # one about 1 m up
    x, y, z = (round(float(c[i]), 2) for c, i in zip(centres, index, strict=True))
    raise ValueError(
        f"scene {scene.name!r}: its free space reaches the side of its map at ({x}, {y}, {z}) m, "
        "open to the void: a wall is missing, or its rooms or bounds_m stop short of the "
        "walls (bounds_m to their outer faces takes them in)"
    )


def profile_maps(profile: SimProfile, scene: Scene) -> tuple[ExpertMaps, OccupancyGrid]:
    """:func:`expert_maps` for the vehicle and the expert's clearance of ``profile``."""
    radius_m = load_vehicle(profile.vehicle).body_radius_m
    expert = profile.expert
    return expert_maps(scene, radius_m, expert.min_clearance_m, expert.field_coarsening)


def _voxelise(scene: Scene, resolution_m: float) -> OccupancyGrid:
    client = p.connect(p.DIRECT)
    try:
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
        floor_id = p.createMultiBody(0.0, plane, physicsClientId=client)
        build_scene(client, scene, floor_id, rigid_bodies=False)
        low, high = scene.interior_bounds()
        margin = 2 * resolution_m
        return occupancy_from_world(
            client,
            np.asarray(low) - margin,
            np.asarray(high) + margin,
            resolution_m,
        )
    finally:
        p.disconnect(client)
