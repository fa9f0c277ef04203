"""Scene files: what stands in the simulated world, and building it in PyBullet.

A scene file is YAML (see ``configs/scenes/``)::

    version: 1
    name: room
    floor_color_rgba: [0.55, 0.5, 0.45, 1.0]   # optional
    room:                                      # optional: four walls around a floor area
      min_xy_m: [-1.5, -2.5]
      max_xy_m: [4.5, 3.5]
      height_m: 2.7
      wall_thickness_m: 0.1                    # optional
      wall_color_rgba: [0.9, 0.9, 0.85, 1.0]   # optional
    boxes:                                     # optional: axis-aligned boxes
      - center_m: [1.2, 0.0, 0.5]
        size_m: [0.4, 0.6, 1.0]
        color_rgba: [0.8, 0.35, 0.2, 1.0]      # optional

A name without a path (``room``) means ``configs/scenes/room.yaml``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pybullet as p

from flight.config import ConfigError, load_config

SCENES_DIR = Path(__file__).resolve().parent.parent / "configs" / "scenes"

Rgba = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]


def _check_color(color: Rgba) -> None:
    if not all(0.0 <= c <= 1.0 for c in color):
        raise ValueError(f"colour components must lie in [0, 1], got {list(color)}")


@dataclass(frozen=True)
class Box:
    """An axis-aligned box obstacle (world frame)."""

    center_m: Vec3
    size_m: Vec3
    color_rgba: Rgba = (0.6, 0.6, 0.6, 1.0)

    def __post_init__(self) -> None:
        if min(self.size_m) <= 0:
            raise ValueError(f"size_m must be positive, got {list(self.size_m)}")
        _check_color(self.color_rgba)


@dataclass(frozen=True)
class Room:
    """Four walls standing on the floor around ``min_xy_m``..``max_xy_m`` (inner faces)."""

    min_xy_m: tuple[float, float]
    max_xy_m: tuple[float, float]
    height_m: float
    wall_thickness_m: float = 0.1
    wall_color_rgba: Rgba = (0.9, 0.9, 0.85, 1.0)

    def __post_init__(self) -> None:
        if not all(lo < hi for lo, hi in zip(self.min_xy_m, self.max_xy_m, strict=False)):
            raise ValueError("min_xy_m must be below max_xy_m on both axes")
        if self.height_m <= 0 or self.wall_thickness_m <= 0:
            raise ValueError("height_m and wall_thickness_m must be positive")
        _check_color(self.wall_color_rgba)

    def walls(self) -> tuple[Box, ...]:
        """The four walls as boxes."""
        (x0, y0), (x1, y1) = self.min_xy_m, self.max_xy_m
        t, h = self.wall_thickness_m, self.height_m
        cx, cy, cz = (x0 + x1) / 2, (y0 + y1) / 2, h / 2
        color = self.wall_color_rgba
        return (
            Box((cx, y0 - t / 2, cz), (x1 - x0 + 2 * t, t, h), color),
            Box((cx, y1 + t / 2, cz), (x1 - x0 + 2 * t, t, h), color),
            Box((x0 - t / 2, cy, cz), (t, y1 - y0, h), color),
            Box((x1 + t / 2, cy, cz), (t, y1 - y0, h), color),
        )


@dataclass(frozen=True)
class Scene:
    """Everything that stands in a simulated world."""

    name: str
    floor_color_rgba: Rgba = (0.55, 0.5, 0.45, 1.0)
    room: Room | None = None
    boxes: tuple[Box, ...] = ()

    def obstacles(self) -> tuple[Box, ...]:
        """Walls and boxes: everything except the floor."""
        return (self.room.walls() if self.room else ()) + self.boxes


def load_scene(name_or_path: str) -> Scene:
    """Load a scene by name (``configs/scenes/NAME.yaml``) or by path.

    Raises:
        ConfigError: no such scene, or the file is invalid.
    """
    path = Path(name_or_path)
    if path.suffix not in (".yaml", ".yml"):
        path = SCENES_DIR / f"{name_or_path}.yaml"
        if not path.exists():
            known = sorted(f.stem for f in SCENES_DIR.glob("*.yaml"))
            raise ConfigError(f"unknown scene {name_or_path!r}; known: {', '.join(known)}")
    return load_config(path, Scene)


def build_scene(client: int, scene: Scene, floor_id: int) -> list[int]:
    """Add the scene's obstacles to a PyBullet client and colour its floor.

    Returns:
        The body ids of the obstacles (walls and boxes).
    """
    p.changeVisualShape(floor_id, -1, rgbaColor=scene.floor_color_rgba, physicsClientId=client)
    body_ids = []
    for box in scene.obstacles():
        half = [s / 2 for s in box.size_m]
        collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
        visual = p.createVisualShape(
            p.GEOM_BOX, halfExtents=half, rgbaColor=box.color_rgba, physicsClientId=client
        )
        body_ids.append(
            p.createMultiBody(
                baseMass=0.0,
                baseCollisionShapeIndex=collision,
                baseVisualShapeIndex=visual,
                basePosition=box.center_m,
                physicsClientId=client,
            )
        )
    return body_ids
