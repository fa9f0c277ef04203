"""The ``wild`` scenes: held-out benchmark scenes in styles never used for training.

``generate_wild_scene(template, seed)`` draws one enclosed scene (outer walls and a
ceiling) of a template whose layout, furniture kinds, palette, texture kinds and
proportions the train and novel generator (:mod:`sim.scene_gen`) never uses:

    arena: an open motion-capture arena (8-10 m x 6-8 m, 3.1-4 m ceiling) split in two
        rooms by a free-standing partition with a doorway and a gap at one end; lab
        tables, flight cases, camera tripods, "net" curtains of thin poles (a row and an
        L) and camera trusses floating at 1.9-2.2 m.
    flat: a small flat under a 2.28-2.38 m ceiling: 3-4 small rooms either side of a
        hall through the middle that turns into the entry at one end, 0.85-0.9 m
        doorways; bed, wardrobe, dresser, sofa, ottoman, coffee table, kitchen run
        (counter and wall cupboards), island, fridge, desk, pendant lamps, coat rack.
    warehouse: a long hall (10-12 m, 4.0-4.5 m ceiling) and a dispatch room behind one
        or two 1.3-1.6 m dock doors; tall racks (shelves on posts, crates on top, most
        filled with goods) in rows along the walls and down the middle, overhead beams from
        wall to wall at 3.0-3.3 m, stacks of crates, a pallet row, steel columns.
    office: cubicles (1.2-1.5 m partitions round desks, back to back) in an open plan
        and a meeting room, a corridor along the front with a passage from it between
        the two (a T); light panels hung at 2.15-2.35 m, a credenza, filing cabinets,
        round columns, a coat stand, a water cooler.
    gym: a hall (10.5-12.5 m x 7.5-8.5 m, 3.2-3.6 m ceiling) with two rows of round
        pillars, a divider curtain part way across, light bars hanging from the ceiling
        to 1.8-2.2 m, benches, stacks of mats on trolleys, a vaulting box, mats and a
        hoop; a lobby along one end with two doorways into the hall.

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
    is_passable,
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
CHECK_CLEARANCE_M = 0.3
"""Drone radius 0.07 m + the expert's clearance 0.15 m + 0.08 m slack for the grid."""

_HEADROOM_M = 0.6
"""Free height kept between pieces of furniture one above the other (a lamp over a table)."""
_KEEP_OUT_GROW_M = 0.1
_DOOR_END_M = 0.45
"""Wall kept beside a doorway, to the wall's end or the next doorway's share."""
_CENTRE_HALF_M = 0.3
"""Half-size of the square kept free at each room's centre at camera height (0.9-1.1 m)."""
_CAMERA_Z_M = (0.9, 1.1)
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
        self.centres: list[Vec2] = []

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
            self.keep_clear((cx - h, cy - h, cx + h, cy + h), _CAMERA_Z_M)
            self.centres.append((cx, cy))

    def fits(
        self,
        rect: Rect,
        z_m: tuple[float, float],
        gap_m: float,
        headroom_m: float = _HEADROOM_M,
        centres: bool = True,
    ) -> bool:
        """Whether ``rect`` at heights ``z_m`` keeps ``gap_m`` from the furniture so far
        (or ``headroom_m`` above or below it) and stays out of the kept-free space (without
        ``centres``, the rooms' centres excepted)."""
        z0, z1 = z_m
        grown = _grow(rect, gap_m)
        for other, low, high in self._taken:
            if _overlap(grown, other) and low < z1 + headroom_m and z0 < high + headroom_m:
                return False
        near = _grow(rect, _KEEP_OUT_GROW_M)
        return not any(
            _overlap(near, keepout) and low < z1 and z0 < high
            for keepout, low, high in self._keepouts
            if centres or (low, high) != _CAMERA_Z_M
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
                cx = (
                    round(x0 + sx / 2, 3)
                    if side == 0
                    else round(x1 - sx / 2, 3)
                    if side == 1
                    else cx
                )
                cy = (
                    round(y0 + sy / 2, 3)
                    if side == 2
                    else round(y1 - sy / 2, 3)
                    if side == 3
                    else cy
                )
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

    def free(self, regions: Sequence[Rect], piece: _Piece, gap_m: float, wall_gap_m: float) -> bool:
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


def _box_maker(
    kit: _Kit, length_m: float, depth_m: float, height_m: float, textured: float = 0.3
) -> Callable[[bool], _Piece]:
    """A floor box ``length_m`` along x or y."""
    color, texture = kit.furniture_look(textured)

    def make(along_x: bool) -> _Piece:
        size_xy = _xy(along_x, length_m, depth_m)
        return _Piece(
            size_xy,
            (0.0, height_m),
            lambda c: [
                Box((c[0], c[1], height_m / 2), (*size_xy, height_m), color, texture=texture)
            ],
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


def _pole_corner(kit: _Kit) -> _Piece:
    """Two net curtains meeting at a right angle (an L of thin poles)."""
    rng = kit.rng
    size = (_u(rng, 1.4, 2.2), _u(rng, 1.4, 2.2))
    spacing_m = _u(rng, 0.28, 0.36)
    height_m = _u(rng, 2.0, min(2.4, kit.ceiling_m - 0.5))
    corner = (float(rng.choice([-1.0, 1.0])), float(rng.choice([-1.0, 1.0])))
    color = kit.color()

    def build(c: Vec2) -> list[Furniture]:
        x, y = c[0] + corner[0] * size[0] / 2, c[1] + corner[1] * size[1] / 2
        bases = {(round(x, 3), round(y, 3))}
        for axis in (0, 1):
            for k in range(1, int(size[axis] / spacing_m) + 1):
                step = -corner[axis] * k * spacing_m
                bases.add(
                    (round(x + step, 3), round(y, 3))
                    if axis == 0
                    else (round(x, 3), round(y + step, 3))
                )
        return [Pole(base, height_m, 0.012, color_rgba=color) for base in sorted(bases)]

    return _Piece(size, (0.0, height_m), build)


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
    looks = {
        cell.name: shared if one_look else kit.surface(kit.look.wall_kinds, 0.7)
        for cell in layout.cells
    }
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
    kit = _Kit(rng, _LOOKS["arena"], _u(rng, 3.1, 4.0))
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
    start, end = (
        ((split, 0.0), (split, length_m)) if from_south else ((split, depth), (split, gap_m))
    )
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
    kit.free(regions, _pole_corner(kit), 0.9, 0.9)  # net curtains
    kit.free(regions, _pole_row(kit, bool(rng.random() < 0.5)), 0.9, 0.9)
    for _ in range(int(rng.integers(1, 3))):  # camera trusses, to fly under
        truss = _xy(bool(rng.random() < 0.5), _u(rng, 2.4, 3.4), _u(rng, 0.3, 0.4))
        bottom = _u(rng, 1.9, 2.2)
        kit.free(regions, _hung_box(kit, truss, bottom, round(bottom + 0.45, 2)), 0.8, 0.8)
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


def _flat(rng: np.random.Generator, name: str) -> Scene:
    """Kitchen and bedroom on one side of a hall through the middle, a living room (and
    a study) on the other, all opening onto it through narrow doorways; at one end the
    hall turns into the entry, which runs to the outer wall."""
    kit = _Kit(rng, _LOOKS["flat"], _u(rng, 2.28, 2.38))
    length, hall_m = _u(rng, 7.0, 8.6), _u(rng, 1.3, 1.5)
    south, north = _u(rng, 3.2, 3.8), _u(rng, 3.2, 3.8)
    hall_y, top = round(south + hall_m, 2), round(south + hall_m + north, 2)
    cut = round(length * _u(rng, 0.42, 0.58), 2)
    west = bool(rng.random() < 0.5)  # the entry at the low-x end
    entry = (0.0, round(hall_m, 2)) if west else (round(length - hall_m, 2), length)
    rooms_x = (entry[1], length) if west else (0.0, entry[0])
    cells = [
        _Cell("kitchen", "room", (0.0, 0.0, cut, south)),
        _Cell("bedroom", "room", (cut, 0.0, length, south)),
        _Cell("hall", "corridor", (0.0, south, length, hall_y)),
        _Cell("entry", "corridor", (entry[0], hall_y, entry[1], top)),
    ]
    doors = [("kitchen", "hall", 1), ("bedroom", "hall", 1), ("living", "hall", 1)]
    if rng.random() < 0.4:
        cells.append(_Cell("living", "room", (rooms_x[0], hall_y, rooms_x[1], top)))
    else:
        cut = round(rooms_x[0] + (rooms_x[1] - rooms_x[0]) * _u(rng, 0.42, 0.58), 2)
        cells += [
            _Cell("living", "room", (rooms_x[0], hall_y, cut, top)),
            _Cell("study", "room", (cut, hall_y, rooms_x[1], top)),
        ]
        doors.append(("study", "hall" if rng.random() < 0.5 else "living", 1))
    legs = frozenset({frozenset({"hall", "entry"})})
    layout = _Layout(tuple(cells), legs, tuple((a, b) for a, b, _ in doors))
    walls, rooms = _cell_walls(kit, layout, 0.1, doors, (0.85, 0.9), (2.0, 2.05))
    furnish = {
        "kitchen": _kitchen,
        "bedroom": _bedroom,
        "hall": _hall,
        "entry": _entry,
        "living": _living,
        "study": _study,
    }
    for room in rooms:
        furnish[room.name](kit, _rect(room))
    return kit.scene(name, walls, rooms)


def _pendant(kit: _Kit, region: Rect) -> None:
    """A pendant lamp (to fly under) hanging to 1.8-1.85 m."""
    rng = kit.rng
    lamp = _xy(bool(rng.random() < 0.5), _u(rng, 1.0, 1.4), _u(rng, 0.3, 0.45))
    kit.free([region], _hung_box(kit, lamp, _u(rng, 1.8, 1.85)), 0.6, 0.8)


def _kitchen(kit: _Kit, region: Rect) -> None:
    rng = kit.rng
    run_m, run_color = _u(rng, 1.8, 2.6), kit.color()
    upper_m = _u(rng, 1.4, 1.5)

    def kitchen_run(along_x: bool) -> _Piece:
        """A counter with wall cupboards above it."""
        low, high = _xy(along_x, run_m, 0.6), _xy(along_x, run_m, 0.35)

        def build(c: Vec2) -> list[Furniture]:
            # The cupboards stand at the wall side of the counter's footprint.
            x0, y0, x1, y1 = region
            shift = 0.125
            cx = c[0] if along_x else (c[0] - shift if c[0] < (x0 + x1) / 2 else c[0] + shift)
            cy = (c[1] - shift if c[1] < (y0 + y1) / 2 else c[1] + shift) if along_x else c[1]
            upper_h = round(kit.ceiling_m - upper_m, 2)
            return [
                Box((c[0], c[1], 0.45), (*low, 0.9), run_color),
                Box((cx, cy, upper_m + upper_h / 2), (*high, upper_h), run_color),
            ]

        return _Piece(low, (0.0, kit.ceiling_m), build)

    kit.against_wall([region], kitchen_run, 0.6)
    kit.against_wall([region], _box_maker(kit, 0.65, 0.65, _u(rng, 1.75, 1.9)), 0.6)  # fridge
    island = _xy(bool(rng.random() < 0.5), _u(rng, 1.4, 1.8), _u(rng, 0.7, 0.9))
    placed = kit.free([region], _floor_box(kit, island, _u(rng, 0.88, 0.95)), 0.6, 0.85)
    if not placed:
        size = (_u(rng, 1.1, 1.4), _u(rng, 0.7, 0.8), 0.74)
        kit.free([region], _table_maker(kit, size)(bool(rng.random() < 0.5)), 0.6, 0.6)
    _pendant(kit, region)


def _bedroom(kit: _Kit, region: Rect) -> None:
    """A bed with its head to a side wall or the outer wall (free on both long sides), a
    wardrobe, a dresser."""
    rng = kit.rng
    width_m, height_m = _u(rng, 1.4, 1.6), _u(rng, 0.55, 0.65)
    x0, y0, x1, y1 = region
    bed = _box_maker(kit, 2.0, width_m, height_m, 0.6)
    ways = [(True, int(rng.choice([0, 1]))), (False, 2)]  # the hall is on the high-y side
    for k in rng.permutation(2):
        along_x, side = ways[int(k)]
        spot = (x0, y0 + 0.9, x1, y1 - 0.9) if along_x else (x0 + 0.9, y0, x1 - 0.9, y1)
        if kit.put(spot, bed(along_x), 0.6, side):
            break
    kit.against_wall([region], _box_maker(kit, _u(rng, 1.0, 1.6), 0.6, _u(rng, 1.9, 2.05)), 0.6)
    kit.against_wall([region], _box_maker(kit, _u(rng, 0.9, 1.2), 0.45, _u(rng, 0.75, 0.85)), 0.6)


def _living(kit: _Kit, region: Rect) -> None:
    """A sofa (seat and back) against a wall, a low table and an ottoman standing free, a
    TV stand, a floor lamp and a pendant."""
    rng = kit.rng
    length_m, seat_color = _u(rng, 1.8, 2.2), kit.color()
    back_m = _u(rng, 0.8, 0.9)

    def sofa(along_x: bool) -> _Piece:
        def build(c: Vec2) -> list[Furniture]:
            x0, y0, x1, y1 = region  # the back on the wall's side
            if along_x:
                back = (c[0], c[1] + (-0.35 if c[1] < (y0 + y1) / 2 else 0.35))
            else:
                back = (c[0] + (-0.35 if c[0] < (x0 + x1) / 2 else 0.35), c[1])
            return [
                Box((c[0], c[1], 0.22), (*_xy(along_x, length_m, 0.9), 0.44), seat_color),
                Box((*back, back_m / 2), (*_xy(along_x, length_m, 0.2), back_m), seat_color),
            ]

        return _Piece(_xy(along_x, length_m, 0.9), (0.0, back_m), build)

    kit.against_wall([region], sofa, 0.6)
    table = (_u(rng, 0.9, 1.2), _u(rng, 0.5, 0.6), _u(rng, 0.4, 0.48))
    kit.free([region], _table_maker(kit, table)(bool(rng.random() < 0.5)), 0.6, 0.7)
    ottoman = _xy(bool(rng.random() < 0.5), _u(rng, 1.0, 1.3), _u(rng, 0.5, 0.6))
    kit.free([region], _floor_box(kit, ottoman, _u(rng, 0.6, 0.7), 0.6), 0.6, 0.9)  # fly over
    kit.against_wall([region], _box_maker(kit, _u(rng, 1.2, 1.8), 0.4, _u(rng, 0.45, 0.55)), 0.6)
    kit.free([region], _pole(kit, _u(rng, 1.5, 1.65), 3, 0.15, 0.015), 0.6, 0.3)  # floor lamp
    _pendant(kit, region)


def _study(kit: _Kit, region: Rect) -> None:
    rng = kit.rng
    desk = (_u(rng, 1.2, 1.5), _u(rng, 0.6, 0.7), _u(rng, 0.72, 0.76))
    kit.against_wall([region], _table_maker(kit, desk), 0.6)
    kit.against_wall([region], _box_maker(kit, _u(rng, 0.8, 1.2), 0.35, _u(rng, 1.7, 1.95)), 0.6)
    kit.free([region], _floor_box(kit, (0.8, 0.8), _u(rng, 0.75, 0.85), 0.6), 0.6, 0.9)  # chair
    _pendant(kit, region)


def _hall(kit: _Kit, region: Rect) -> None:
    """A low shoe cabinet."""
    kit.against_wall([region], _box_maker(kit, _u(kit.rng, 0.7, 1.0), 0.32, 0.45), 0.6)


def _entry(kit: _Kit, region: Rect) -> None:
    """A coat rack at the end by the outer wall."""
    rack = _pole(kit, _u(kit.rng, 1.7, 1.8), 4, 0.25, 0.015)
    kit.put(region, rack, 0.3, 3)


def _warehouse(rng: np.random.Generator, name: str) -> Scene:
    """A long hall of racks under beams, crates and a pallet row, and a dispatch room."""
    kit = _Kit(rng, _LOOKS["warehouse"], _u(rng, 4.0, 4.5))
    length, width, dispatch = _u(rng, 13.0, 15.0), _u(rng, 6.8, 7.6), _u(rng, 2.6, 3.2)
    layout = _Layout(
        (
            _Cell("hall", "room", (dispatch, 0.0, length, width)),
            _Cell("dispatch", "room", (0.0, 0.0, dispatch, width)),
        ),
        frozenset(),
        (("dispatch", "hall"),),
    )
    doors = [("dispatch", "hall", 1 if rng.random() < 0.5 else 2)]
    walls, rooms = _cell_walls(kit, layout, 0.25, doors, (1.3, 1.6), (2.4, 2.8))
    hall, office = (_rect(room) for room in rooms)
    x0, y0, x1, y1 = hall
    beam_bottom = _u(rng, 3.0, 3.3)
    beams = int(rng.integers(2, 4))
    for k in range(beams):  # from wall to wall, to fly under
        x = round(x0 + (k + _u(rng, 0.3, 0.7)) * (x1 - x0) / beams, 2)
        depth_m = _u(rng, 0.3, 0.4)
        beam = _hung_box(
            kit,
            (depth_m, round(y1 - y0 - 0.02, 2)),
            beam_bottom,
            round(beam_bottom + _u(rng, 0.45, 0.55), 2),
        )
        rect = (x - depth_m / 2, y0, x + depth_m / 2, y1)
        if kit.fits(rect, beam.z_m, 0.0):
            kit.claim(rect, beam.z_m, beam.build((x, (y0 + y1) / 2)))
    _racks(kit, hall)
    pallets = _xy(bool(rng.random() < 0.3), _u(rng, 2.0, 2.6), _u(rng, 0.9, 1.2))
    kit.free([hall], _floor_box(kit, pallets, _u(rng, 0.7, 0.95)), 0.9, 0.9)  # to fly over
    for _ in range(int(rng.integers(2, 4))):  # stacks of crates
        crates = (_u(rng, 1.0, 1.3), _u(rng, 0.8, 1.2), round(0.5 * int(rng.integers(2, 4)), 2))
        kit.against_wall([hall, office], _box_maker(kit, *crates), 0.8)
    for _ in range(2):
        column = _Piece((0.4, 0.4), (0.0, kit.ceiling_m), _column(kit))
        kit.free([hall], column, 0.9, 1.0)
    desk = (_u(rng, 1.2, 1.6), _u(rng, 0.7, 0.8), 0.75)
    kit.against_wall([office], _table_maker(kit, desk), 0.6)
    kit.against_wall([office], _box_maker(kit, 0.5, 0.6, _u(rng, 1.1, 1.4)), 0.6)
    return kit.scene(name, walls, rooms)


def _column(kit: _Kit) -> Callable[[Vec2], list[Furniture]]:
    radius_m = _u(kit.rng, 0.15, 0.2)
    color, texture = kit.furniture_look(0.4)
    return lambda c: [Pillar(c, radius_m, kit.ceiling_m, color, texture)]


def _racks(kit: _Kit, hall: Rect) -> None:
    """Rows of racks (shelves on posts) along the long walls and, where the hall is wide
    enough, down its middle; crates stand on some of them, goods fill most."""
    rng = kit.rng
    x0, y0, x1, y1 = hall
    depth_m, top_m, rack_m = _u(rng, 0.8, 1.0), _u(rng, 1.9, 2.2), _u(rng, 1.8, 2.4)
    count = min(4, int((x1 - x0 - 1.6 - 2.8) / (rack_m + 0.1)))
    start = x0 + _u(rng, 1.4, 1.8)
    rows = [y0 + depth_m / 2, y1 - depth_m / 2]
    if y1 - y0 >= 6.5:
        rows.append(round((y0 + y1) / 2 + _u(rng, -0.2, 0.2), 3))
    color, texture = kit.surface(kit.look.furniture_kinds, 0.2)
    for y in rows:
        for k in range(count):
            x = round(start + k * (rack_m + 0.1) + rack_m / 2, 3)
            rect = (x - rack_m / 2, y - depth_m / 2, x + rack_m / 2, y + depth_m / 2)
            parts: list[Furniture] = [
                Shelf((x, y), (rack_m, depth_m, top_m), 0.06, "posts", 0.08, 0.0, color, texture)
            ]
            if rng.random() < 0.5:
                size = (_u(rng, 0.8, 1.2), round(depth_m - 0.1, 2), _u(rng, 0.4, 0.55))
                cx = round(x + _u(rng, -0.5, 0.5) * (rack_m - size[0]), 3)
                parts.append(Box((cx, y, top_m + size[2] / 2), size, kit.color()))
            if rng.random() < 0.75:  # goods filling the bay up to just under the slab
                size = (round(rack_m - 0.3, 2), round(depth_m - 0.1, 2), round(top_m - 0.35, 2))
                parts.append(Box((x, y, size[2] / 2), size, kit.color()))
            z_m = (0.0, top_m + 0.55)
            if kit.fits(rect, z_m, 0.0, headroom_m=0.2):
                kit.claim(rect, z_m, parts)


def _office(rng: np.random.Generator, name: str) -> Scene | None:
    """Open-plan cubicles and a meeting room behind a corridor along the front, with a
    passage from it between the two (a T)."""
    kit = _Kit(rng, _LOOKS["office"], _u(rng, 3.05, 3.3))
    length, front, depth = _u(rng, 13.0, 15.0), _u(rng, 1.6, 1.9), _u(rng, 6.4, 7.2)
    meeting, passage, top = _u(rng, 3.0, 3.5), _u(rng, 1.5, 1.7), round(front + depth, 2)
    x0, x1 = round(length - meeting - passage, 2), round(length - meeting, 2)
    layout = _Layout(
        (
            _Cell("open_plan", "room", (0.0, front, x0, top)),
            _Cell("meeting", "room", (x1, front, length, top)),
            _Cell("corridor", "corridor", (0.0, 0.0, length, front)),
            _Cell("passage", "corridor", (x0, front, x1, top)),
        ),
        frozenset({frozenset({"corridor", "passage"})}),
        (("open_plan", "corridor"), ("open_plan", "passage"), ("meeting", "passage")),
    )
    doors = [("open_plan", "corridor", 1 if rng.random() < 0.5 else 2)]
    doors += [("open_plan", "passage", 1), ("meeting", "passage", 1)]
    if rng.random() < 0.5:
        doors.append(("meeting", "corridor", 1))
    walls, rooms = _cell_walls(kit, layout, 0.14, doors, (0.9, 1.0), (2.05, 2.2))
    open_plan, meeting_room, corridor, _ = (_rect(room) for room in rooms)
    partitions = _cubicles(kit, open_plan)
    if not partitions:
        return None
    for _ in range(int(rng.integers(2, 4))):  # light panels, to fly under
        panel = _xy(bool(rng.random() < 0.5), _u(rng, 1.4, 2.0), _u(rng, 0.3, 0.4))
        bottom = _u(rng, 2.15, 2.35)
        lamp = _hung_box(kit, panel, bottom, round(bottom + 0.42, 2))
        kit.free([open_plan, meeting_room], lamp, 0.6, 0.6)
    table = (_u(rng, 2.2, 2.8), _u(rng, 1.0, 1.2), 0.74)
    kit.free([meeting_room], _table_maker(kit, table)(False), 0.7, 0.7)
    credenza = _xy(bool(rng.random() < 0.5), _u(rng, 1.6, 2.0), _u(rng, 0.5, 0.6))
    kit.free([open_plan, meeting_room], _floor_box(kit, credenza, _u(rng, 0.85, 1.0)), 0.9, 0.9)
    for _ in range(int(rng.integers(1, 3))):
        column = _Piece((0.5, 0.5), (0.0, kit.ceiling_m), _column(kit))
        kit.free([open_plan], column, 0.9, 1.0)
    for _ in range(int(rng.integers(1, 3))):  # filing cabinets
        cabinet = _box_maker(kit, 0.5, 0.6, _u(rng, 0.7, 1.3))
        kit.against_wall([open_plan, meeting_room], cabinet, 0.6)
    kit.against_wall([meeting_room], lambda _: _pole(kit, 1.75, 4, 0.22, 0.015), 0.6)
    kit.against_wall([corridor], _box_maker(kit, 0.35, 0.35, 1.1), 0.8)  # a water cooler
    return kit.scene(name, [*walls, *partitions], rooms)


def _cubicles(kit: _Kit, region: Rect) -> list[Wall]:
    """Two rows of cubicles back to back at one end of ``region``: a spine, side panels
    across it and a desk in each, their fronts open; 2.2 m or more left at the other end."""
    rng = kit.rng
    x0, y0, x1, y1 = region
    cell_m, deep_m, high_m, thick = _u(rng, 1.6, 1.8), _u(rng, 1.4, 1.6), _u(rng, 1.2, 1.5), 0.06
    count = min(3, int((x1 - x0 - 2.8 - 2.2) / cell_m))
    at_left = bool(rng.random() < 0.5)
    xs = (x0 + 1.4, x0 + 1.7) if at_left else (x1 - 1.7 - count * cell_m, x1 - 1.4 - count * cell_m)
    ys = (y0 + 1.45 + deep_m, y1 - 1.1 - deep_m)
    if count < 1 or ys[1] < ys[0]:
        return []
    for _ in range(_PLACE_TRIES):
        left, spine = _u(rng, *xs), _u(rng, *ys)
        right = round(left + count * cell_m, 2)
        rect = (left, spine - deep_m, right, spine + deep_m)
        panels = [(left, spine, right, spine)] + [
            (left + k * cell_m, spine - deep_m, left + k * cell_m, spine + deep_m)
            for k in range(count + 1)
        ]
        seen = all(  # the room's centre off the panels, for a camera there
            not _overlap(_grow(panel, 0.4), (cx, cy, cx, cy))
            for panel in panels
            for cx, cy in kit.centres
        )
        if seen and kit.fits(rect, (0.0, high_m), 0.0, centres=False):
            break
    else:
        return []
    color, texture = kit.furniture_look(0.7)
    walls = [Wall((left, spine), (right, spine), high_m, thick, color, texture)]
    for k in range(count + 1):
        x = round(left + k * cell_m, 2)
        walls.append(
            Wall(
                (x, round(spine - deep_m, 2)),
                (x, round(spine + deep_m, 2)),
                high_m,
                thick,
                color,
                texture,
            )
        )
    desk_color, desk_texture = kit.furniture_look(0.3)
    desks: list[Furniture] = []
    size = (round(cell_m - 0.3, 2), 0.7, 0.73)
    for k in range(count):
        for sign in (-1.0, 1.0):
            centre = (round(left + (k + 0.5) * cell_m, 3), round(spine + sign * 0.39, 3))
            desks.append(Table(centre, size, color_rgba=desk_color, texture=desk_texture))
    kit.claim(rect, (0.0, high_m), desks)
    return walls


def _gym(rng: np.random.Generator, name: str) -> Scene:
    """A hall of pillar rows under hanging light bars, benches and a vaulting box, with a
    lobby along one end."""
    kit = _Kit(rng, _LOOKS["gym"], _u(rng, 3.2, 3.6))
    lobby, length, width = _u(rng, 1.8, 2.2), _u(rng, 10.5, 12.5), _u(rng, 7.5, 8.5)
    layout = _Layout(
        (
            _Cell("hall", "room", (lobby, 0.0, round(lobby + length, 2), width)),
            _Cell("lobby", "room", (0.0, 0.0, lobby, width)),
        ),
        frozenset(),
        (("hall", "lobby"),),
    )
    walls, rooms = _cell_walls(kit, layout, 0.2, [("hall", "lobby", 2)], (1.1, 1.4), (2.1, 2.3))
    hall, lobby_room = (_rect(room) for room in rooms)
    x0, y0, x1, y1 = hall
    per_row = int(rng.integers(3, 5))
    step = (x1 - x0) / per_row
    radius_m = _u(rng, 0.2, 0.28)
    color, texture = kit.furniture_look(0.5)
    for fraction in (1 / 3, 2 / 3):  # rows of pillars
        y = round(y0 + fraction * (y1 - y0) + _u(rng, -0.2, 0.2), 3)
        for k in range(per_row):
            x = round(x0 + (k + 0.5) * step, 3)
            rect = (x - radius_m, y - radius_m, x + radius_m, y + radius_m)
            if kit.fits(rect, (0.0, kit.ceiling_m), 0.0):
                kit.claim(
                    rect,
                    (0.0, kit.ceiling_m),
                    [Pillar((x, y), radius_m, kit.ceiling_m, color, texture)],
                )
    curtain = _divider(kit, hall, [round(x0 + k * step, 3) for k in range(1, per_row)])
    lamp_rows = (1 / 6, 0.5, 5 / 6)
    bar_m, bottom = _u(rng, 1.2, 1.6), _u(rng, 1.8, 2.2)
    for fraction in lamp_rows:  # light bars between the pillars, to fly under
        y = round(y0 + fraction * (y1 - y0), 3)
        for k in range(1, per_row):
            x = round(x0 + k * step, 3)
            lamp = _hung_box(kit, (bar_m, 0.35), bottom)
            rect = (x - bar_m / 2, y - 0.175, x + bar_m / 2, y + 0.175)
            if kit.fits(rect, lamp.z_m, 0.3):
                kit.claim(rect, lamp.z_m, lamp.build((x, y)))
    for _ in range(int(rng.integers(2, 4))):  # benches
        bench = _box_maker(kit, _u(rng, 1.8, 2.4), _u(rng, 0.35, 0.42), _u(rng, 0.52, 0.58))
        kit.against_wall([hall], bench, 0.8)
    for _ in range(int(rng.integers(1, 3))):  # stacked mats on trolleys
        stack = _xy(bool(rng.random() < 0.5), _u(rng, 1.6, 2.4), _u(rng, 0.8, 1.0))
        kit.free([hall], _floor_box(kit, stack, _u(rng, 1.6, 2.0), 0.6), 0.7, 0.8)
    vault = _xy(bool(rng.random() < 0.5), _u(rng, 1.2, 1.6), _u(rng, 0.6, 0.8))
    kit.free([hall], _floor_box(kit, vault, _u(rng, 0.9, 1.15), 0.6), 0.8, 0.9)  # to fly over
    for _ in range(int(rng.integers(1, 3))):  # mats
        mat = _xy(bool(rng.random() < 0.5), _u(rng, 1.6, 2.0), _u(rng, 0.9, 1.2))
        kit.free([hall], _floor_box(kit, mat, _u(rng, 0.06, 0.1), 0.6), 0.3, 0.3)
    kit.put((x0, y0 + 1.5, x1, y1 - 1.5), _hoop(kit), 0.6, 1)
    bench = _box_maker(kit, _u(rng, 1.4, 2.0), 0.4, 0.45)
    kit.put(lobby_room, bench(False), 0.6, 0)
    kit.put(lobby_room, _box_maker(kit, _u(rng, 1.2, 1.8), 0.45, 1.9)(False), 0.6, 0)  # lockers
    return kit.scene(name, [*walls, *curtain], rooms)


def _divider(kit: _Kit, hall: Rect, xs: Sequence[float]) -> list[Wall]:
    """A divider curtain across the hall at one of ``xs``, from a long wall to 40-55 % of
    the way across (none where it would not fit)."""
    rng = kit.rng
    _, y0, _, y1 = hall
    reach = round((y1 - y0) * _u(rng, 0.4, 0.55), 2)
    south = bool(rng.random() < 0.5)
    start, end = (y0 - 0.05, y0 + reach) if south else (y1 + 0.05, y1 - reach)
    color = kit.color()
    for i in rng.permutation(len(xs)):
        x = xs[int(i)]
        rect = (x - 0.02, min(start, end), x + 0.02, max(start, end))
        if kit.fits(rect, (0.0, kit.ceiling_m), 0.3):
            kit.claim(rect, (0.0, kit.ceiling_m), [])
            return [Wall((x, round(start, 3)), (x, round(end, 3)), kit.ceiling_m, 0.04, color)]
    return []


def _hoop(kit: _Kit) -> _Piece:
    """A basketball hoop on a post by the high-x wall, its arm reaching into the hall."""
    height_m = _u(kit.rng, 2.6, min(2.9, kit.ceiling_m - 0.3))
    color = kit.color()
    return _Piece(
        (0.8, 0.3),
        (0.0, height_m),
        lambda c: [
            Pole((c[0] + 0.3, c[1]), height_m, 0.04, 1, 0.6, yaw_deg=180.0, color_rgba=color)
        ],
    )


_TEMPLATES: dict[str, Callable[[np.random.Generator, str], Scene | None]] = {
    "arena": _arena,
    "flat": _flat,
    "warehouse": _warehouse,
    "office": _office,
    "gym": _gym,
}


def generate_wild_scene(template: str, seed: int, name: str | None = None) -> Scene:
    """A wild scene of ``template``; the same template and seed always give the same scene.

    Raises:
        ValueError: unknown template.
        RuntimeError: no draw within ``MAX_ATTEMPTS`` offers every episode category and
            is passable.
    """
    if template not in _TEMPLATES:
        raise ValueError(f"unknown wild template {template!r}; known: {', '.join(_TEMPLATES)}")
    rng = np.random.default_rng([seed, WILD_TEMPLATES.index(template), 7])
    for _ in range(MAX_ATTEMPTS):
        scene = _TEMPLATES[template](rng, name or f"{template}-{seed}")
        if scene is not None and offers_every_category(scene) and is_reachable(scene):
            return scene
    raise RuntimeError(f"no passable {template} scene for seed {seed} in {MAX_ATTEMPTS} draws")


def wild_yaml(name: str) -> str:
    """The scene file text of the wild scene ``name`` (``wild_3``).

    Raises:
        KeyError: not a wild scene.
    """
    template, seed = WILD_SCENES[name]
    comment = (
        f"Generated by `python -m tools.make_scenes`: generate_wild_scene({template!r}, "
        f"seed={seed}).\nEdit sim/scene_gen_wild.py and regenerate instead of editing this file."
    )
    return scene_to_yaml(generate_wild_scene(template, seed, name), comment)


def offers_every_category(scene: Scene) -> bool:
    """Whether the scene has a doorway between two rooms, a floor box to fly over (0.5 m
    high to 0.8 m below the ceiling), a box to fly under (its bottom above 0.4 m, at
    least 0.4 m deep) and a pillar or pole to fly round."""
    ceiling_m = scene.interior_bounds()[1][2]
    solids = [solid.aabb() for solid in scene.obstacles()]
    over = under = False
    for box in scene.boxes:
        (_, _, low), (_, _, high) = box.aabb()
        if low < 0.05 and 0.5 < high < ceiling_m - 0.8:
            over |= _straddled(box, scene.rooms, solids, (0.4, high))
        if low > 0.4 and min(high, ceiling_m) - low >= 0.4:
            under |= _straddled(box, scene.rooms, solids, (low, min(high, ceiling_m)))
    doorway = bool(scene.doorways()) and len(scene.rooms) >= 2
    return over and under and doorway and bool(scene.pillars or scene.poles)


def _straddled(
    box: Box,
    rooms: Sequence[Room],
    solids: Sequence[tuple[tuple[float, ...], tuple[float, ...]]],
    z_m: tuple[float, float],
) -> bool:
    """Whether an over or under episode's ends can stand across the box's long side: one
    room holds the 0.8 m beyond both long sides along the middle metre (and 0.35 m more
    to either hand), and nothing else stands there at heights ``z_m``."""
    (x0, y0, _), (x1, y1, _) = box.aabb()
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    if x1 - x0 >= y1 - y0:  # the ends stand beyond its low-y and high-y sides
        half = min(x1 - x0, 1.0) / 2 + 0.35
        strips = [(cx - half, y0 - 0.8, cx + half, y0), (cx - half, y1, cx + half, y1 + 0.8)]
    else:
        half = min(y1 - y0, 1.0) / 2 + 0.35
        strips = [(x0 - 0.8, cy - half, x0, cy + half), (x1, cy - half, x1 + 0.8, cy + half)]
    corners = [corner for strip in strips for corner in (strip[:2], strip[2:])]
    if not any(all(room.contains(corner) for corner in corners) for room in rooms):
        return False
    own = (x0, y0, x1, y1)
    return not any(
        _overlap(strip, (lo[0], lo[1], hi[0], hi[1]))
        and lo[2] < z_m[1]
        and hi[2] > z_m[0]
        and not _overlap(_grow(own, -0.01), (lo[0], lo[1], hi[0], hi[1]))
        for strip in strips
        for lo, hi in solids
    )


def is_reachable(scene: Scene) -> bool:
    """:func:`sim.scene_gen.is_passable` with ``CHECK_CLEARANCE_M`` (the wild scenes'
    doorways are narrower than the generated styles')."""
    return is_passable(scene, CHECK_CLEARANCE_M)
