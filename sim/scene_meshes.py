"""Meshes of the scene's primitives, with texture coordinates that repeat the texture every
``TEXTURE_REPEAT_M`` (so a texture keeps its scale on every face)."""

from __future__ import annotations

import math

from sim.scene import Vec2, Vec3
from sim.textures import TEXTURE_REPEAT_M

_CYLINDER_SEGMENTS = 16

Mesh = tuple[list[Vec3], list[Vec3], list[Vec2], list[int]]
"""Vertices, normals, texture coordinates and triangle indices (counter-clockwise outside)."""


def box_mesh(size_m: Vec3) -> Mesh:
    """A box centred on the origin whose faces repeat the texture every TEXTURE_REPEAT_M."""
    vertices: list[Vec3] = []
    normals: list[Vec3] = []
    uvs: list[Vec2] = []
    indices: list[int] = []
    half = [s / 2 for s in size_m]
    for axis in range(3):
        u_axis, v_axis = (axis + 1) % 3, (axis + 2) % 3
        for sign in (1.0, -1.0):
            corners = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
            if sign < 0:
                corners.reverse()
            start = len(vertices)
            for cu, cv in corners:
                point = [0.0, 0.0, 0.0]
                point[axis] = sign * half[axis]
                point[u_axis] = cu * half[u_axis]
                point[v_axis] = cv * half[v_axis]
                normal = [0.0, 0.0, 0.0]
                normal[axis] = sign
                vertices.append((point[0], point[1], point[2]))
                normals.append((normal[0], normal[1], normal[2]))
                uvs.append(
                    (
                        (cu + 1) * half[u_axis] / TEXTURE_REPEAT_M,
                        (cv + 1) * half[v_axis] / TEXTURE_REPEAT_M,
                    )
                )
            indices += [start, start + 1, start + 2, start, start + 2, start + 3]
    return vertices, normals, uvs, indices


def cylinder_mesh(radius_m: float, height_m: float) -> Mesh:
    """A vertical cylinder centred on the origin, texture repeating every TEXTURE_REPEAT_M."""
    vertices: list[Vec3] = []
    normals: list[Vec3] = []
    uvs: list[Vec2] = []
    indices: list[int] = []
    n, half = _CYLINDER_SEGMENTS, height_m / 2
    angles = [2 * math.pi * k / n for k in range(n + 1)]
    for angle in angles:
        c, s = math.cos(angle), math.sin(angle)
        u = radius_m * angle / TEXTURE_REPEAT_M
        for z in (-half, half):
            vertices.append((radius_m * c, radius_m * s, z))
            normals.append((c, s, 0.0))
            uvs.append((u, (z + half) / TEXTURE_REPEAT_M))
    for k in range(n):
        b0, t0, b1, t1 = 2 * k, 2 * k + 1, 2 * k + 2, 2 * k + 3
        indices += [b0, b1, t1, b0, t1, t0]
    for z, sign in ((half, 1.0), (-half, -1.0)):
        centre = len(vertices)
        vertices.append((0.0, 0.0, z))
        normals.append((0.0, 0.0, sign))
        uvs.append((0.5, 0.5))
        for angle in angles:
            c, s = math.cos(angle), math.sin(angle)
            vertices.append((radius_m * c, radius_m * s, z))
            normals.append((0.0, 0.0, sign))
            uvs.append(
                (0.5 + radius_m * c / TEXTURE_REPEAT_M, 0.5 + radius_m * s / TEXTURE_REPEAT_M)
            )
        for k in range(n):
            a, b = centre + 1 + k, centre + 2 + k
            indices += [centre, a, b] if sign > 0 else [centre, b, a]
    return vertices, normals, uvs, indices
