"""Building a scene in a PyBullet client: a static body per part, textures loaded once."""

from __future__ import annotations

import math

import pybullet as p

from sim.scene import Asset, Box, Scene, Solid, Vec3
from sim.scene_meshes import box_mesh, cylinder_mesh
from sim.scene_paths import resolve_file
from sim.textures import PROCEDURAL_PREFIX, procedural_texture_file


def build_scene(client: int, scene: Scene, floor_id: int, rigid_bodies: bool = True) -> list[int]:
    """Add the scene to a PyBullet client and give its floor the scene's look.

    Each part of a wall, the ceiling or a piece of furniture is one static body, and so
    is each asset. With ``rigid_bodies`` the parts are plain rigid bodies (maximal
    coordinates), which PyBullet steps far faster than static multibodies (41 -> 12 us a
    step in ``train_0``) but whose collision shapes it cannot report
    (``getCollisionShapeData``); without it they are multibodies (for the voxeliser).

    Returns:
        The body ids of everything built, all of which collide: the parts of walls,
        boxes, tables, shelves, pillars, poles in file order, then the ceiling, then the
        assets (the floor is not included).

    Raises:
        FileNotFoundError: an asset or texture file is missing.
    """
    textures = _TextureCache(client)
    floor = scene.floor
    color = floor.color_rgba if floor.visible else (0.0, 0.0, 0.0, 0.0)
    p.changeVisualShape(floor_id, -1, rgbaColor=color, physicsClientId=client)
    if floor.texture is not None and floor.visible:
        texture_id = textures.id(floor.texture)
        p.changeVisualShape(floor_id, -1, textureUniqueId=texture_id, physicsClientId=client)
    groups = [element.primitives() for _, element in scene.elements()]
    slab = scene.ceiling_slab()
    if slab is not None:
        groups.append((slab,))
    body_ids = [
        _create_body(client, part, textures, rigid_bodies) for parts in groups for part in parts
    ]
    body_ids += [_load_asset(client, asset, textures) for asset in scene.assets]
    return body_ids


class _TextureCache:
    """PyBullet texture ids by texture spec, loaded once per client."""

    def __init__(self, client: int) -> None:
        self._client = client
        self._ids: dict[str, int] = {}

    def id(self, spec: str) -> int:
        if spec not in self._ids:
            if spec.startswith(PROCEDURAL_PREFIX):
                path = procedural_texture_file(spec)
            else:
                path = resolve_file(spec)
                if not path.is_file():
                    raise FileNotFoundError(f"texture file not found: {path}")
            self._ids[spec] = p.loadTexture(str(path), physicsClientId=self._client)
        return self._ids[spec]


def _pose(part: Solid) -> tuple[Vec3, tuple[float, float, float, float]]:
    yaw_deg = part.yaw_deg if isinstance(part, Box) else 0.0
    return part.center_m, p.getQuaternionFromEuler((0.0, 0.0, math.radians(yaw_deg)))


def _shapes(client: int, part: Solid) -> tuple[int, int]:
    """Collision and visual shape of a primitive (a UV-mapped mesh when textured)."""
    if isinstance(part, Box):
        half = [s / 2 for s in part.size_m]
        collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
        mesh = box_mesh(part.size_m) if part.texture else None
        primitive = {"shapeType": p.GEOM_BOX, "halfExtents": half}
    else:
        collision = p.createCollisionShape(
            p.GEOM_CYLINDER, radius=part.radius_m, height=part.height_m, physicsClientId=client
        )
        mesh = cylinder_mesh(part.radius_m, part.height_m) if part.texture else None
        primitive = {"shapeType": p.GEOM_CYLINDER, "radius": part.radius_m, "length": part.height_m}
    if mesh is None:
        visual = p.createVisualShape(rgbaColor=part.color_rgba, physicsClientId=client, **primitive)
    else:
        vertices, normals, uvs, indices = mesh
        visual = p.createVisualShape(
            p.GEOM_MESH,
            vertices=vertices,
            normals=normals,
            uvs=uvs,
            indices=indices,
            rgbaColor=part.color_rgba,
            physicsClientId=client,
        )
    return collision, visual


def _create_body(client: int, part: Solid, textures: _TextureCache, rigid: bool) -> int:
    """One static body (a plain rigid body with ``rigid``, else a multibody)."""
    collision, visual = _shapes(client, part)
    position, orientation = _pose(part)
    body_id = p.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=collision,
        baseVisualShapeIndex=visual,
        basePosition=position,
        baseOrientation=orientation,
        useMaximalCoordinates=rigid,
        physicsClientId=client,
    )
    if part.texture is not None:
        p.changeVisualShape(
            body_id, -1, textureUniqueId=textures.id(part.texture), physicsClientId=client
        )
    return int(body_id)


def _load_asset(client: int, asset: Asset, textures: _TextureCache) -> int:
    path = resolve_file(asset.path)
    if not path.is_file():
        raise FileNotFoundError(f"asset file not found: {path}")
    orientation = p.getQuaternionFromEuler((0.0, 0.0, math.radians(asset.yaw_deg)))
    if path.suffix.lower() == ".urdf":
        try:
            body_id = p.loadURDF(
                str(path),
                asset.position_m,
                orientation,
                useFixedBase=True,
                globalScaling=asset.scale,
                physicsClientId=client,
            )
        except p.error as error:
            raise ValueError(f"asset {path}: PyBullet cannot load it ({error})") from None
    else:
        scale = [asset.scale] * 3
        collision = p.createCollisionShape(
            p.GEOM_MESH,
            fileName=str(path),
            meshScale=scale,
            flags=p.GEOM_FORCE_CONCAVE_TRIMESH,
            physicsClientId=client,
        )
        visual = p.createVisualShape(
            p.GEOM_MESH, fileName=str(path), meshScale=scale, physicsClientId=client
        )
        body_id = p.createMultiBody(
            0.0, collision, visual, asset.position_m, orientation, physicsClientId=client
        )
    for link in range(-1, p.getNumJoints(body_id, physicsClientId=client)):
        if asset.color_rgba is not None:
            p.changeVisualShape(body_id, link, rgbaColor=asset.color_rgba, physicsClientId=client)
        if asset.texture is not None:
            texture_id = textures.id(asset.texture)
            p.changeVisualShape(body_id, link, textureUniqueId=texture_id, physicsClientId=client)
    return int(body_id)
