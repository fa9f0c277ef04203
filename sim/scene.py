"""Scenes: what stands in the simulated world (the data model of a scene file).

A scene file is YAML, ``version: 1``, validated strictly; the format is documented in
``configs/scenes/README.md``. In short: a ``floor``, an optional ``ceiling`` slab,
``walls`` as segments with ``doorways``, ``boxes``, ``tables``, ``shelves``, ``pillars``,
thin ``poles`` with arms, ``assets`` (URDF or OBJ files placed by pose) and ``rooms``
(named free-space regions, metadata for episode sampling). Every element has a colour
and optionally a texture (an image path or ``procedural:<kind>:<seed>``).

A name without a path (``room``) means ``configs/scenes/room.yaml``. File paths in a
scene are relative to the scene file, or ``pybullet_data:<path>`` for PyBullet's models.
Reading and writing the files is :mod:`sim.scene_files`; building a scene in PyBullet,
:mod:`sim.scene_build`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from flight.geofence import Geofence
from sim.textures import (
    PROCEDURAL_PREFIX,
    parse_procedural,
)

Rgba = tuple[float, float, float, float]
Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]

PASSAGE_MARGIN_M = 0.15
"""How far a doorway's passage (:meth:`PlacedDoorway.contains`) reaches out of the wall."""
GREY: Rgba = (0.6, 0.6, 0.6, 1.0)
_ANGLE_TOL_RAD = 1e-9
_ASSET_SUFFIXES = (".urdf", ".obj")


def _check_color(color: Rgba) -> None:
    if not all(0.0 <= c <= 1.0 for c in color):
        raise ValueError(f"colour components must lie in [0, 1], got {list(color)}")


def _check_texture(texture: str | None) -> None:
    if texture is None:
        return
    if texture.startswith(PROCEDURAL_PREFIX):
        parse_procedural(texture)
    elif not texture.strip():
        raise ValueError("texture must be an image path or 'procedural:<kind>:<seed>'")


def _check_positive(**values: float) -> None:
    for name, value in values.items():
        if not value > 0.0:
            raise ValueError(f"{name} must be positive, got {value}")


def _check_size(size_m: Vec3) -> None:
    if min(size_m) <= 0:
        raise ValueError(f"size_m must be positive, got {list(size_m)}")


def _check_look(color: Rgba, texture: str | None) -> None:
    _check_color(color)
    _check_texture(texture)


@dataclass(frozen=True)
class Box:
    """A box (world frame), turned by ``yaw_deg`` about its vertical axis.

    Also the primitive that walls, tables, shelves and pole arms are made of.
    """

    center_m: Vec3
    size_m: Vec3
    color_rgba: Rgba = GREY
    yaw_deg: float = 0.0
    texture: str | None = None

    def __post_init__(self) -> None:
        _check_size(self.size_m)
        _check_look(self.color_rgba, self.texture)

    def primitives(self) -> tuple[Solid, ...]:
        """Itself."""
        return (self,)

    def aabb(self) -> tuple[Vec3, Vec3]:
        """Axis-aligned bounds (min, max)."""
        c, s = abs(math.cos(math.radians(self.yaw_deg))), abs(math.sin(math.radians(self.yaw_deg)))
        lx, ly, lz = self.size_m
        half = ((c * lx + s * ly) / 2, (s * lx + c * ly) / 2, lz / 2)
        low = tuple(v - h for v, h in zip(self.center_m, half, strict=True))
        high = tuple(v + h for v, h in zip(self.center_m, half, strict=True))
        return (low[0], low[1], low[2]), (high[0], high[1], high[2])


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder (world frame): the primitive of pillars and poles."""

    center_m: Vec3
    radius_m: float
    height_m: float
    color_rgba: Rgba = GREY
    texture: str | None = None

    def __post_init__(self) -> None:
        _check_positive(radius_m=self.radius_m, height_m=self.height_m)
        _check_look(self.color_rgba, self.texture)

    def aabb(self) -> tuple[Vec3, Vec3]:
        """Axis-aligned bounds (min, max)."""
        (x, y, z), r, h = self.center_m, self.radius_m, self.height_m / 2
        return (x - r, y - r, z - h), (x + r, y + r, z + h)


Solid = Box | Cylinder
"""A primitive solid: what :meth:`Scene.obstacles` lists."""


def _part(
    center_xy: Vec2,
    z_range_m: tuple[float, float],
    size_xy: Vec2,
    yaw_rad: float,
    color: Rgba,
    texture: str | None,
) -> Box:
    """A box part; a yaw that is a multiple of 90 degrees gives an axis-aligned box."""
    quarter_turns = yaw_rad / (math.pi / 2)
    yaw_deg = math.degrees(yaw_rad)
    length, width = size_xy
    if abs(quarter_turns - round(quarter_turns)) < _ANGLE_TOL_RAD:
        yaw_deg = 0.0
        if round(quarter_turns) % 2:
            length, width = width, length
    z0, z1 = z_range_m
    return Box(
        (center_xy[0], center_xy[1], (z0 + z1) / 2),
        (length, width, z1 - z0),
        color,
        yaw_deg,
        texture,
    )


def _offset(origin_xy: Vec2, local_xy: Vec2, yaw_rad: float) -> Vec2:
    """``origin_xy`` plus ``local_xy`` turned by ``yaw_rad``."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    x, y = local_xy
    return (origin_xy[0] + c * x - s * y, origin_xy[1] + s * x + c * y)


@dataclass(frozen=True)
class Floor:
    """The ground plane's look (the plane itself is built with the physics world); not
    ``visible`` under a model that brings its own floor (it would show through it)."""

    color_rgba: Rgba = (0.55, 0.5, 0.45, 1.0)
    texture: str | None = None
    visible: bool = True

    def __post_init__(self) -> None:
        _check_look(self.color_rgba, self.texture)


@dataclass(frozen=True)
class Ceiling:
    """A slab whose underside is at ``height_m``, over the interior and the walls' tops."""

    height_m: float
    thickness_m: float = 0.1
    color_rgba: Rgba = (0.95, 0.95, 0.95, 1.0)
    texture: str | None = None

    def __post_init__(self) -> None:
        _check_positive(height_m=self.height_m, thickness_m=self.thickness_m)
        _check_look(self.color_rgba, self.texture)


@dataclass(frozen=True)
class Doorway:
    """A gap in a wall: centre ``offset_m`` along the wall from its start, on the floor."""

    offset_m: float
    width_m: float = 1.0
    height_m: float = 2.1

    def __post_init__(self) -> None:
        _check_positive(width_m=self.width_m, height_m=self.height_m)


@dataclass(frozen=True)
class PlacedDoorway:
    """A doorway in the world frame.

    Attributes:
        center_xy_m: the middle of the gap, on the wall's centreline.
        width_m: clear width.
        height_m: clear height above the floor.
        wall_yaw_rad: direction of the wall (start to end); one crosses along
            :attr:`normal_xy`, perpendicular to it.
        wall_thickness_m: depth of the passage.
    """

    center_xy_m: Vec2
    width_m: float
    height_m: float
    wall_yaw_rad: float
    wall_thickness_m: float

    @property
    def normal_xy(self) -> Vec2:
        """Unit vector across the wall (to the left of its direction)."""
        return (-math.sin(self.wall_yaw_rad), math.cos(self.wall_yaw_rad))

    def contains(self, point_m: Sequence[float] | np.ndarray) -> bool:
        """Whether a point (x, y, z) lies in the passage: the gap, reaching
        :data:`PASSAGE_MARGIN_M` out of both faces of the wall, floor to door height."""
        dx, dy = float(point_m[0]) - self.center_xy_m[0], float(point_m[1]) - self.center_xy_m[1]
        nx, ny = self.normal_xy
        along, across = abs(dx * ny - dy * nx), abs(dx * nx + dy * ny)
        return (
            along <= self.width_m / 2
            and across <= self.wall_thickness_m / 2 + PASSAGE_MARGIN_M
            and 0.0 <= float(point_m[2]) <= self.height_m
        )


@dataclass(frozen=True)
class Wall:
    """A wall on the floor along the segment ``start_xy_m`` -> ``end_xy_m`` (its centreline).

    Each end reaches ``thickness_m / 2`` past its point so that walls meeting at a
    corner close it. A doorway is a gap in the wall with a lintel above it.
    """

    start_xy_m: Vec2
    end_xy_m: Vec2
    height_m: float
    thickness_m: float = 0.1
    color_rgba: Rgba = (0.9, 0.9, 0.85, 1.0)
    texture: str | None = None
    doorways: tuple[Doorway, ...] = ()

    def __post_init__(self) -> None:
        _check_positive(
            length_m=self.length_m, height_m=self.height_m, thickness_m=self.thickness_m
        )
        _check_look(self.color_rgba, self.texture)
        end_m = 0.0
        for index, door in enumerate(sorted(self.doorways, key=lambda d: d.offset_m)):
            if door.offset_m - door.width_m / 2 < end_m:
                raise ValueError(f"doorway {index} overlaps the wall's start or another doorway")
            if door.height_m > self.height_m:
                raise ValueError(f"doorway {index} is higher than the wall ({self.height_m} m)")
            end_m = door.offset_m + door.width_m / 2
        if end_m > self.length_m:
            raise ValueError(f"a doorway reaches past the wall's end ({self.length_m:.3f} m)")

    @property
    def length_m(self) -> float:
        """Length of the centreline."""
        return math.dist(self.start_xy_m, self.end_xy_m)

    @property
    def yaw_rad(self) -> float:
        """Direction from start to end."""
        (x0, y0), (x1, y1) = self.start_xy_m, self.end_xy_m
        return math.atan2(y1 - y0, x1 - x0)

    def primitives(self) -> tuple[Solid, ...]:
        """The boxes around the doorways: full-height pieces and lintels."""
        t, h, yaw = self.thickness_m, self.height_m, self.yaw_rad
        parts: list[Solid] = []

        def add(s0: float, s1: float, z0: float, z1: float) -> None:
            if s1 - s0 > 1e-9 and z1 - z0 > 1e-9:
                centre = _offset(self.start_xy_m, ((s0 + s1) / 2, 0.0), yaw)
                look = (self.color_rgba, self.texture)
                parts.append(_part(centre, (z0, z1), (s1 - s0, t), yaw, *look))

        cursor_m = -t / 2
        for door in sorted(self.doorways, key=lambda d: d.offset_m):
            left_m, right_m = door.offset_m - door.width_m / 2, door.offset_m + door.width_m / 2
            add(cursor_m, left_m, 0.0, h)
            add(left_m, right_m, door.height_m, h)
            cursor_m = right_m
        add(cursor_m, self.length_m + t / 2, 0.0, h)
        return tuple(parts)

    def placed_doorways(self) -> tuple[PlacedDoorway, ...]:
        """The doorways in the world frame."""
        return tuple(
            PlacedDoorway(
                _offset(self.start_xy_m, (door.offset_m, 0.0), self.yaw_rad),
                door.width_m,
                door.height_m,
                self.yaw_rad,
                self.thickness_m,
            )
            for door in self.doorways
        )


@dataclass(frozen=True)
class Table:
    """A top slab on four legs: ``size_m`` is length (along yaw), width and top height."""

    center_xy_m: Vec2
    size_m: Vec3
    top_thickness_m: float = 0.04
    leg_width_m: float = 0.05
    yaw_deg: float = 0.0
    color_rgba: Rgba = (0.55, 0.4, 0.25, 1.0)
    texture: str | None = None

    def __post_init__(self) -> None:
        _check_size(self.size_m)
        _check_positive(top_thickness_m=self.top_thickness_m, leg_width_m=self.leg_width_m)
        length, width, height = self.size_m
        if 2 * self.leg_width_m > min(length, width) or self.top_thickness_m >= height:
            raise ValueError("legs must fit under the top and the top must be below height")
        _check_look(self.color_rgba, self.texture)

    def primitives(self) -> tuple[Solid, ...]:
        """The top first, then the legs."""
        length, width, height = self.size_m
        yaw, leg = math.radians(self.yaw_deg), self.leg_width_m
        under_m = height - self.top_thickness_m
        look = (self.color_rgba, self.texture)
        parts: list[Solid] = [
            _part(self.center_xy_m, (under_m, height), (length, width), yaw, *look)
        ]
        for sx in (-1, 1):
            for sy in (-1, 1):
                local = (sx * (length - leg) / 2, sy * (width - leg) / 2)
                centre = _offset(self.center_xy_m, local, yaw)
                parts.append(_part(centre, (0.0, under_m), (leg, leg), yaw, *look))
        return tuple(parts)


@dataclass(frozen=True)
class Shelf:
    """An overhang to fly under: a slab whose top is at ``size_m[2]``, on supports.

    ``supports: panels`` stands it on two end panels across its width (at both ends
    of its length), ``posts`` on four corner posts.
    """

    center_xy_m: Vec2
    size_m: Vec3
    slab_thickness_m: float = 0.04
    supports: Literal["panels", "posts"] = "panels"
    support_width_m: float = 0.04
    yaw_deg: float = 0.0
    color_rgba: Rgba = (0.75, 0.72, 0.68, 1.0)
    texture: str | None = None

    def __post_init__(self) -> None:
        _check_size(self.size_m)
        _check_positive(
            slab_thickness_m=self.slab_thickness_m, support_width_m=self.support_width_m
        )
        length, width, height = self.size_m
        if 2 * self.support_width_m > min(length, width) or self.slab_thickness_m >= height:
            raise ValueError("supports must fit under the slab and the slab must be below height")
        _check_look(self.color_rgba, self.texture)

    @property
    def clearance_m(self) -> float:
        """Free height under the slab."""
        return self.size_m[2] - self.slab_thickness_m

    def primitives(self) -> tuple[Solid, ...]:
        """The slab first, then the supports."""
        length, width, height = self.size_m
        yaw, support = math.radians(self.yaw_deg), self.support_width_m
        look = (self.color_rgba, self.texture)
        under = (0.0, self.clearance_m)
        parts: list[Solid] = [
            _part(self.center_xy_m, (self.clearance_m, height), (length, width), yaw, *look)
        ]
        for sx in (-1, 1):
            if self.supports == "panels":
                centre = _offset(self.center_xy_m, (sx * (length - support) / 2, 0.0), yaw)
                parts.append(_part(centre, under, (support, width), yaw, *look))
                continue
            for sy in (-1, 1):
                local = (sx * (length - support) / 2, sy * (width - support) / 2)
                centre = _offset(self.center_xy_m, local, yaw)
                parts.append(_part(centre, under, (support, support), yaw, *look))
        return tuple(parts)


@dataclass(frozen=True)
class Pillar:
    """A round pillar standing on the floor."""

    center_xy_m: Vec2
    radius_m: float
    height_m: float
    color_rgba: Rgba = (0.8, 0.8, 0.78, 1.0)
    texture: str | None = None

    def __post_init__(self) -> None:
        _check_positive(radius_m=self.radius_m, height_m=self.height_m)
        _check_look(self.color_rgba, self.texture)

    def primitives(self) -> tuple[Solid, ...]:
        """The cylinder."""
        x, y = self.center_xy_m
        return (
            Cylinder(
                (x, y, self.height_m / 2),
                self.radius_m,
                self.height_m,
                self.color_rgba,
                self.texture,
            ),
        )


@dataclass(frozen=True)
class Pole:
    """A thin obstacle like a coat rack: a vertical pole with horizontal arms.

    ``arm_count`` arms of ``arm_length_m`` (square section as thick as the pole) leave
    the pole at ``arm_height_m`` (default 0.15 m below its top), spread evenly in yaw
    from ``yaw_deg``.
    """

    base_xy_m: Vec2
    height_m: float
    radius_m: float = 0.015
    arm_count: int = 0
    arm_length_m: float = 0.25
    arm_height_m: float | None = None
    yaw_deg: float = 0.0
    color_rgba: Rgba = (0.2, 0.2, 0.2, 1.0)
    texture: str | None = None

    def __post_init__(self) -> None:
        _check_positive(
            height_m=self.height_m, radius_m=self.radius_m, arm_length_m=self.arm_length_m
        )
        if self.arm_count < 0:
            raise ValueError(f"arm_count must not be negative, got {self.arm_count}")
        if not self.radius_m < self._arm_height_m <= self.height_m - self.radius_m:
            raise ValueError(f"arm_height_m must lie on the pole (0..{self.height_m} m)")
        _check_look(self.color_rgba, self.texture)

    @property
    def _arm_height_m(self) -> float:
        return self.height_m - 0.15 if self.arm_height_m is None else self.arm_height_m

    def primitives(self) -> tuple[Solid, ...]:
        """The pole, then its arms."""
        x, y = self.base_xy_m
        r, z = self.radius_m, self._arm_height_m
        parts: list[Solid] = [
            Cylinder((x, y, self.height_m / 2), r, self.height_m, self.color_rgba, self.texture)
        ]
        for k in range(self.arm_count):
            yaw = math.radians(self.yaw_deg) + 2 * math.pi * k / self.arm_count
            centre = _offset(self.base_xy_m, (self.arm_length_m / 2, 0.0), yaw)
            look = (self.color_rgba, self.texture)
            parts.append(_part(centre, (z - r, z + r), (self.arm_length_m, 2 * r), yaw, *look))
        return tuple(parts)


@dataclass(frozen=True)
class Asset:
    """A URDF or OBJ model placed by pose (fixed in the world).

    ``path`` is relative to the scene file, absolute, or ``pybullet_data:<path>``.
    ``color_rgba`` (optional) repaints every link; without it the model keeps its own.
    """

    path: str
    position_m: Vec3
    yaw_deg: float = 0.0
    scale: float = 1.0
    color_rgba: Rgba | None = None
    texture: str | None = None

    def __post_init__(self) -> None:
        if Path(self.path).suffix.lower() not in _ASSET_SUFFIXES:
            raise ValueError(f"path must be a .urdf or .obj file, got {self.path!r}")
        _check_positive(scale=self.scale)
        if self.color_rgba is not None:
            _check_color(self.color_rgba)
        _check_texture(self.texture)


@dataclass(frozen=True)
class Room:
    """A named axis-aligned free-space region (metadata: builds nothing)."""

    name: str
    min_xy_m: Vec2
    max_xy_m: Vec2
    kind: Literal["room", "corridor"] = "room"

    def __post_init__(self) -> None:
        if not all(lo < hi for lo, hi in zip(self.min_xy_m, self.max_xy_m, strict=True)):
            raise ValueError(f"room {self.name!r}: min_xy_m must be below max_xy_m on both axes")

    def contains(self, xy_m: Vec2) -> bool:
        """Whether the point lies in the region (boundary included)."""
        return all(
            lo <= v <= hi for lo, v, hi in zip(self.min_xy_m, xy_m, self.max_xy_m, strict=True)
        )


Element = Wall | Box | Table | Shelf | Pillar | Pole
_ELEMENT_KEYS = ("walls", "boxes", "tables", "shelves", "pillars", "poles")


@dataclass(frozen=True)
class Scene:
    """Everything that stands in a simulated world, and where one may fly."""

    name: str
    floor: Floor = Floor()
    ceiling: Ceiling | None = None
    walls: tuple[Wall, ...] = ()
    boxes: tuple[Box, ...] = ()
    tables: tuple[Table, ...] = ()
    shelves: tuple[Shelf, ...] = ()
    pillars: tuple[Pillar, ...] = ()
    poles: tuple[Pole, ...] = ()
    assets: tuple[Asset, ...] = ()
    rooms: tuple[Room, ...] = ()
    geofence: Geofence | None = None
    bounds_m: tuple[Vec3, Vec3] | None = None

    def __post_init__(self) -> None:
        names = [room.name for room in self.rooms]
        if len(set(names)) != len(names):
            raise ValueError(f"rooms: names must be unique, got {names}")
        if self.ceiling is not None and not (self.rooms or self.walls or self.bounds_m):
            raise ValueError("ceiling: needs walls, rooms or bounds_m to span")
        if self.bounds_m is not None and not all(
            lo < hi for lo, hi in zip(*self.bounds_m, strict=True)
        ):
            raise ValueError(
                f"bounds_m: the first corner must be below the second, got {self.bounds_m}"
            )

    def elements(self) -> Iterator[tuple[str, Element]]:
        """Every solid element with its key in the file (``tables[2]``); not the ceiling."""
        for key in _ELEMENT_KEYS:
            for index, element in enumerate(getattr(self, key)):
                yield f"{key}[{index}]", element

    def ceiling_slab(self) -> Box | None:
        """The ceiling as a box over the interior and the walls' tops, if there is one."""
        if self.ceiling is None:
            return None
        (x0, y0, _), (x1, y1, _) = self.interior_bounds()
        rim_m = max((wall.thickness_m for wall in self.walls), default=0.0)
        c = self.ceiling
        return Box(
            ((x0 + x1) / 2, (y0 + y1) / 2, c.height_m + c.thickness_m / 2),
            (x1 - x0 + 2 * rim_m, y1 - y0 + 2 * rim_m, c.thickness_m),
            c.color_rgba,
            texture=c.texture,
        )

    def obstacles(self) -> tuple[Solid, ...]:
        """Every primitive solid except the floor: walls, the ceiling slab, furniture.

        Assets are not primitives and are not listed: find them by their body ids.
        """
        slab = self.ceiling_slab()
        parts = tuple(part for _, element in self.elements() for part in element.primitives())
        return parts + ((slab,) if slab else ())

    def doorways(self) -> tuple[PlacedDoorway, ...]:
        """Every doorway of every wall, in the world frame."""
        return tuple(door for wall in self.walls for door in wall.placed_doorways())

    def room_of(self, point_m: Sequence[float] | np.ndarray) -> str | None:
        """The name of the first room whose region holds the point (x, y[, z]), if any."""
        xy = (float(point_m[0]), float(point_m[1]))
        return next((room.name for room in self.rooms if room.contains(xy)), None)

    def flight_fence(self, margin_m: float) -> Geofence:
        """The geofence of flights in this scene: its ``geofence``, or else the flyable
        interior shrunk by ``margin_m`` from the walls and the ceiling (its floor is the
        floor, where landings end), waypoints a further ``margin_m`` inside.

        Raises:
            ValueError: no ``geofence`` and the scene is unbounded.
        """
        if self.geofence is not None:
            return self.geofence
        low, high = self.interior_bounds()
        inner_low = (low[0] + margin_m, low[1] + margin_m, low[2])
        inner_high = (high[0] - margin_m, high[1] - margin_m, high[2] - margin_m)
        return Geofence.box(inner_low, inner_high, margin_m)

    def interior_bounds(self) -> tuple[Vec3, Vec3]:
        """The flyable box: inside the outer walls, from the floor to the ceiling.

        ``bounds_m`` if given (a scene of models gets it from their geometry when it is
        loaded, :func:`sim.scene_files.load_scene`); else in xy the bounding box of the
        rooms, or without rooms that of the walls' inner faces, and the top is the
        ceiling's underside, or without a ceiling the highest wall's top.

        Raises:
            ValueError: the scene has neither bounds, rooms nor walls (it is unbounded).
        """
        if self.bounds_m is not None:
            return self.bounds_m
        if self.rooms:
            x0 = min(room.min_xy_m[0] for room in self.rooms)
            y0 = min(room.min_xy_m[1] for room in self.rooms)
            x1 = max(room.max_xy_m[0] for room in self.rooms)
            y1 = max(room.max_xy_m[1] for room in self.rooms)
        elif self.walls:
            xs = [x for wall in self.walls for x in (wall.start_xy_m[0], wall.end_xy_m[0])]
            ys = [y for wall in self.walls for y in (wall.start_xy_m[1], wall.end_xy_m[1])]
            inset_m = max(wall.thickness_m for wall in self.walls) / 2
            x0, y0, x1, y1 = (
                min(xs) + inset_m,
                min(ys) + inset_m,
                max(xs) - inset_m,
                max(ys) - inset_m,
            )
        else:
            raise ValueError(
                f"scene {self.name!r} has neither bounds_m, rooms nor walls: it is unbounded"
            )
        if self.ceiling is not None:
            top_m = self.ceiling.height_m
        else:
            top_m = max((wall.height_m for wall in self.walls), default=0.0)
            if top_m <= 0.0:
                raise ValueError(f"scene {self.name!r} has neither a ceiling nor walls")
        return (x0, y0, 0.0), (x1, y1, top_m)
