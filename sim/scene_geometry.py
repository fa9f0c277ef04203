"""What a scene made of models offers, read from their geometry in a bare PyBullet client:
the flyable box (floor to ceiling within the models' bounding box)."""

from __future__ import annotations

import numpy as np
import pybullet as p

from sim.scene import Scene, Vec3
from sim.scene_build import build_scene

PROBE_HEIGHT_M = 1.0  # vertical rays start here, about where the vehicle flies
PROBE_SPACING_M = 0.25  # between the rays, or wider to stay within MAX_RAYS
MAX_RAYS = 10_000  # PyBullet takes at most 16,384 rays a batch
COVERED_SHARE = 0.5  # a floor or a ceiling is under (over) at least this share of the rays
RAY_MARGIN_M = 1.0


def geometry_bounds_m(scene: Scene) -> tuple[Vec3, Vec3]:
    """The flyable box of ``scene``'s models: in xy their bounding box; from the top of
    their floor to the underside of their ceiling, each the median height that vertical
    rays from ``PROBE_HEIGHT_M`` hit (0, and the models' top, where fewer than half of
    the rays hit one: the ground plane is then the floor, and nothing closes the top)."""
    client = p.connect(p.DIRECT)
    try:
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
        floor_id = p.createMultiBody(0.0, plane, physicsClientId=client)
        bodies = build_scene(client, scene, floor_id, rigid_bodies=False)
        if not bodies:
            raise ValueError(f"scene {scene.name!r} builds nothing: it has no geometry to fly in")
        corners = np.array(
            [
                p.getAABB(body, link, physicsClientId=client)
                for body in bodies
                for link in range(-1, p.getNumJoints(body, physicsClientId=client))
            ]
        )
        low, high = corners[:, 0].min(axis=0), corners[:, 1].max(axis=0)
        area_m2 = float((high[0] - low[0]) * (high[1] - low[1]))
        spacing_m = max(PROBE_SPACING_M, float(np.sqrt(area_m2 / MAX_RAYS)))
        xs = np.arange(low[0] + spacing_m / 2, high[0], spacing_m)
        ys = np.arange(low[1] + spacing_m / 2, high[1], spacing_m)
        starts = np.array([(x, y, PROBE_HEIGHT_M) for x in xs for y in ys])
        floor_m = _median_hit(client, starts, low[2] - RAY_MARGIN_M, floor_id, default=0.0)
        top_m = _median_hit(client, starts, high[2] + RAY_MARGIN_M, floor_id, default=high[2])
    finally:
        p.disconnect(client)
    return (
        (round(float(low[0]), 3), round(float(low[1]), 3), round(max(floor_m, 0.0), 3)),
        (round(float(high[0]), 3), round(float(high[1]), 3), round(top_m, 3)),
    )


def _median_hit(
    client: int, starts: np.ndarray, to_z_m: float, floor_id: int, default: float
) -> float:
    """The median height where vertical rays from ``starts`` towards ``to_z_m`` hit, or
    ``default`` where fewer than ``COVERED_SHARE`` of them hit something (the ground plane
    counts as no hit: it is there in every scene)."""
    ends = starts.copy()
    ends[:, 2] = to_z_m
    hits = p.rayTestBatch(starts.tolist(), ends.tolist(), physicsClientId=client)
    heights = [hit[3][2] for hit in hits if hit[0] not in (-1, floor_id)]
    if len(heights) < COVERED_SHARE * len(starts):
        return default
    return float(np.median(heights))
