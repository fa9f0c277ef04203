"""The procedural scene generator and the named scene sets it writes."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
from scene_looks import colors, texture_kinds
from scipy import ndimage

from flight.camera_config import CameraConfig
from flight.types import Pose
from sim.camera import SimCamera
from sim.scene import Scene
from sim.scene_build import build_scene
from sim.scene_files import SCENE_SETS, SCENES_DIR, load_scene
from sim.scene_gen import (
    SET_PARAMS,
    STYLES,
    VARIED_KINDS,
    generate_scene,
    generated_yaml,
    named_scene_params,
)
from sim.scene_gen_wild import WILD_TEXTURE_KINDS
from sim.textures import TEXTURE_KINDS

NAMED = [name for names in SCENE_SETS.values() for name in names]
DRONE_RADIUS_M = 0.07
MARGIN_M = 0.3
FLY_HEIGHT_M = 1.0
CELL_M = 0.1


class Built:
    """A scene built in its own DIRECT client with a ground plane."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.client = p.connect(p.DIRECT)
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=self.client)
        self.floor_id = p.createMultiBody(0.0, plane, physicsClientId=self.client)
        self.body_ids = build_scene(self.client, scene, self.floor_id)

    def close(self) -> None:
        p.disconnect(self.client)


@pytest.fixture(scope="module", params=NAMED)
def named(request: pytest.FixtureRequest) -> Iterator[Built]:
    built = Built(load_scene(request.param))
    yield built
    built.close()


def free_grid(built: Built) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cell centres (xs, ys) and which cells a drone with margins can hover in at 1.0 m.

    A cell is blocked where any built body's bounding box overlaps the box of half-size
    drone radius + margin around the drone (conservative: bounding boxes, not shapes).
    """
    (x0, y0, _), (x1, y1, _) = built.scene.interior_bounds()
    xs, ys = np.arange(x0 + CELL_M / 2, x1, CELL_M), np.arange(y0 + CELL_M / 2, y1, CELL_M)
    r, z = DRONE_RADIUS_M + MARGIN_M, FLY_HEIGHT_M
    free = np.ones((len(xs), len(ys)), dtype=bool)
    for i, x in enumerate(xs):
        for j, y in enumerate(ys):
            hits = p.getOverlappingObjects(
                (x - r, y - r, z - r), (x + r, y + r, z + r), physicsClientId=built.client
            )
            free[i, j] = not any(body != built.floor_id for body, _ in hits or ())
    return xs, ys, free


def test_same_seed_same_scene_and_other_seeds_differ() -> None:
    for style in ("train", "novel"):
        scene = generate_scene(5, style)
        assert scene == generate_scene(5, style)
        assert generated_yaml(5, style) == generated_yaml(5, style)
        assert scene.walls != generate_scene(6, style).walls
    assert generate_scene(5, "train").rooms != generate_scene(5, "novel").rooms
    with pytest.raises(ValueError, match="unknown style"):
        generate_scene(1, "test")  # type: ignore[arg-type]


@pytest.mark.parametrize("style", ["train", "novel"])
def test_generated_scenes_have_indoor_proportions(style: str) -> None:
    for seed in range(12):
        scene = generate_scene(seed, style)  # type: ignore[arg-type]
        (x0, y0, z0), (x1, y1, z1) = scene.interior_bounds()
        assert 2.4 <= z1 <= 3.0 and z0 == 0.0
        assert 7.5 <= max(x1 - x0, y1 - y0) <= 12.0 and 5.5 <= min(x1 - x0, y1 - y0) <= 10.0
        rooms = [room for room in scene.rooms if room.kind == "room"]
        assert 2 <= len(rooms) <= 4
        for room in rooms:
            size = np.subtract(room.max_xy_m, room.min_xy_m)
            assert size.min() >= 2.8 and size.max() <= 6.0, (seed, room)
        doors = scene.doorways()
        assert len(doors) >= len(rooms)
        assert all(1.0 <= d.width_m <= 1.2 and 2.0 <= d.height_m <= 2.2 for d in doors)
        # An L-shaped corridor: a leg along x and a leg along y that touch.
        legs = [room for room in scene.rooms if room.kind == "corridor"]
        along_x = [leg for leg in legs if np.ptp([leg.min_xy_m[0], leg.max_xy_m[0]]) > 3.0]
        along_y = [leg for leg in legs if np.ptp([leg.min_xy_m[1], leg.max_xy_m[1]]) > 3.0]
        assert along_x and along_y
        # Clutter at several heights: something to fly over, under and around.
        assert scene.tables and scene.pillars + scene.poles
        assert scene.shelves or any(b.center_m[2] - b.size_m[2] / 2 > 1.5 for b in scene.boxes)


def test_every_room_is_reachable_through_the_doorways(named: Built) -> None:
    xs, ys, free = free_grid(named)
    labels, _ = ndimage.label(free)
    door_labels = set()
    for door in named.scene.doorways():
        i = int(np.argmin(np.abs(xs - door.center_xy_m[0])))
        j = int(np.argmin(np.abs(ys - door.center_xy_m[1])))
        door_labels.add(labels[i, j])
    assert len(door_labels) == 1 and 0 not in door_labels, "doorways not connected"
    (component,) = door_labels
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    for room in named.scene.rooms:
        inside = (
            (gx >= room.min_xy_m[0])
            & (gx <= room.max_xy_m[0])
            & (gy >= room.min_xy_m[1])
            & (gy <= room.max_xy_m[1])
            & free
        )
        reached = (labels[inside] == component).mean()
        assert reached > 0.5, f"{room.name}: only {reached:.0%} of the free space reachable"


def test_doorways_are_clear_of_clutter(named: Built) -> None:
    for door in named.scene.doorways():
        (cx, cy), (nx, ny) = door.center_xy_m, door.normal_xy
        reach_m = door.wall_thickness_m / 2 + 1.0
        for height_m in (0.3, FLY_HEIGHT_M, door.height_m - 0.2):
            start = (cx - nx * reach_m, cy - ny * reach_m, height_m)
            end = (cx + nx * reach_m, cy + ny * reach_m, height_m)
            hit = p.rayTest(start, end, physicsClientId=named.client)[0]
            assert hit[0] == -1, f"doorway at {door.center_xy_m} blocked at {height_m} m"


def test_committed_named_scenes_match_the_generator() -> None:
    for name in [name for set_name in SET_PARAMS for name in SCENE_SETS[set_name]]:
        seed, style = named_scene_params(name)
        committed = (SCENES_DIR / f"{name}.yaml").read_text()
        assert committed == generated_yaml(seed, style, name), "run python -m tools.make_scenes"
        assert load_scene(name) == generate_scene(seed, style, name)
        assert style == next(set_name for set_name, names in SCENE_SETS.items() if name in names)


def test_the_novel_scene_shares_no_texture_kind_or_colour_with_train() -> None:
    train = [load_scene(name) for name in SCENE_SETS["train"]]
    novel = [load_scene(name) for name in SCENE_SETS["novel"]]
    train_kinds = set().union(*(texture_kinds(scene) for scene in train))
    novel_kinds = set().union(*(texture_kinds(scene) for scene in novel))
    assert novel_kinds and train_kinds and not novel_kinds & train_kinds
    train_palette = {c for kind in train_kinds for c in TEXTURE_KINDS[kind].palette}
    novel_palette = {c for kind in novel_kinds for c in TEXTURE_KINDS[kind].palette}
    assert not train_palette & novel_palette
    train_colors = set().union(*(colors(scene) for scene in train))
    assert not train_colors & set().union(*(colors(scene) for scene in novel))

    # Another layout template, not just another seed: train's rooms stand in one row,
    # novel's in two.
    def rows(scene: Scene) -> int:
        return len({room.min_xy_m[1] for room in scene.rooms if room.kind == "room"})

    assert {rows(scene) for scene in train} == {1} and {rows(scene) for scene in novel} == {2}


def camera_at(built: Built, position: np.ndarray, pitch_rad: float = 0.0) -> SimCamera:
    """The default camera at ``position``, nose pitched up by ``pitch_rad``."""
    quat = np.array(p.getQuaternionFromEuler((0.0, -pitch_rad, 0.7)))
    pose = Pose(0.0, position, quat)
    return SimCamera(built.client, CameraConfig(), lambda: pose, lambda: 0.0)


def test_camera_images_are_not_blank_and_show_the_ceiling(named: Built) -> None:
    background = np.array([255, 255, 255])
    for room in named.scene.rooms:
        centre = np.array([*np.add(room.min_xy_m, room.max_xy_m) / 2, FLY_HEIGHT_M])
        rgb = camera_at(named, centre).latest().rgb
        assert rgb.std() > 8.0, room.name
        up = camera_at(named, centre, pitch_rad=1.4).latest().rgb
        assert (up == background).all(axis=2).mean() < 0.01, room.name
    # Without the ceiling slab the same view up shows the empty background.
    open_top = Built(Scene(named.scene.name, walls=named.scene.walls, rooms=named.scene.rooms))
    room = named.scene.rooms[0]
    centre = np.array([*np.add(room.min_xy_m, room.max_xy_m) / 2, FLY_HEIGHT_M])
    up = camera_at(open_top, centre, pitch_rad=1.4).latest().rgb
    open_top.close()
    assert (up == background).all(axis=2).mean() > 0.5


def test_make_scenes_writes_extra_train_scenes_from_their_seeds(tmp_path: Path) -> None:
    from tools import make_scenes

    assert make_scenes.main(["--extra", "4", "5", "--out", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["extra_4.yaml", "extra_5.yaml"]
    assert (tmp_path / "extra_5.yaml").read_text() == generated_yaml(105, "train", "extra_5")
    with pytest.raises(SystemExit) as refused:
        make_scenes.main(["--extra", "2", "5", "--out", str(tmp_path)])  # 100-103: the train set
    assert refused.value.code == 2


def test_make_scenes_writes_enfilade_scenes_whose_inner_rooms_open_into_a_neighbour(
    tmp_path: Path,
) -> None:
    from tools import make_scenes

    assert (
        make_scenes.main(["--extra", "20", "20", "--style", "enfilade", "--out", str(tmp_path)])
        == 0
    )
    assert (tmp_path / "enfilade_20.yaml").read_text() == generated_yaml(
        120, "enfilade", "enfilade_20"
    )
    assert load_scene(tmp_path / "enfilade_20.yaml").name == "enfilade_20"
    with pytest.raises(SystemExit) as refused:
        make_scenes.main(["--extra", "20", "20", "--style", "novel", "--out", str(tmp_path)])
    assert refused.value.code == 2


@pytest.mark.parametrize("seed", range(40))
def test_an_enfilade_layout_has_inner_rooms_reached_through_outer_ones(seed: int) -> None:
    layout = STYLES["enfilade"].layout(np.random.default_rng(seed))
    rooms = {cell.name for cell in layout.cells if cell.kind == "room"}
    outer = {a for pair in layout.doors for a in pair if a in rooms and set(pair) - rooms}
    assert outer and outer != rooms  # some rooms have no corridor door, some do
    reached, frontier = set(outer), list(outer)
    while frontier:
        room = frontier.pop()
        for pair in layout.doors:
            if room in pair:
                other = pair[1] if pair[0] == room else pair[0]
                if other in rooms and other not in reached:
                    reached.add(other)
                    frontier.append(other)
    assert reached == rooms


def test_varied_scenes_each_draw_their_own_style_from_training_kinds_only() -> None:
    scenes = [generate_scene(seed, "varied") for seed in range(30)]
    assert scenes[4] == generate_scene(4, "varied")
    kinds = set().union(*(texture_kinds(scene) for scene in scenes))
    assert kinds <= set(VARIED_KINDS) and len(kinds) >= 6
    held_out = {k for n in ("floor_kinds", "wall_kinds") for k in getattr(STYLES["novel"].look, n)}
    assert not set(VARIED_KINDS) & (held_out | set(WILD_TEXTURE_KINDS))
    thickness = {round(scene.walls[0].thickness_m, 2) for scene in scenes}
    ceilings = [scene.ceiling.height_m for scene in scenes if scene.ceiling]
    assert len(thickness) >= 10 and max(ceilings) - min(ceilings) > 0.5
    palettes = [colors(scene) for scene in scenes[:5]]
    assert all(not a & b for a, b in itertools.combinations(palettes, 2))  # drawn, not shared
    rooms = [sum(room.kind == "room" for room in scene.rooms) for scene in scenes]
    corridors = [sum(room.kind == "corridor" for room in scene.rooms) for scene in scenes]
    assert min(rooms) == 2 and max(rooms) >= 5 and set(corridors) == {0, 1}
    for scene in scenes:  # every layout passable, with something at every height
        assert scene.tables and scene.pillars + scene.poles
        assert len(scene.doorways()) >= sum(room.kind == "room" for room in scene.rooms) - 1


@pytest.mark.parametrize("seed", range(40))
def test_a_varied_layout_joins_every_cell_through_its_doors(seed: int) -> None:
    layout = STYLES["varied"].layout(np.random.default_rng(seed))
    cells = {cell.name for cell in layout.cells}
    reached, frontier = {layout.cells[0].name}, [layout.cells[0].name]
    while frontier:
        cell = frontier.pop()
        for pair in layout.doors:
            if cell in pair:
                other = pair[1] if pair[0] == cell else pair[0]
                if other not in reached:
                    reached.add(other)
                    frontier.append(other)
    assert reached == cells


def test_make_scenes_writes_varied_scenes_and_a_recipe_names_them(tmp_path: Path) -> None:
    from tools import make_scenes
    from tools.pipeline_recipe import ScenesStage

    argv = ["--extra", "30", "31", "--style", "varied", "--out", str(tmp_path)]
    assert make_scenes.main(argv) == 0
    stage = ScenesStage(name="s", kind="scenes", extra=(30, 31), style="varied")
    assert sorted(stage.products(tmp_path)) == sorted(tmp_path.iterdir())
    assert (tmp_path / "varied_31.yaml").read_text() == generated_yaml(131, "varied", "varied_31")
