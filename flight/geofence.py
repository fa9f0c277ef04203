"""The geofence: an axis-aligned box the vehicle must stay in, with a margin for planning."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PATH_SAMPLES = 32
"""Points per planned segment checked against the fence."""


@dataclass(frozen=True)
class Geofence:
    """A box in the world frame (m). Waypoints are kept ``margin_m`` inside it, and every
    planned segment must stay inside it over its whole duration.

    Attributes:
        min_m, max_m: opposite corners.
        margin_m: how far inside the walls of the box planned waypoints stay.
    """

    min_m: tuple[float, float, float]
    max_m: tuple[float, float, float]
    margin_m: float = 0.2

    def __post_init__(self) -> None:
        if not all(lo < hi for lo, hi in zip(self.min_m, self.max_m, strict=True)):
            raise ValueError(
                f"min_m must lie below max_m on every axis, got {self.min_m}, {self.max_m}"
            )
        sizes = np.subtract(self.max_m, self.min_m)
        if not 0.0 <= self.margin_m < sizes.min() / 2.0:
            raise ValueError(
                f"margin_m must be in [0, {sizes.min() / 2.0:.2f}), got {self.margin_m}"
            )

    def contains(self, point_m: tuple[float, ...] | list[float] | np.ndarray) -> bool:
        """Whether ``point_m`` lies inside the box."""
        return all(lo <= v <= hi for lo, v, hi in zip(self.min_m, point_m, self.max_m, strict=True))

    def contains_path(self, points_m: np.ndarray) -> bool:
        """Whether every row of ``points_m`` (N, 3) lies inside the box."""
        points = np.asarray(points_m, dtype=float)[:, :3]
        return bool(((points >= self.min_m) & (points <= self.max_m)).all())

    def clip(self, point_m: np.ndarray) -> np.ndarray:
        """``point_m`` moved into the box shrunk by the margin (unchanged if inside it)."""
        low = np.asarray(self.min_m) + self.margin_m
        high = np.asarray(self.max_m) - self.margin_m
        return np.clip(np.asarray(point_m, dtype=float), low, high)
