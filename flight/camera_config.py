"""The onboard camera's mounting and image geometry, shared by real and simulated cameras."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def focal_px(width_px: int, horizontal_fov_deg: float) -> float:
    """Focal length in pixels of a pinhole camera with square pixels."""
    return width_px / (2.0 * np.tan(np.radians(horizontal_fov_deg) / 2.0))


@dataclass(frozen=True)
class CameraConfig:
    """A forward-facing camera rigidly mounted on the vehicle.

    Attributes:
        width_px: image width.
        height_px: image height.
        horizontal_fov_deg: horizontal field of view; the vertical one follows from
            the aspect ratio (square pixels).
        offset_m: lens position in the body frame (x forward, y left, z up).
        pitch_deg: camera tilt about the body's Y axis, positive looks up.
        near_m: near clipping plane.
        far_m: far clipping plane.
    """

    width_px: int = 256
    height_px: int = 256
    horizontal_fov_deg: float = 90.0
    offset_m: tuple[float, float, float] = (0.02, 0.0, 0.015)
    pitch_deg: float = 0.0
    near_m: float = 0.02
    far_m: float = 30.0

    def __post_init__(self) -> None:
        if self.width_px <= 0 or self.height_px <= 0:
            raise ValueError("width_px and height_px must be positive")
        if not 10.0 <= self.horizontal_fov_deg <= 170.0:
            raise ValueError(
                f"horizontal_fov_deg must lie in [10, 170], got {self.horizontal_fov_deg}"
            )
        if not 0 < self.near_m < self.far_m:
            raise ValueError("near_m must be positive and below far_m")

    @property
    def focal_px(self) -> float:
        """Focal length in pixels."""
        return focal_px(self.width_px, self.horizontal_fov_deg)

    @property
    def vertical_fov_deg(self) -> float:
        """Vertical field of view implied by the horizontal one and the aspect ratio."""
        half_h = np.tan(np.radians(self.horizontal_fov_deg) / 2)
        return float(np.degrees(2 * np.arctan(half_h * self.height_px / self.width_px)))
