"""Seeded procedural indoor scenes: rooms joined by doorways, an L-shaped corridor, clutter.

``generate_scene(seed, style)`` lays out a floor plan from the style's template, walls it
with doorways (about 1.05-1.2 m x 2.0-2.2 m), and furnishes it at several heights:
boxes on the floor, tables to fly over, shelves to fly under, pillars and coat-rack poles
to fly around, lamps and ducts hanging from the ceiling. Doorway approaches are kept
clear, and a layout is redrawn until, at 1.0 m above the floor, a drone of 0.07 m radius
with 0.3 m margins (plus slack) can reach every doorway and most of every room.

Styles:
    train: 2-3 rooms in a row along an L-shaped corridor that runs along the bottom
        and up the right side; 0.12 m walls, 2.5-3.0 m ceilings; checker, wood, tiles and
        noise textures and the train palette.
    novel: held out: a 2 x 2 grid of rooms wrapped by an L-shaped corridor on the left and
        along the top; 0.2 m walls, 2.4-2.6 m ceilings; bricks, dots and waves textures,
        another palette and a clutter mix with more pillars and poles.
    enfilade: the train style, except that 1 to all-but-one of the rooms have no door to
        the corridor and open only into a neighbouring room (extra training variety:
        routes through one room into another).
    varied: a style drawn per seed, for training: a grid of 1-3 by 1-2 rooms with a
        corridor along one side, through the middle or none, joined by doors in a
        random tree; wall thickness, ceiling, textures (of :data:`VARIED_KINDS`, never a
        held-out style's), palette, tint, clutter mix and ducts all drawn.

The named scene sets (:data:`sim.scene.SCENE_SETS`) are generated from fixed seeds;
``python -m tools.make_scenes`` writes them to ``configs/scenes/``.
"""

from __future__ import annotations

import colorsys
import dataclasses
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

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
from sim.scene_files import SCENE_SETS, scene_to_yaml

Style = Literal["train", "novel", "enfilade", "varied"]
Rect = tuple[float, float, float, float]
"""x0, y0, x1, y1."""
Furniture = Box | Table | Shelf | Pillar | Pole

SET_PARAMS: dict[str, tuple[Style, int]] = {"train": ("train", 100), "novel": ("novel", 900)}
"""Style and base seed of each named set: scene ``<set>_<i>`` has seed ``base + i``."""
CHECK_HEIGHT_M = 1.0
CHECK_CLEARANCE_M = 0.45
"""Drone radius 0.07 m + margin 0.3 m + 0.08 m slack for the grid."""
BENCH_WALL_GAP_M = 0.9
"""Free floor kept between a bench and the walls."""
FLY_OVER_BELOW_M = 0.15
"""Furniture whose top is this far below the check height does not block it (fly over)."""
CHECK_CELL_M = 0.1
MIN_REACHABLE_ROOM_FRACTION = 0.6
MAX_ATTEMPTS = 60

_ITEM_GAP_M = 1.0
"""Free distance kept between pieces of furniture."""
_DOOR_APPROACH_M = 1.2
"""Depth kept clear on both sides of a doorway."""
_DOOR_SIDE_M = 0.4
"""Width kept clear beside each jamb of a doorway."""
_DOOR_END_MARGIN_M = 0.4
_PLACE_TRIES = 40
VARIED_KINDS = ("checker", "wood", "tiles", "noise", "stripes", "mosaic", "speckle", "plaid")
"""The texture kinds of the varied style: every kind that no held-out style uses."""


@dataclass(frozen=True)
class _Cell:
    """A rectangle of the floor plan between wall centrelines."""

    name: str
    kind: Literal["room", "corridor"]
    rect: Rect


@dataclass(frozen=True)
class _Layout:
    cells: tuple[_Cell, ...]
    open_pairs: frozenset[frozenset[str]]
    """Neighbouring cells with no wall between them (the corridor's legs)."""
    doors: tuple[tuple[str, str], ...]


@dataclass(frozen=True)
class _Look:
    floor_kinds: tuple[str, ...]
    wall_kinds: tuple[str, ...]
    ceiling_kinds: tuple[str, ...]
    furniture_kinds: tuple[str, ...]
    palette: tuple[Rgba, ...]
    tint: Rgba
    """Colour of textured elements (it tints the texture)."""


@dataclass(frozen=True)
class _StyleSpec:
    layout: Callable[[np.random.Generator], _Layout]
    wall_thickness_m: float
    ceiling_m: tuple[float, float]
    look: _Look
    clutter: tuple[tuple[str, float], ...]
    """Furniture kinds and their relative frequencies in rooms."""
    ducts_per_leg: tuple[int, int]


def _u(rng: np.random.Generator, low: float, high: float) -> float:
    """A uniform draw rounded to the centimetre."""
    return round(float(rng.uniform(low, high)), 2)


def _row_of_rooms(rng: np.random.Generator) -> tuple[list[_Cell], list[_Cell]]:
    """The train template's cells: 2-3 rooms in a row and the L-shaped corridor."""
    corridor_m = _u(rng, 1.5, 1.8)
    count = int(rng.choice([2, 3]))
    widths = [_u(rng, 3.0, 3.4) if count == 3 else _u(rng, 3.6, 5.0) for _ in range(count)]
    depth_m = _u(rng, 4.4, 6.0)
    edges = [0.0]
    for width in widths:
        edges.append(round(edges[-1] + width, 2))
    right, top = round(edges[-1] + corridor_m, 2), round(depth_m + corridor_m, 2)
    rooms = [
        _Cell(f"room_{i}", "room", (edges[i], corridor_m, edges[i + 1], top)) for i in range(count)
    ]
    corridors = [
        _Cell("corridor_0", "corridor", (0.0, 0.0, right, corridor_m)),
        _Cell("corridor_1", "corridor", (edges[-1], corridor_m, right, top)),
    ]
    return rooms, corridors


_CORRIDOR_LEGS = frozenset({frozenset({"corridor_0", "corridor_1"})})


def _train_layout(rng: np.random.Generator) -> _Layout:
    rooms, corridors = _row_of_rooms(rng)
    doors = [(room.name, "corridor_0") for room in rooms]
    if rng.random() < 0.7:
        doors.append((rooms[-1].name, "corridor_1"))
    doors += [(a.name, b.name) for a, b in itertools.pairwise(rooms) if rng.random() < 0.4]
    return _Layout(tuple(rooms + corridors), _CORRIDOR_LEGS, tuple(doors))


def _enfilade_layout(rng: np.random.Generator) -> _Layout:
    """The train template, but some rooms open only into a neighbouring room."""
    rooms, corridors = _row_of_rooms(rng)
    count = len(rooms)
    inner = set(rng.choice(count, int(rng.integers(1, count)), replace=False).tolist())
    doors = [(rooms[i].name, "corridor_0") for i in range(count) if i not in inner]
    if count - 1 not in inner and rng.random() < 0.7:
        doors.append((rooms[-1].name, "corridor_1"))
    linked = [rng.random() < 0.4 for _ in range(count - 1)]  # doors between neighbours
    outer = [j for j in range(count) if j not in inner]
    for i in sorted(inner):  # link each inner room to its nearest outer room
        nearest = min(abs(j - i) for j in outer)
        j = int(rng.choice([j for j in outer if abs(j - i) == nearest]))
        step = 1 if j > i else -1
        for k in range(i, j, step):
            linked[min(k, k + step)] = True
    doors += [(rooms[k].name, rooms[k + 1].name) for k in range(count - 1) if linked[k]]
    return _Layout(tuple(rooms + corridors), _CORRIDOR_LEGS, tuple(doors))


def _novel_layout(rng: np.random.Generator) -> _Layout:
    corridor_m = _u(rng, 1.6, 2.0)
    col = [_u(rng, 3.2, 4.6), _u(rng, 3.2, 4.6)]
    row = [_u(rng, 3.0, 4.0), _u(rng, 3.0, 4.0)]
    xs = [corridor_m, round(corridor_m + col[0], 2), round(corridor_m + col[0] + col[1], 2)]
    ys = [0.0, row[0], round(row[0] + row[1], 2)]
    top = round(ys[2] + corridor_m, 2)
    rooms = [
        _Cell(f"room_{2 * i + j}", "room", (xs[i], ys[j], xs[i + 1], ys[j + 1]))
        for i in range(2)
        for j in range(2)
    ]
    corridors = [
        _Cell("corridor_0", "corridor", (0.0, 0.0, corridor_m, top)),
        _Cell("corridor_1", "corridor", (corridor_m, ys[2], xs[2], top)),
    ]
    doors = [
        ("room_0", "corridor_0"),
        ("room_1", str(rng.choice(["corridor_0", "corridor_1"]))),
        ("room_3", "corridor_1"),
        ("room_2", str(rng.choice(["room_0", "room_3"]))),
    ]
    extra = [pair for pair in (("room_0", "room_1"), ("room_1", "room_3")) if rng.random() < 0.4]
    return _Layout(
        tuple(rooms + corridors),
        _CORRIDOR_LEGS,
        tuple(doors + extra),
    )


def _grid_layout(rng: np.random.Generator) -> _Layout:
    """The varied style's plan: 1-3 by 1-2 rooms (two at least); a corridor along the
    bottom, between the two rows, or none; doors joining everything in a random spanning
    tree of the neighbours, and a few more."""
    columns, rows = int(rng.integers(1, 4)), int(rng.integers(1, 3))
    columns = max(columns, 3 - rows)
    corridor = str(rng.choice(["side", "middle", "none"] if rows == 2 else ["side", "none"]))
    corridor_m = _u(rng, 1.4, 2.0)
    xs = [0.0]
    for _ in range(columns):
        xs.append(round(xs[-1] + _u(rng, 3.0, 4.6), 2))
    depths = [_u(rng, 3.2, 4.6) for _ in range(rows)]
    starts = [corridor_m if corridor == "side" else 0.0]
    if rows == 2:
        starts.append(
            round(starts[0] + depths[0] + (corridor_m if corridor == "middle" else 0.0), 2)
        )
    rooms = [
        _Cell(
            f"room_{j}_{i}", "room", (xs[i], starts[j], xs[i + 1], round(starts[j] + depths[j], 2))
        )
        for j in range(rows)
        for i in range(columns)
    ]
    cells = list(rooms)
    if corridor != "none":
        y0 = 0.0 if corridor == "side" else round(depths[0], 2)
        cells.append(_Cell("corridor_0", "corridor", (0.0, y0, xs[-1], round(y0 + corridor_m, 2))))
    pairs = [
        (a.name, b.name)
        for a, b in itertools.combinations(cells, 2)
        if _shared_edge_m(a.rect, b.rect) >= 2.2  # room for a doorway and its jambs
    ]
    order = rng.permutation(len(pairs))
    group = {cell.name: cell.name for cell in cells}

    def root(name: str) -> str:
        while group[name] != name:
            name = group[name]
        return name

    doors = []
    for index in order:
        a, b = pairs[index]
        if root(a) != root(b):
            group[root(a)] = root(b)
            doors.append(pairs[index])
        elif rng.random() < 0.25:
            doors.append(pairs[index])
    return _Layout(tuple(cells), frozenset(), tuple(doors))


def _shared_edge_m(a: Rect, b: Rect) -> float:
    """The length of the edge two touching rectangles share (0 if they do not touch)."""
    for axis in (0, 1):
        span = 1 - axis
        if a[axis + 2] == b[axis] or b[axis + 2] == a[axis]:
            return max(0.0, min(a[span + 2], b[span + 2]) - max(a[span], b[span]))
    return 0.0


def _varied_spec(rng: np.random.Generator) -> _StyleSpec:
    """A style of its own for one varied scene."""

    def kinds() -> tuple[str, ...]:
        count = int(rng.integers(1, 4))
        return tuple(str(k) for k in rng.choice(VARIED_KINDS, count, replace=False))

    hues = rng.uniform(0.0, 1.0, int(rng.integers(5, 9)))
    palette = tuple(
        _rgba(
            *(round(c, 3) for c in colorsys.hsv_to_rgb(hue, _u(rng, 0.15, 0.8), _u(rng, 0.3, 0.95)))
        )
        for hue in hues.tolist()
    )
    tint = tuple(_u(rng, 0.85, 1.0) for _ in range(3))
    low_m = _u(rng, 2.3, 2.9)
    clutter_kinds = ("box", "table", "shelf", "pillar", "pole", "lamp")
    return _StyleSpec(
        layout=_grid_layout,
        wall_thickness_m=_u(rng, 0.08, 0.25),
        ceiling_m=(low_m, round(low_m + 0.4, 2)),
        look=_Look(kinds(), kinds(), kinds(), kinds(), palette, _rgba(*tint)),
        clutter=tuple((kind, float(rng.uniform(0.5, 3.0))) for kind in clutter_kinds),
        ducts_per_leg=(int(rng.integers(0, 2)), 2),
    )


def _rgba(r: float, g: float, b: float) -> Rgba:
    return (r, g, b, 1.0)


STYLES: dict[str, _StyleSpec] = {
    "train": _StyleSpec(
        layout=_train_layout,
        wall_thickness_m=0.12,
        ceiling_m=(2.5, 3.0),
        look=_Look(
            floor_kinds=("wood", "tiles", "checker"),
            wall_kinds=("noise", "tiles"),
            ceiling_kinds=("noise",),
            furniture_kinds=("wood", "checker"),
            palette=(
                _rgba(0.8, 0.35, 0.2),
                _rgba(0.2, 0.5, 0.8),
                _rgba(0.3, 0.7, 0.3),
                _rgba(0.7, 0.7, 0.2),
                _rgba(0.55, 0.4, 0.25),
                _rgba(0.35, 0.35, 0.4),
                _rgba(0.85, 0.85, 0.8),
                _rgba(0.6, 0.2, 0.5),
            ),
            tint=_rgba(1.0, 1.0, 1.0),
        ),
        clutter=(
            ("box", 3.0),
            ("table", 2.0),
            ("shelf", 2.0),
            ("pillar", 1.0),
            ("pole", 1.0),
            ("lamp", 1.0),
        ),
        ducts_per_leg=(1, 1),
    ),
    "novel": _StyleSpec(
        layout=_novel_layout,
        wall_thickness_m=0.2,
        ceiling_m=(2.4, 2.6),
        look=_Look(
            floor_kinds=("waves", "dots"),
            wall_kinds=("bricks", "dots"),
            ceiling_kinds=("waves",),
            furniture_kinds=("bricks", "waves"),
            palette=(
                _rgba(0.1, 0.6, 0.6),
                _rgba(0.9, 0.55, 0.1),
                _rgba(0.45, 0.2, 0.6),
                _rgba(0.15, 0.25, 0.45),
                _rgba(0.7, 0.85, 0.3),
                _rgba(0.95, 0.4, 0.55),
                _rgba(0.3, 0.15, 0.1),
            ),
            tint=_rgba(0.97, 0.94, 0.9),
        ),
        clutter=(
            ("box", 2.0),
            ("table", 1.0),
            ("shelf", 2.0),
            ("pillar", 2.0),
            ("pole", 2.0),
            ("lamp", 1.0),
        ),
        ducts_per_leg=(1, 2),
    ),
}
STYLES["enfilade"] = dataclasses.replace(STYLES["train"], layout=_enfilade_layout)
STYLES["varied"] = dataclasses.replace(
    STYLES["train"],
    layout=_grid_layout,
    look=_Look(VARIED_KINDS, VARIED_KINDS, VARIED_KINDS, VARIED_KINDS, (), _rgba(1.0, 1.0, 1.0)),
)
"""(Its entry names what a varied scene may use; each scene draws its own style.)"""


def generate_scene(seed: int, style: Style = "train", name: str | None = None) -> Scene:
    """A furnished indoor scene; the same seed and style always give the same scene.

    Args:
        seed: the seed.
        style: ``train``, ``novel``, ``enfilade`` or ``varied`` (the module docstring).
        name: the scene's name (default ``<style>-<seed>``).

    Raises:
        ValueError: unknown style.
        RuntimeError: no passable layout with furniture of every height within
            ``MAX_ATTEMPTS`` draws.
    """
    if style not in STYLES:
        raise ValueError(f"unknown style {style!r}; known: {', '.join(STYLES)}")
    rng = np.random.default_rng([seed, list(STYLES).index(style)])
    spec = _varied_spec(rng) if style == "varied" else STYLES[style]
    for _ in range(MAX_ATTEMPTS):
        scene = _draw(rng, spec, name or f"{style}-{seed}")
        if _has_every_height(scene) and is_passable(scene):
            return scene
    raise RuntimeError(f"no passable {style} scene for seed {seed} in {MAX_ATTEMPTS} draws")


def generated_yaml(seed: int, style: Style = "train", name: str | None = None) -> str:
    """The scene file text of ``generate_scene(seed, style, name)``."""
    scene = generate_scene(seed, style, name)
    comment = (
        f"Generated by `python -m tools.make_scenes`: generate_scene(seed={seed}, "
        f"style={style!r}).\nEdit sim/scene_gen.py and regenerate instead of editing this file."
    )
    return scene_to_yaml(scene, comment)


def named_scene_params(name: str) -> tuple[int, Style]:
    """Seed and style of a scene of a named set (``train_2`` -> (102, 'train')).

    Raises:
        ValueError: not a scene of a named set.
    """
    for set_name, names in SCENE_SETS.items():
        if name in names:
            style, base_seed = SET_PARAMS[set_name]
            return base_seed + names.index(name), style
    raise ValueError(f"{name!r} is not a scene of a named set")


def is_passable(scene: Scene, clearance_m: float = CHECK_CLEARANCE_M) -> bool:
    """Whether, at ``CHECK_HEIGHT_M``, every doorway and most of every room connect.

    On a ``CHECK_CELL_M`` grid over the interior, a cell is blocked where any obstacle's
    bounding box, grown by ``clearance_m``, holds its centre at that height;
    furniture whose top is ``FLY_OVER_BELOW_M`` below that height is flown over. The
    doorways' cells must be free and connected, and each room must have at least
    ``MIN_REACHABLE_ROOM_FRACTION`` of its free cells in their component.
    """
    (x0, y0, _), (x1, y1, _) = scene.interior_bounds()
    xs = np.arange(x0 + CHECK_CELL_M / 2, x1, CHECK_CELL_M)
    ys = np.arange(y0 + CHECK_CELL_M / 2, y1, CHECK_CELL_M)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    blocked = np.zeros(gx.shape, dtype=bool)
    r, z = clearance_m, CHECK_HEIGHT_M
    for solid in scene.obstacles():
        low, high = solid.aabb()
        if low[2] <= z + r and high[2] >= z - FLY_OVER_BELOW_M:
            blocked |= (
                (gx >= low[0] - r) & (gx <= high[0] + r) & (gy >= low[1] - r) & (gy <= high[1] + r)
            )
    labels, _ = ndimage.label(~blocked)
    door_labels = set()
    for door in scene.doorways():
        i = int(np.clip(np.rint((door.center_xy_m[0] - xs[0]) / CHECK_CELL_M), 0, len(xs) - 1))
        j = int(np.clip(np.rint((door.center_xy_m[1] - ys[0]) / CHECK_CELL_M), 0, len(ys) - 1))
        door_labels.add(int(labels[i, j]))
    if len(door_labels) != 1 or 0 in door_labels:
        return False
    (component,) = door_labels
    for room in scene.rooms:
        inside = (
            (gx >= room.min_xy_m[0])
            & (gx <= room.max_xy_m[0])
            & (gy >= room.min_xy_m[1])
            & (gy <= room.max_xy_m[1])
            & ~blocked
        )
        if inside.sum() == 0:
            return False
        if (labels[inside] == component).mean() < MIN_REACHABLE_ROOM_FRACTION:
            return False
    return True


def _has_every_height(scene: Scene) -> bool:
    """Whether the scene has something to fly around, under and over (a table and a bench)."""
    hanging = any(box.center_m[2] - box.size_m[2] / 2 > CHECK_HEIGHT_M for box in scene.boxes)
    bench = any(
        box.center_m[2] < CHECK_HEIGHT_M / 2 and max(box.size_m[:2]) >= 1.4 for box in scene.boxes
    )
    return (
        bool(scene.pillars or scene.poles)
        and bool(scene.shelves or hanging)
        and bool(scene.tables)
        and bench
    )


def _draw(rng: np.random.Generator, spec: _StyleSpec, name: str) -> Scene:
    """One candidate scene (not yet checked for passability)."""
    layout = spec.layout(rng)
    look = spec.look
    t = spec.wall_thickness_m
    height_m = _u(rng, *spec.ceiling_m)
    cell_looks = {cell.name: _surface(rng, look, look.wall_kinds, 0.7) for cell in layout.cells}
    walls = _walls(rng, layout, t, height_m, cell_looks)
    rooms = tuple(_region(cell, layout, t) for cell in layout.cells)
    keepouts = [rect for wall in walls for rect in _door_keepouts(wall)]
    furniture: list[Furniture] = []
    for room in rooms:
        region = (*room.min_xy_m, *room.max_xy_m)
        if room.kind == "corridor":
            furniture += _furnish_corridor(rng, spec, region, height_m, keepouts)
        else:
            furniture += _furnish_room(rng, spec, region, height_m, keepouts)
    floor_color, floor_texture = _surface(rng, look, look.floor_kinds, 1.0)
    ceiling_color, ceiling_texture = _surface(rng, look, look.ceiling_kinds, 1.0)
    return Scene(
        name=name,
        floor=Floor(floor_color, floor_texture),
        ceiling=Ceiling(height_m, color_rgba=ceiling_color, texture=ceiling_texture),
        walls=walls,
        boxes=tuple(item for item in furniture if isinstance(item, Box)),
        tables=tuple(item for item in furniture if isinstance(item, Table)),
        shelves=tuple(item for item in furniture if isinstance(item, Shelf)),
        pillars=tuple(item for item in furniture if isinstance(item, Pillar)),
        poles=tuple(item for item in furniture if isinstance(item, Pole)),
        rooms=rooms,
    )


def _surface(
    rng: np.random.Generator, look: _Look, kinds: tuple[str, ...], textured_probability: float
) -> tuple[Rgba, str | None]:
    """A colour and texture: a tinted procedural texture of one of ``kinds``, or a plain
    palette colour."""
    if rng.random() < textured_probability:
        kind = str(rng.choice(kinds))
        return look.tint, f"procedural:{kind}:{int(rng.integers(0, 10_000))}"
    return _color(rng, look), None


def _color(rng: np.random.Generator, look: _Look) -> Rgba:
    """A plain palette colour."""
    return look.palette[int(rng.integers(len(look.palette)))]


Segment = tuple[Vec2, Vec2, frozenset[str]]
"""A wall's centreline (start, end) and the cells on its sides (one for an outer wall)."""


def _segments(layout: _Layout) -> list[Segment]:
    """The walls of a floor plan: cell edges, merged along lines, except open pairs' edges."""
    segments: list[Segment] = []
    for axis in (0, 1):
        across = 1 - axis
        lines: dict[float, list[tuple[float, float, str]]] = {}
        for cell in layout.cells:
            for line in (cell.rect[across], cell.rect[across + 2]):
                lines.setdefault(line, []).append((cell.rect[axis], cell.rect[axis + 2], cell.name))

        def point(along: float, line: float, axis: int = axis) -> Vec2:
            return (along, line) if axis == 0 else (line, along)

        for line, spans in sorted(lines.items()):
            cuts = sorted({end for a, b, _ in spans for end in (a, b)})
            runs: list[tuple[float, float, frozenset[str]]] = []
            for q0, q1 in itertools.pairwise(cuts):
                owners = frozenset(name for a, b, name in spans if a <= q0 and q1 <= b)
                if owners in layout.open_pairs:
                    owners = frozenset()
                if runs and runs[-1][2] == owners and runs[-1][1] == q0:
                    runs[-1] = (runs[-1][0], q1, owners)
                else:
                    runs.append((q0, q1, owners))
            segments += [
                (point(a, line), point(b, line), owners) for a, b, owners in runs if owners
            ]
    return segments


def _walls(
    rng: np.random.Generator,
    layout: _Layout,
    thickness_m: float,
    height_m: float,
    cell_looks: dict[str, tuple[Rgba, str | None]],
) -> tuple[Wall, ...]:
    """The walls, with one doorway on the longest wall between each pair of ``layout.doors``."""
    segments = _segments(layout)
    doors: list[list[Doorway]] = [[] for _ in segments]
    for a, b in layout.doors:
        pair = frozenset({a, b})
        candidates = [i for i, segment in enumerate(segments) if segment[2] == pair]
        index = max(candidates, key=lambda i: math.dist(segments[i][0], segments[i][1]))
        length_m = math.dist(segments[index][0], segments[index][1])
        width_m, door_height_m = _u(rng, 1.05, 1.2), _u(rng, 2.0, 2.2)
        low_m = _DOOR_END_MARGIN_M + width_m / 2
        high_m = length_m - low_m
        if high_m >= low_m:
            doors[index].append(Doorway(_u(rng, low_m, high_m), width_m, door_height_m))
    kinds = {cell.name: cell.kind for cell in layout.cells}
    walls = []
    for (start, end, owners), wall_doors in zip(segments, doors, strict=True):
        corridors = sorted(name for name in owners if kinds[name] == "corridor")
        color, texture = cell_looks[(corridors or sorted(owners))[0]]
        walls.append(Wall(start, end, height_m, thickness_m, color, texture, tuple(wall_doors)))
    return tuple(walls)


def _region(cell: _Cell, layout: _Layout, thickness_m: float) -> Room:
    """The free region of a cell: inside its walls, reaching into open neighbours' walls' gap."""
    bounds = list(cell.rect)
    for side in range(4):
        axis, upper = side % 2, side // 2
        inward = -1.0 if upper else 1.0
        shift = thickness_m / 2 * (-1.0 if _side_open(cell, axis, upper, layout) else 1.0)
        bounds[side] = round(bounds[side] + inward * shift, 3)
    return Room(cell.name, (bounds[0], bounds[1]), (bounds[2], bounds[3]), cell.kind)


def _side_open(cell: _Cell, axis: int, upper: int, layout: _Layout) -> bool:
    """Whether a side of the cell (on the ``axis`` coordinate) lies wholly on an open pair."""
    line = cell.rect[axis + 2 * upper]
    span = 1 - axis
    for other in layout.cells:
        if frozenset({cell.name, other.name}) not in layout.open_pairs:
            continue
        if (
            other.rect[axis + 2 * (1 - upper)] == line
            and other.rect[span] <= cell.rect[span]
            and other.rect[span + 2] >= cell.rect[span + 2]
        ):
            return True
    return False


def _door_keepouts(wall: Wall) -> list[Rect]:
    """Floor areas kept clear at each doorway of ``wall``: its approach on both sides."""
    rects = []
    for door in wall.placed_doorways():
        ux, uy = math.cos(door.wall_yaw_rad), math.sin(door.wall_yaw_rad)
        nx, ny = door.normal_xy
        along = door.width_m / 2 + _DOOR_SIDE_M
        across = door.wall_thickness_m / 2 + _DOOR_APPROACH_M
        cx, cy = door.center_xy_m
        xs = [cx + sa * along * ux + sc * across * nx for sa in (-1, 1) for sc in (-1, 1)]
        ys = [cy + sa * along * uy + sc * across * ny for sa in (-1, 1) for sc in (-1, 1)]
        rects.append((min(xs), min(ys), max(xs), max(ys)))
    return rects


def _grow(rect: Rect, margin_m: float) -> Rect:
    x0, y0, x1, y1 = rect
    return (x0 - margin_m, y0 - margin_m, x1 + margin_m, y1 + margin_m)


def _overlap(a: Rect, b: Rect) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


@dataclass(frozen=True)
class _Piece:
    """A piece of furniture before it is placed."""

    size_xy_m: Vec2
    against_wall: float
    """Probability of standing it against a wall."""
    build: Callable[[Vec2], Furniture]


def _box(rng: np.random.Generator, spec: _StyleSpec, ceiling_m: float) -> _Piece:
    sx, sy = _u(rng, 0.3, 0.9), _u(rng, 0.3, 0.9)
    h = _u(rng, 0.3, 0.6) if rng.random() < 0.5 else _u(rng, 0.9, 1.6)
    color, texture = _surface(rng, spec.look, spec.look.furniture_kinds, 0.3)
    return _Piece(
        (sx, sy), 0.5, lambda c: Box((c[0], c[1], h / 2), (sx, sy, h), color, texture=texture)
    )


def _bench(rng: np.random.Generator, spec: _StyleSpec, region: Rect) -> _Piece:
    """A long lab bench or counter, solid to the floor, along the long axis of ``region``
    (where it must fit): cheaper to fly over than around."""
    x0, y0, x1, y1 = region
    lengthwise = x1 - x0 >= y1 - y0
    room_m = max(x1 - x0, y1 - y0) - 0.1
    length, depth, h = min(_u(rng, 1.6, 2.2), room_m), _u(rng, 0.5, 0.8), _u(rng, 0.6, 0.85)
    footprint = (length, depth) if lengthwise else (depth, length)
    color, texture = _surface(rng, spec.look, spec.look.furniture_kinds, 0.3)
    return _Piece(
        footprint,
        0.0,
        lambda c: Box((c[0], c[1], h / 2), (*footprint, h), color, texture=texture),
    )


def _table(rng: np.random.Generator, spec: _StyleSpec, ceiling_m: float) -> _Piece:
    size = (_u(rng, 1.0, 1.8), _u(rng, 0.6, 0.9), _u(rng, 0.7, 0.78))
    turned = bool(rng.random() < 0.5)
    color, texture = _surface(rng, spec.look, spec.look.furniture_kinds, 0.5)
    footprint = (size[1], size[0]) if turned else (size[0], size[1])
    yaw_deg = 90.0 if turned else 0.0
    return _Piece(
        footprint,
        0.3,
        lambda c: Table(c, size, yaw_deg=yaw_deg, color_rgba=color, texture=texture),
    )


def _shelf(rng: np.random.Generator, spec: _StyleSpec, ceiling_m: float) -> _Piece:
    size = (_u(rng, 1.0, 2.0), _u(rng, 0.4, 0.7), _u(rng, 1.4, 1.8))
    supports: Literal["panels", "posts"] = "panels" if rng.random() < 0.5 else "posts"
    turned = bool(rng.random() < 0.5)
    color, texture = _surface(rng, spec.look, spec.look.furniture_kinds, 0.3)
    footprint = (size[1], size[0]) if turned else (size[0], size[1])
    yaw_deg = 90.0 if turned else 0.0
    return _Piece(
        footprint,
        0.3,
        lambda c: Shelf(
            c, size, supports=supports, yaw_deg=yaw_deg, color_rgba=color, texture=texture
        ),
    )


def _pillar(rng: np.random.Generator, spec: _StyleSpec, ceiling_m: float) -> _Piece:
    radius_m = _u(rng, 0.12, 0.25)
    color, texture = _surface(rng, spec.look, spec.look.furniture_kinds, 0.5)
    return _Piece(
        (2 * radius_m, 2 * radius_m), 0.2, lambda c: Pillar(c, radius_m, ceiling_m, color, texture)
    )


def _pole(rng: np.random.Generator, spec: _StyleSpec, ceiling_m: float) -> _Piece:
    radius_m = round(float(rng.uniform(0.01, 0.02)), 3)
    height_m, arm_m = _u(rng, 1.6, 1.9), _u(rng, 0.2, 0.3)
    arms, yaw_deg = int(rng.integers(3, 6)), _u(rng, 0.0, 90.0)
    color = _color(rng, spec.look)
    return _Piece(
        (2 * arm_m, 2 * arm_m),
        0.0,
        lambda c: Pole(c, height_m, radius_m, arms, arm_m, yaw_deg=yaw_deg, color_rgba=color),
    )


def _lamp(rng: np.random.Generator, spec: _StyleSpec, ceiling_m: float) -> _Piece:
    sx, sy, bottom_m = _u(rng, 0.3, 1.2), _u(rng, 0.3, 1.2), _u(rng, 1.7, 2.1)
    color = _color(rng, spec.look)
    size = (sx, sy, round(ceiling_m - bottom_m, 2))
    return _Piece(
        (sx, sy), 0.0, lambda c: Box((c[0], c[1], (bottom_m + ceiling_m) / 2), size, color)
    )


_HEIGHT_GROUPS = (("bench",), ("pillar", "pole"), ("shelf", "lamp"), ("table",))
"""Furniture to fly around, under and over: every room tries one of each group first."""

_MAKERS: dict[str, Callable[[np.random.Generator, _StyleSpec, float], _Piece]] = {
    "box": _box,
    "table": _table,
    "shelf": _shelf,
    "pillar": _pillar,
    "pole": _pole,
    "lamp": _lamp,
}


def _place(
    rng: np.random.Generator,
    region: Rect,
    piece: _Piece,
    taken: list[Rect],
    keepouts: list[Rect],
) -> Furniture | None:
    """``piece`` at a random spot of ``region`` clear of ``taken`` and ``keepouts``, or None.

    The spot is appended to ``taken``.
    """
    sx, sy = piece.size_xy_m
    x0, y0, x1, y1 = _grow(region, -0.02)
    if x1 - x0 < sx or y1 - y0 < sy:
        return None
    for _ in range(_PLACE_TRIES):
        # (max: a piece as wide as the region, to the rounding, has one place across it)
        cx = _u(rng, x0 + sx / 2, max(x0 + sx / 2, x1 - sx / 2))
        cy = _u(rng, y0 + sy / 2, max(y0 + sy / 2, y1 - sy / 2))
        if rng.random() < piece.against_wall:
            side = int(rng.integers(4))
            if side == 0:
                cx = round(x0 + sx / 2, 3)
            elif side == 1:
                cx = round(x1 - sx / 2, 3)
            elif side == 2:
                cy = round(y0 + sy / 2, 3)
            else:
                cy = round(y1 - sy / 2, 3)
        rect = (cx - sx / 2, cy - sy / 2, cx + sx / 2, cy + sy / 2)
        if any(_overlap(_grow(rect, _ITEM_GAP_M), other) for other in taken):
            continue
        if any(_overlap(_grow(rect, CHECK_CLEARANCE_M), keepout) for keepout in keepouts):
            continue
        taken.append(rect)
        return piece.build((cx, cy))
    return None


def _furnish_room(
    rng: np.random.Generator, spec: _StyleSpec, region: Rect, ceiling_m: float, keepouts: list[Rect]
) -> list[Furniture]:
    """About one piece of furniture per 3 m^2 (3 to 8): first one to fly around, one to
    fly under, a table and a bench to fly over, then more from the style's mix."""
    x0, y0, x1, y1 = region
    count = int(np.clip(round((x1 - x0) * (y1 - y0) / 3.0), 3, 8))
    kinds = [kind for kind, _ in spec.clutter]
    weights = np.array([weight for _, weight in spec.clutter])
    first = [str(rng.choice(group)) for group in _HEIGHT_GROUPS]
    rest = [str(rng.choice(kinds, p=weights / weights.sum())) for _ in range(count - len(first))]
    taken: list[Rect] = []
    items = []
    for kind in first + rest:
        if kind == "bench":
            # It stands free, with room to fly over it from either long side.
            where = _grow(region, -BENCH_WALL_GAP_M)
            item = _place(rng, where, _bench(rng, spec, where), taken, keepouts)
        else:
            item = _place(rng, region, _MAKERS[kind](rng, spec, ceiling_m), taken, keepouts)
        if item is not None:
            items.append(item)
    return items


def _furnish_corridor(
    rng: np.random.Generator, spec: _StyleSpec, region: Rect, ceiling_m: float, keepouts: list[Rect]
) -> list[Furniture]:
    """Ducts hanging across the corridor (fly under) and low boxes against its walls."""
    x0, y0, x1, y1 = region
    lengthwise = x1 - x0 >= y1 - y0
    taken: list[Rect] = []
    items: list[Furniture] = []
    low, high = spec.ducts_per_leg
    for _ in range(int(rng.integers(low, high + 1))):
        depth_m, bottom_m = _u(rng, 0.3, 0.5), _u(rng, 1.7, 2.0)
        span_m = round((y1 - y0 if lengthwise else x1 - x0) - 0.04, 2)
        size_xy = (depth_m, span_m) if lengthwise else (span_m, depth_m)
        size = (*size_xy, round(ceiling_m - bottom_m, 2))
        color = _color(rng, spec.look)

        def duct(c: Vec2, size: tuple[float, float, float] = size, color: Rgba = color) -> Box:
            return Box((c[0], c[1], ceiling_m - size[2] / 2), size, color)

        item = _place(rng, region, _Piece(size_xy, 0.0, duct), taken, [])
        if item is not None:
            items.append(item)
    for _ in range(int(rng.integers(0, 3))):
        length_m, depth_m, h = _u(rng, 0.4, 1.0), _u(rng, 0.25, 0.4), _u(rng, 0.25, 0.45)
        size_xy = (length_m, depth_m) if lengthwise else (depth_m, length_m)
        color, texture = _surface(rng, spec.look, spec.look.furniture_kinds, 0.3)

        def low_box(
            c: Vec2,
            size: tuple[float, float, float] = (*size_xy, h),
            color: Rgba = color,
            texture: str | None = texture,
        ) -> Box:
            return Box((c[0], c[1], size[2] / 2), size, color, texture=texture)

        item = _place(rng, region, _Piece(size_xy, 1.0, low_box), taken, keepouts)
        if item is not None:
            items.append(item)
    return items
