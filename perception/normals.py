"""Surface normals from a depth image: the targets of the encoder's pretraining task.

Camera frame as in OpenCV: x right, y down, z forward along the optical axis. Normals
are unit vectors pointing toward the camera; pixels without a surface (beyond the far
plane) are marked invalid.
"""

from __future__ import annotations

import numpy as np

from flight.camera_config import focal_px


def points_from_depth(depth_m: np.ndarray, horizontal_fov_deg: float) -> np.ndarray:
    """Back-project a depth image (H, W) to camera-frame points (H, W, 3)."""
    height, width = depth_m.shape
    focal = focal_px(width, horizontal_fov_deg)
    u = np.arange(width) + 0.5 - width / 2.0
    v = np.arange(height) + 0.5 - height / 2.0
    x = u[None, :] / focal * depth_m
    y = v[:, None] / focal * depth_m
    return np.stack([x, y, depth_m], axis=-1)


def normals_from_depth(
    depth_m: np.ndarray, horizontal_fov_deg: float, max_depth_m: float = np.inf
) -> tuple[np.ndarray, np.ndarray]:
    """Unit surface normals (H, W, 3) and their validity mask (H, W) from metric depth.

    The normal of a pixel is the cross product of the central differences of the
    back-projected points along the image's rows and columns. A pixel is invalid when
    it or a neighbour lies at or beyond ``max_depth_m`` (no surface), or where the
    surface is seen edge-on (a depth discontinuity).
    """
    points = points_from_depth(depth_m, horizontal_fov_deg)
    along_u = np.gradient(points, axis=1)
    along_v = np.gradient(points, axis=0)
    normals = np.cross(along_u, along_v)
    norm = np.linalg.norm(normals, axis=-1, keepdims=True)
    normals = normals / np.maximum(norm, 1e-12)
    facing = np.einsum("hwc,hwc->hw", normals, points)
    normals[facing > 0] *= -1.0  # point toward the camera
    surface = depth_m < max_depth_m
    neighbours = surface.copy()
    neighbours[1:, :] &= surface[:-1, :]
    neighbours[:-1, :] &= surface[1:, :]
    neighbours[:, 1:] &= surface[:, :-1]
    neighbours[:, :-1] &= surface[:, 1:]
    ray = points / np.linalg.norm(points, axis=-1, keepdims=True)
    grazing = np.abs(np.einsum("hwc,hwc->hw", normals, ray)) < 0.1
    valid = neighbours & ~grazing & (norm[..., 0] > 0)
    normals[~valid] = 0.0
    return normals, valid
