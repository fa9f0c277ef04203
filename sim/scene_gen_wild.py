"""The ``wild`` scenes: held-out benchmark scenes in styles never used for training.

``generate_wild_scene(template, seed)`` draws one enclosed scene (outer walls and a
ceiling) of a template whose layout, furniture kinds, palette, texture kinds and
proportions the train and novel generator (:mod:`sim.scene_gen`) never uses:

    arena: an open motion-capture arena (8-10 m x 6-8 m, 3-4 m ceiling) split in two
        rooms by a free-standing partition with a doorway and a gap at one end; lab
        tables, flight cases, camera tripods, "net" curtains of thin poles and camera
        trusses floating at 1.9-2.2 m.
    flat: a small flat under a 2.3-2.4 m ceiling: 3-4 small rooms either side of a
        straight hall, 0.85-0.9 m doorways; sofa, bed, wardrobe, kitchen run and island,
        dining and coffee tables, pendant lamps.
    warehouse: a long hall (12-14 m, 4.0-4.5 m ceiling) and a dispatch room behind a
        1.3-1.6 m dock door; tall racks (shelves on posts, crates on top) in rows along
        the walls and down the middle, overhead beams from wall to wall, stacks of
        crates and a pallet row, steel columns.
    office: cubicles (1.2-1.5 m partitions round desks, back to back), a meeting room
        and a corridor along the front; light panels hung at 2.15-2.35 m, a credenza,
        filing cabinets, round columns.
    gym: a hall with rows of round pillars, light bars hanging from the ceiling to
        1.8-2.2 m, benches, a vaulting box, mats and a hoop, and a lobby along one end
        with two doorways into the hall.

Each scene's ``rooms`` cover its free space, so every episode category can be drawn:
``doorway`` between two rooms, ``over`` a free-standing floor box (0.5 m to 0.8 m below
the ceiling), ``under`` a box whose bottom is above 0.4 m, ``corner`` round the rest. A
draw is kept when it has them all and, at 1.0 m up, a drone with 0.3 m of clearance can
reach every doorway and most of every room (the vehicle's radius and the expert's
clearance, 0.22 m, with slack).

The named ``wild`` set (:data:`WILD_SCENES`, ``SCENE_SETS["wild"]``) is generated from
fixed seeds; ``python -m tools.make_scenes`` writes it to ``configs/scenes/``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from sim.scene import (
    Box,
    Ceiling,
    Doorway,
    Floor,
    Pillar,
    Pole,
    Rgba,
    Room,
    Scene,
    Shelf,
    Table,
    Vec2,
    Wall,
)
from sim.scene_files import scene_to_yaml
from sim.scene_gen import (
    Furniture,
    Rect,
    _Cell,
    _color,
    _door_keepouts,
    _grow,
    _Layout,
    _Look,
    _overlap,
    _region,
    _rgba,
    _segments,
    _surface,
    _u,
)

WILD_TEMPLATES = ("arena", "flat", "warehouse", "office", "gym")
"""The wild layout templates (none of them a style of :data:`sim.scene_gen.STYLES`)."""
WILD_TEXTURE_KINDS = ("concrete", "carpet", "plaster", "hexagons")
"""The texture kinds the wild scenes use (:mod:`sim.textures`), and no other scene style."""
WILD_SCENES: dict[str, tuple[str, int]] = {
    "wild_0": ("arena", 7100),
    "wild_1": ("arena", 7101),
    "wild_2": ("flat", 7102),
    "wild_3": ("flat", 7103),
    "wild_4": ("warehouse", 7104),
    "wild_5": ("warehouse", 7105),
    "wild_6": ("office", 7106),
    "wild_7": ("office", 7107),
    "wild_8": ("gym", 7108),
    "wild_9": ("gym", 7109),
}
"""Template and seed of every scene of the ``wild`` set."""
MAX_ATTEMPTS = 60
CHECK_HEIGHT_M = 1.0
CHECK_CLEARANCE_M = 0.3
"""Drone radius 0.07 m + the expert's clearance 0.15 m + 0.08 m slack for the grid."""
FLY_OVER_BELOW_M = 0.15
CHECK_CELL_M = 0.1
MIN_REACHABLE_ROOM_FRACTION = 0.6

_HEADROOM_M = 0.6
"""Free height kept between pieces of furniture one above the other (a lamp over a table)."""
_KEEP_OUT_GROW_M = 0.1
_DOOR_END_M = 0.45
"""Wall kept beside a doorway, to the wall's end or the next doorway's share."""
_CENTRE_HALF_M = 0.4
"""Half-size of the square kept free at each room's centre at camera height (0.8-1.4 m)."""
_PLACE_TRIES = 40
_INF = math.inf

_LOOKS: dict[str, _Look] = {
    "arena": _Look(
        floor_kinds=("concrete", "carpet"),
        wall_kinds=("plaster", "concrete"),
        ceiling_kinds=("concrete",),
        furniture_kinds=("hexagons", "carpet"),
        palette=(
            _rgba(0.12, 0.12, 0.14),
            _rgba(0.26, 0.28, 0.31),
            _rgba(0.86, 0.31, 0.09),
            _rgba(0.11, 0.46, 0.22),
            _rgba(0.62, 0.64, 0.66),
        ),
        tint=_rgba(0.92, 0.94, 0.98),
    ),
    "flat": _Look(
        floor_kinds=("carpet", "hexagons"),
        wall_kinds=("plaster",),
        ceiling_kinds=("plaster",),
        furniture_kinds=("carpet", "plaster"),
        palette=(
            _rgba(0.93, 0.78, 0.62),
            _rgba(0.62, 0.74, 0.66),
            _rgba(0.78, 0.62, 0.71),
            _rgba(0.45, 0.32, 0.24),
            _rgba(0.96, 0.92, 0.83),
        ),
        tint=_rgba(1.0, 0.96, 0.92),
    ),
    "warehouse": _Look(
        floor_kinds=("concrete",),
        wall_kinds=("concrete", "plaster"),
        ceiling_kinds=("concrete",),
        furniture_kinds=("hexagons", "concrete"),
        palette=(
            _rgba(0.95, 0.62, 0.12),
            _rgba(0.16, 0.31, 0.62),
            _rgba(0.72, 0.55, 0.34),
            _rgba(0.5, 0.52, 0.49),
            _rgba(0.86, 0.8, 0.16),
        ),
        tint=_rgba(0.94, 0.94, 0.9),
    ),
    "office": _Look(
        floor_kinds=("carpet",),
        wall_kinds=("plaster",),
        ceiling_kinds=("plaster", "concrete"),
        furniture_kinds=("carpet", "concrete"),
        palette=(
            _rgba(0.32, 0.42, 0.53),
            _rgba(0.82, 0.84, 0.86),
            _rgba(0.58, 0.22, 0.18),
            _rgba(0.26, 0.26, 0.24),
            _rgba(0.66, 0.72, 0.42),
        ),
        tint=_rgba(0.96, 0.97, 1.0),
    ),
    "gym": _Look(
        floor_kinds=("hexagons", "carpet"),
        wall_kinds=("concrete", "plaster"),
        ceiling_kinds=("plaster",),
        furniture_kinds=("carpet", "hexagons"),
        palette=(
            _rgba(0.2, 0.35, 0.76),
            _rgba(0.9, 0.2, 0.26),
            _rgba(0.95, 0.95, 0.93),
            _rgba(0.15, 0.6, 0.45),
            _rgba(0.98, 0.72, 0.2),
        ),
        tint=_rgba(0.98, 0.95, 0.97),
    ),
}


@dataclass(frozen=True)
class _Piece:
    """A piece of furniture before it is placed: its footprint, heights and parts."""

    size_xy_m: Vec2
    z_m: tuple[float, float]
    build: Callable[[Vec2], list[Furniture]]


class _Kit:
    """A scene being furnished: its look, the furniture so far and the space kept free."""

    def __init__(self, rng: np.random.Generator, look: _Look, ceiling_m: float) -> None:
        self.rng = rng
        self.look = look
        self.ceiling_m = ceiling_m
        self.items: list[Furniture] = []
        self._taken: list[tuple[Rect, float, float]] = []
        self._keepouts: list[tuple[Rect, float, float]] = []

    def surface(self, kinds: tuple[str, ...], textured: float) -> tuple[Rgba, str | None]:
        return _surface(self.rng, self.look, kinds, textured)

    def furniture_look(self, textured: float = 0.3) -> tuple[Rgba, str | None]:
        return self.surface(self.look.furniture_kinds, textured)

    def color(self) -> Rgba:
        return _color(self.rng, self.look)

    def keep_clear(self, rect: Rect, z_m: tuple[float, float] = (0.0, _INF)) -> None:
        self._keepouts.append((rect, *z_m))

    def keep_doors_and_centres_clear(self, walls: Sequence[Wall], rooms: Sequence[Room]) -> None:
        """Keep every doorway's approach clear, and each room's centre at camera height."""
        for wall in walls:
            for rect in _door_keepouts(wall):
                self.keep_clear(rect)
        for room in rooms:
            cx, cy = (np.add(room.min_xy_m, room.max_xy_m) / 2).tolist()
            h = _CENTRE_HALF_M
            self.keep_clear((cx - h, cy - h, cx + h, cy + h), (0.8, 1.4))

    def fits(
        self, rect: Rect, z_m: tuple[float, float], gap_m: float, headroom_m: float = _HEADROOM_M
    ) -> bool:
        """Whether ``rect`` at heights ``z_m`` keeps ``gap_m`` from the furniture so far
        (or ``headroom_m`` above or below it) and stays out of the kept-free space."""
        z0, z1 = z_m
        grown = _grow(rect, gap_m)
        for other, low, high in self._taken:
            if _overlap(grown, other) and low < z1 + headroom_m and z0 < high + headroom_m:
                return False
        near = _grow(rect, _KEEP_OUT_GROW_M)
        return not any(
            _overlap(near, keepout) and low < z1 and z0 < high
            for keepout, low, high in self._keepouts
        )

    def claim(self, rect: Rect, z_m: tuple[float, float], items: Sequence[Furniture]) -> None:
        self._taken.append((rect, *z_m))
        self.items += items

    def put(
        self,
        region: Rect,
        piece: _Piece,
        gap_m: float,
        side: int | None = None,
        headroom_m: float = _HEADROOM_M,
    ) -> bool:
        """``piece`` at a random free spot of ``region``, against its ``side`` (0: low x,
        1: high x, 2: low y, 3: high y) if given; False when none was found."""
        sx, sy = piece.size_xy_m
        x0, y0, x1, y1 = _grow(region, -0.02)
        if x1 - x0 < sx or y1 - y0 < sy:
            return False
        for _ in range(_PLACE_TRIES):
            cx, cy = _u(self.rng, x0 + sx / 2, x1 - sx / 2), _u(self.rng, y0 + sy / 2, y1 - sy / 2)
            if side is not None:
                cx = round(x0 + sx / 2, 3) if side == 0 else round(x1 - sx / 2, 3) if side == 1 else cx
                cy = round(y0 + sy / 2, 3) if side == 2 else round(y1 - sy / 2, 3) if side == 3 else cy
            rect = (cx - sx / 2, cy - sy / 2, cx + sx / 2, cy + sy / 2)
            if self.fits(rect, piece.z_m, gap_m, headroom_m):
                self.claim(rect, piece.z_m, piece.build((cx, cy)))
                return True
        return False

    def _order(self, regions: Sequence[Rect]) -> list[Rect]:
        return [regions[int(i)] for i in self.rng.permutation(len(regions))]

    def against_wall(
        self, regions: Sequence[Rect], make: Callable[[bool], _Piece], gap_m: float
    ) -> bool:
        """A piece along a side of one of ``regions`` (``make(along_x)``), the side drawn."""
        side = int(self.rng.integers(4))
        piece = make(side >= 2)
        return any(self.put(region, piece, gap_m, side) for region in self._order(regions))

    def free(
        self, regions: Sequence[Rect], piece: _Piece, gap_m: float, wall_gap_m: float
    ) -> bool:
        """A piece standing free in one of ``regions``, ``wall_gap_m`` from its sides."""
        return any(
            self.put(_grow(region, -wall_gap_m), piece, gap_m) for region in self._order(regions)
        )

    def scene(self, name: str, walls: Sequence[Wall], rooms: Sequence[Room]) -> Scene:
        floor_color, floor_texture = self.surface(self.look.floor_kinds, 1.0)
        ceiling_color, ceiling_texture = self.surface(self.look.ceiling_kinds, 1.0)
        return Scene(
            name=name,
            floor=Floor(floor_color, floor_texture),
            ceiling=Ceiling(self.ceiling_m, color_rgba=ceiling_color, texture=ceiling_texture),
            walls=tuple(walls),
            boxes=tuple(item for item in self.items if isinstance(item, Box)),
            tables=tuple(item for item in self.items if isinstance(item, Table)),
            shelves=tuple(item for item in self.items if isinstance(item, Shelf)),
            pillars=tuple(item for item in self.items if isinstance(item, Pillar)),
            poles=tuple(item for item in self.items if isinstance(item, Pole)),
            rooms=tuple(rooms),
        )


def _xy(along_x: bool, length_m: float, depth_m: float) -> Vec2:
    """A footprint ``length_m`` along x (or along y) and ``depth_m`` across."""
    return (length_m, depth_m) if along_x else (depth_m, length_m)


def _floor_box(kit: _Kit, size_xy: Vec2, height_m: float, textured: float = 0.3) -> _Piece:
    color, texture = kit.furniture_look(textured)
    return _Piece(
        size_xy,
        (0.0, height_m),
        lambda c: [Box((c[0], c[1], height_m / 2), (*size_xy, height_m), color, texture=texture)],
    )


def _hung_box(kit: _Kit, size_xy: Vec2, bottom_m: float, top_m: float | None = None) -> _Piece:
    """A box hanging from the ceiling (or floating up to ``top_m``) with its bottom at
    ``bottom_m``: a lamp, a truss, a beam."""
    top = kit.ceiling_m if top_m is None else top_m
    color = kit.color()
    size = (*size_xy, round(top - bottom_m, 2))
    return _Piece(
        size_xy, (bottom_m, top), lambda c: [Box((c[0], c[1], (bottom_m + top) / 2), size, color)]
    )


def _table_maker(kit: _Kit, size: tuple[float, float, float]) -> Callable[[bool], _Piece]:
    """A table of ``size`` (length, width, height), its length along x or y."""
    color, texture = kit.furniture_look(0.4)

    def make(along_x: bool) -> _Piece:
        yaw_deg = 0.0 if along_x else 90.0
        return _Piece(
            _xy(along_x, size[0], size[1]),
            (0.0, size[2]),
            lambda c: [Table(c, size, yaw_deg=yaw_deg, color_rgba=color, texture=texture)],
        )

    return make


def _box_maker(kit: _Kit, length_m: float, depth_m: float, height_m: float) -> Callable[[bool], _Piece]:
    """A floor box ``length_m`` along x or y."""
    color, texture = kit.furniture_look()

    def make(along_x: bool) -> _Piece:
        size_xy = _xy(along_x, length_m, depth_m)
        return _Piece(
            size_xy,
            (0.0, height_m),
            lambda c: [Box((c[0], c[1], height_m / 2), (*size_xy, height_m), color, texture=texture)],
        )

    return make


def _pole(kit: _Kit, height_m: float, arms: int, arm_m: float, radius_m: float) -> _Piece:
    color = kit.color()
    yaw_deg = _u(kit.rng, 0.0, 90.0)
    reach = 2 * max(arm_m, radius_m)
    return _Piece(
        (reach, reach),
        (0.0, height_m),
        lambda c: [Pole(c, height_m, radius_m, arms, arm_m, yaw_deg=yaw_deg, color_rgba=color)],
    )


def _pole_row(kit: _Kit, along_x: bool) -> _Piece:
    """A "net" curtain: a row of thin poles too close together to fly between."""
    length_m, spacing_m = _u(kit.rng, 1.8, 2.8), _u(kit.rng, 0.28, 0.36)
    height_m = _u(kit.rng, 2.0, min(2.4, kit.ceiling_m - 0.5))
    count = int(length_m / spacing_m) + 1
    color = kit.color()

    def build(c: Vec2) -> list[Furniture]:
        poles: list[Furniture] = []
        for k in range(count):
            s = round(-length_m / 2 + k * spacing_m, 3)
            base = (c[0] + s, c[1]) if along_x else (c[0], c[1] + s)
            poles.append(Pole(base, height_m, 0.012, color_rgba=color))
        return poles

    return _Piece(_xy(along_x, length_m, 0.1), (0.0, height_m), build)


def _cell_walls(
    kit: _Kit,
    layout: _Layout,
    thickness_m: float,
    doors: Sequence[tuple[str, str, int]],
    width_m: tuple[float, float],
    door_height_m: tuple[float, float],
    one_look: bool = False,
) -> tuple[list[Wall], list[Room]]:
    """The walls of ``layout`` (up to the ceiling) with ``count`` doorways, each in its own
    share of the longest wall between the two cells of each ``(a, b, count)``, and the
    cells' rooms; their doorways' approaches and centres are kept clear."""
    rng = kit.rng
    segments = _segments(layout)
    placed: list[list[Doorway]] = [[] for _ in segments]
    for a, b, count in doors:
        pair = frozenset({a, b})
        candidates = [i for i, segment in enumerate(segments) if segment[2] == pair]
        index = max(candidates, key=lambda i: math.dist(segments[i][0], segments[i][1]))
        share_m = math.dist(segments[index][0], segments[index][1]) / count
        for k in range(count):
            width, height = _u(rng, *width_m), _u(rng, *door_height_m)
            low, high = k * share_m + _DOOR_END_M + width / 2, (k + 1) * share_m - _DOOR_END_M
            if high - width / 2 >= low:
                placed[index].append(Doorway(_u(rng, low, high - width / 2), width, height))
    shared = kit.surface(kit.look.wall_kinds, 0.7)
    looks = {cell.name: shared if one_look else kit.surface(kit.look.wall_kinds, 0.7)
             for cell in layout.cells}
    kinds = {cell.name: cell.kind for cell in layout.cells}
    walls = []
    for (start, end, owners), wall_doors in zip(segments, placed, strict=True):
        corridors = sorted(name for name in owners if kinds[name] == "corridor")
        color, texture = looks[(corridors or sorted(owners))[0]]
        walls.append(
            Wall(start, end, kit.ceiling_m, thickness_m, color, texture, tuple(wall_doors))
        )
    rooms = [_region(cell, layout, thickness_m) for cell in layout.cells]
    kit.keep_doors_and_centres_clear(walls, rooms)
    return walls, rooms


def _rect(room: Room) -> Rect:
    return (*room.min_xy_m, *room.max_xy_m)


def _arena(rng: np.random.Generator, name: str) -> Scene:
    """One big room split by a partition with a doorway and a gap at its free end."""
    width, depth = _u(rng, 8.0, 10.0), _u(rng, 6.0, 8.0)
    kit = _Kit(rng, _LOOKS["arena"], _u(rng, 3.0, 4.0))
    split = round(width * _u(rng, 0.42, 0.58), 2)
    layout = _Layout(
        (
            _Cell("arena_west", "room", (0.0, 0.0, split, depth)),
            _Cell("arena_east", "room", (split, 0.0, width, depth)),
        ),
        frozenset({frozenset({"arena_west", "arena_east"})}),
        (),
    )
    walls, rooms = _cell_walls(kit, layout, 0.16, (), (1.0, 1.0), (2.0, 2.0), one_look=True)
    gap_m = _u(rng, 1.6, 2.4)
    length_m = round(depth - gap_m, 2)
    from_south = bool(rng.random() < 0.5)
    start, end = ((split, 0.0), (split, length_m)) if from_south else ((split, depth), (split, gap_m))
    door_width, door_height = _u(rng, 0.9, 1.1), _u(rng, 2.0, 2.1)
    offset = _u(rng, 0.9 + door_width / 2, length_m - 0.9 - door_width / 2)
    color, texture = kit.furniture_look(0.5)
    partition = Wall(
        start,
        end,
        _u(rng, 2.2, 2.6),
        0.1,
        color,
        texture,
        (Doorway(offset, door_width, door_height),),
    )
    kit.keep_doors_and_centres_clear([partition], [])
    gap_y = (length_m - 0.3, depth) if from_south else (0.0, gap_m + 0.3)
    kit.keep_clear((split - 1.2, gap_y[0], split + 1.2, gap_y[1]))  # the way round its end
    regions = [_rect(room) for room in rooms]
    for _ in range(int(rng.integers(1, 3))):  # camera trusses, to fly under
        truss = _xy(bool(rng.random() < 0.5), _u(rng, 2.4, 3.4), _u(rng, 0.3, 0.4))
        bottom = _u(rng, 1.9, 2.2)
        kit.free(regions, _hung_box(kit, truss, bottom, round(bottom + 0.45, 2)), 0.8, 0.8)
    for _ in range(2):  # net curtains
        kit.free(regions, _pole_row(kit, bool(rng.random() < 0.5)), 0.9, 0.9)
    for _ in range(int(rng.integers(1, 3))):  # flight cases, to fly over
        case = _xy(bool(rng.random() < 0.5), _u(rng, 1.6, 2.2), _u(rng, 0.55, 0.75))
        kit.free(regions, _floor_box(kit, case, _u(rng, 0.6, 0.9)), 0.9, 0.9)
    for _ in range(int(rng.integers(2, 4))):  # lab tables
        size = (_u(rng, 1.2, 1.8), _u(rng, 0.7, 0.9), _u(rng, 0.72, 0.76))
        kit.against_wall(regions, _table_maker(kit, size), 0.8)
    for _ in range(int(rng.integers(2, 4))):  # camera tripods
        tripod = _pole(kit, _u(rng, 1.5, 1.9), 3, _u(rng, 0.15, 0.22), 0.02)
        kit.free(regions, tripod, 0.7, 0.5)
    return kit.scene(name, [*walls, partition], rooms)
