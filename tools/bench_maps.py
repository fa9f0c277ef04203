"""Benchmark: voxelising a PyBullet room, and the distance fields and A* on its grid.

The world is a seeded 10 m x 8 m room with 2.7 m walls and a ceiling slab, 40 boxes
(some turned about z), 6 thin poles and 4 tables (slab on four legs, multi-link bodies),
mapped at 5 cm (200 x 160 x 54 voxels, about 1.7 M). Times are medians of a few runs
(``time.perf_counter``); every run of a step starts from scratch (no caches).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np
import pybullet as p

from planning.astar import astar
from planning.fields import geodesic_distance, signed_distance
from planning.occupancy import OccupancyGrid
from sim.voxelise import occupancy_from_world

SEED = 0
RUNS = 3
RESOLUTION_M = 0.05
ROOM_SIZE_M = (10.0, 8.0, 2.7)
WALL_THICKNESS_M = 0.1
VEHICLE_RADIUS_M = 0.1
START_M = (0.5, 0.5, 1.0)
GOAL_M = (9.5, 7.5, 1.5)


def _box(client: int, center_m: object, size_m: object, yaw_rad: float = 0.0) -> None:
    """A static box of full size ``size_m`` centred at ``center_m``, turned ``yaw_rad``."""
    half = (np.asarray(size_m, dtype=float) / 2).tolist()
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    position = np.asarray(center_m, dtype=float).tolist()
    orientation = p.getQuaternionFromEuler((0.0, 0.0, yaw_rad))
    p.createMultiBody(
        0.0, shape, basePosition=position, baseOrientation=orientation, physicsClientId=client
    )


def _table(client: int, center_xy_m: tuple[float, float]) -> None:
    """A 1.2 m x 0.8 m table, 0.75 m high: a base slab and four legs as fixed links."""
    top = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.6, 0.4, 0.02], physicsClientId=client)
    leg = p.createCollisionShape(
        p.GEOM_BOX, halfExtents=[0.025, 0.025, 0.365], physicsClientId=client
    )
    corners = [(sx * 0.55, sy * 0.35, -0.385) for sx in (-1, 1) for sy in (-1, 1)]
    p.createMultiBody(
        0.0,
        top,
        basePosition=[center_xy_m[0], center_xy_m[1], 0.75],
        linkMasses=[0.0] * 4,
        linkCollisionShapeIndices=[leg] * 4,
        linkVisualShapeIndices=[-1] * 4,
        linkPositions=corners,
        linkOrientations=[(0.0, 0.0, 0.0, 1.0)] * 4,
        linkInertialFramePositions=[(0.0, 0.0, 0.0)] * 4,
        linkInertialFrameOrientations=[(0.0, 0.0, 0.0, 1.0)] * 4,
        linkParentIndices=[0] * 4,
        linkJointTypes=[p.JOINT_FIXED] * 4,
        linkJointAxis=[(0.0, 0.0, 1.0)] * 4,
        physicsClientId=client,
    )


def build_room(client: int) -> None:
    """Add the benchmark room (floor plane, walls, ceiling, furniture) to a client."""
    rng = np.random.default_rng(SEED)
    length, width, height = ROOM_SIZE_M
    t = WALL_THICKNESS_M
    p.createMultiBody(
        0.0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client), physicsClientId=client
    )
    for center, size in (
        ((length / 2, -t / 2, height / 2), (length + 2 * t, t, height)),
        ((length / 2, width + t / 2, height / 2), (length + 2 * t, t, height)),
        ((-t / 2, width / 2, height / 2), (t, width, height)),
        ((length + t / 2, width / 2, height / 2), (t, width, height)),
        ((length / 2, width / 2, height + t / 2), (length + 2 * t, width + 2 * t, t)),
    ):
        _box(client, center, size)
    for _ in range(40):
        box_size = rng.uniform([0.2, 0.2, 0.3], [1.2, 1.2, 2.0])
        box_xy = rng.uniform([1.0, 1.0], [length - 1.0, width - 1.0])
        yaw = float(rng.uniform(-np.pi, np.pi)) if rng.random() < 0.3 else 0.0
        _box(client, (*box_xy, box_size[2] / 2), box_size, yaw)
    for _ in range(6):
        pole = p.createCollisionShape(
            p.GEOM_CYLINDER, radius=0.015, height=height, physicsClientId=client
        )
        x, y = rng.uniform([0.5, 0.5], [length - 0.5, width - 0.5])
        p.createMultiBody(0.0, pole, basePosition=[x, y, height / 2], physicsClientId=client)
    for _ in range(4):
        x, y = rng.uniform([1.0, 1.0], [length - 1.0, width - 1.0])
        _table(client, (float(x), float(y)))


def _median_s(function: Callable[[], object]) -> float:
    times_s = []
    for _ in range(RUNS):
        start_s = time.perf_counter()
        function()
        times_s.append(time.perf_counter() - start_s)
    return statistics.median(times_s)


def run() -> dict[str, float]:
    """Time the mapping layer on the benchmark room.

    Returns:
        ``voxelize_s`` (:func:`sim.voxelise.occupancy_from_world`), ``inflate_s``
        (inflation by 0.1 m), ``signed_distance_s``, ``fmm_field_s``
        (:func:`planning.fields.geodesic_distance` on the inflated grid),
        ``astar_octile_s`` and ``astar_field_s`` (corner to corner, without and with the
        geodesic field as heuristic), ``cells`` and ``occupied_fraction``.
    """
    client = p.connect(p.DIRECT)
    try:
        build_room(client)
        bounds_max_m = ROOM_SIZE_M
        grids: list[OccupancyGrid] = []
        voxelize_s = _median_s(
            lambda: grids.append(
                occupancy_from_world(client, (0.0, 0.0, 0.0), bounds_max_m, RESOLUTION_M)
            )
        )
    finally:
        p.disconnect(client)
    grid = grids[-1]
    inflate_s = _median_s(lambda: grid.inflated(VEHICLE_RADIUS_M))
    inflated = grid.inflated(VEHICLE_RADIUS_M)
    field = geodesic_distance(inflated, GOAL_M)
    return {
        "voxelize_s": voxelize_s,
        "inflate_s": inflate_s,
        "signed_distance_s": _median_s(lambda: signed_distance(grid)),
        "fmm_field_s": _median_s(lambda: geodesic_distance(inflated, GOAL_M)),
        "astar_octile_s": _median_s(lambda: astar(inflated, START_M, GOAL_M)),
        "astar_field_s": _median_s(lambda: astar(inflated, START_M, GOAL_M, heuristic=field)),
        "cells": float(grid.occupied.size),
        "occupied_fraction": float(grid.occupied.mean()),
    }
