"""The scene format: strict loading, each element's built geometry, paths and textures."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from flight.config import ConfigError
from sim.scene import Asset, Box, Ceiling, Doorway, Pillar, Pole, Scene, Shelf, Table, Wall
from sim.scene_build import build_scene
from sim.scene_files import SCENES_DIR, load_scene, scene_names, scene_set, scene_to_yaml
from sim.textures import TEXTURE_KINDS, procedural_texture_file, render_texture

TOL_M = 1e-6


@pytest.fixture
def client() -> Iterator[tuple[int, int]]:
    """A bare DIRECT client with a ground plane: (client, floor id)."""
    client = p.connect(p.DIRECT)
    plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
    floor_id = p.createMultiBody(0.0, plane, physicsClientId=client)
    yield client, floor_id
    p.disconnect(client)


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("CF_NAV_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache" / "textures"


def ray_hit(client: int, start: tuple, end: tuple) -> tuple[int, float]:
    """Body id hit (-1 for none) and the hit fraction."""
    hit = p.rayTest(start, end, physicsClientId=client)[0]
    return hit[0], hit[2]


def aabbs(client: int, body: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """AABBs of the base and every link of a body."""
    links = range(-1, p.getNumJoints(body, physicsClientId=client))
    return [tuple(np.array(v) for v in p.getAABB(body, i, physicsClientId=client)) for i in links]


def write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("version: 1\nname: t\n" + text)
    return path


def test_table_top_legs_and_the_space_under_it(client: tuple[int, int]) -> None:
    c, floor = client
    table = Table((1.0, 2.0), (1.2, 0.6, 0.75), top_thickness_m=0.04, yaw_deg=90.0)
    bodies = build_scene(c, Scene("t", tables=(table,)), floor)
    top, *legs = [box for body in bodies for box in aabbs(c, body)]
    np.testing.assert_allclose(top[0], (0.7, 1.4, 0.71), atol=TOL_M)
    np.testing.assert_allclose(top[1], (1.3, 2.6, 0.75), atol=TOL_M)
    assert len(legs) == 4
    for low, high in legs:
        assert (low[2], high[2]) == pytest.approx((0.0, 0.71), abs=TOL_M)
    # Under the top between the legs is free; the top itself is hit from above.
    assert ray_hit(c, (0.5, 2.0, 0.4), (1.5, 2.0, 0.4))[0] == -1
    body_hit, fraction = ray_hit(c, (1.0, 2.0, 2.0), (1.0, 2.0, 0.0))
    assert body_hit == bodies[0] and 2.0 * (1 - fraction) == pytest.approx(0.75)


def test_doorway_is_a_gap_with_a_lintel(client: tuple[int, int]) -> None:
    c, floor = client
    wall = Wall((0.0, 0.0), (4.0, 0.0), 2.5, 0.1, doorways=(Doorway(1.5, 1.0, 2.0),))
    scene = Scene("t", walls=(wall,))
    left, lintel, right = build_scene(c, scene, floor)  # one body per part
    assert len(wall.primitives()) == 3  # left of the gap, lintel, right of the gap
    assert ray_hit(c, (1.5, -1.0, 1.0), (1.5, 1.0, 1.0))[0] == -1  # through the door centre
    assert ray_hit(c, (1.05, -1.0, 1.0), (1.05, 1.0, 1.0))[0] == -1  # just inside the jamb
    assert ray_hit(c, (3.0, -1.0, 1.0), (3.0, 1.0, 1.0))[0] == right  # beside the door
    assert ray_hit(c, (0.9, -1.0, 1.0), (0.9, 1.0, 1.0))[0] == left
    assert ray_hit(c, (1.5, -1.0, 2.2), (1.5, 1.0, 2.2))[0] == lintel
    (door,) = scene.doorways()
    assert door.center_xy_m == pytest.approx((1.5, 0.0))
    assert door.normal_xy == pytest.approx((0.0, 1.0))
    assert (door.width_m, door.height_m, door.wall_thickness_m) == (1.0, 2.0, 0.1)
    assert door.contains((1.6, 0.1, 1.0)) and not door.contains((1.6, 0.5, 1.0))
    assert not door.contains((2.1, 0.0, 1.0)) and not door.contains((1.5, 0.0, 2.05))


def test_walls_close_their_corners_and_turn_with_the_segment(client: tuple[int, int]) -> None:
    c, floor = client
    diagonal = Wall((0.0, 0.0), (3.0, 3.0), 2.0, 0.2)
    (box,) = diagonal.primitives()
    assert isinstance(box, Box) and box.yaw_deg == pytest.approx(45.0)
    assert box.size_m == pytest.approx((math.hypot(3, 3) + 0.2, 0.2, 2.0))
    (body,) = build_scene(c, Scene("t", walls=(diagonal,)), floor)
    assert ray_hit(c, (2.0, 1.0, 1.0), (1.0, 2.0, 1.0))[0] == body
    corner = Scene(
        "t",
        walls=(Wall((0.0, 0.0), (2.0, 0.0), 2.0, 0.2), Wall((2.0, 0.0), (2.0, 2.0), 2.0, 0.2)),
    )
    low, high = np.array([s.aabb() for s in corner.obstacles()]).transpose(1, 0, 2)
    assert high[:, 0].max() == pytest.approx(2.1) and low[:, 1].min() == pytest.approx(-0.1)


def test_shelf_pillar_pole_box_and_ceiling_extents(client: tuple[int, int]) -> None:
    c, floor = client
    walls = tuple(
        Wall(a, b, 2.6, 0.1)
        for a, b in [((0, 0), (6, 0)), ((6, 0), (6, 5)), ((6, 5), (0, 5)), ((0, 5), (0, 0))]
    )
    scene = Scene(
        "t",
        ceiling=Ceiling(2.6, 0.1),
        walls=walls,
        boxes=(Box((4.0, 1.0, 0.3), (0.6, 0.4, 0.6), yaw_deg=90.0),),
        shelves=(Shelf((3.0, 3.0), (1.6, 0.5, 1.6), slab_thickness_m=0.05, supports="posts"),),
        pillars=(Pillar((1.0, 1.0), 0.2, 2.6),),
        poles=(Pole((1.0, 4.0), 1.8, 0.015, arm_count=4, arm_length_m=0.25),),
    )
    ids = build_scene(c, scene, floor)  # one body per part: 4 walls, box, shelf 5, pillar, pole 5
    assert len(ids) == 4 + 1 + 5 + 1 + 5 + 1
    box_id, shelf_ids, pillar_id, pole_ids, ceiling_id = (
        ids[4],
        ids[5:10],
        ids[10],
        ids[11:16],
        ids[16],
    )
    assert scene.interior_bounds() == ((0.05, 0.05, 0.0), (5.95, 4.95, 2.6))
    low, high = p.getAABB(ceiling_id, physicsClientId=c)
    assert low == pytest.approx((-0.05, -0.05, 2.6)) and high == pytest.approx((6.05, 5.05, 2.7))
    assert ray_hit(c, (3.0, 2.0, 1.0), (3.0, 2.0, 3.0))[0] == ceiling_id
    low, high = p.getAABB(box_id, physicsClientId=c)
    assert low == pytest.approx((3.8, 0.7, 0.0)) and high == pytest.approx((4.2, 1.3, 0.6))
    # The shelf: free under the slab, the slab 1.55 m up, four posts.
    body_hit, fraction = ray_hit(c, (3.0, 3.0, 0.0), (3.0, 3.0, 2.0))
    assert body_hit in shelf_ids and 2.0 * fraction == pytest.approx(1.55)
    assert ray_hit(c, (2.0, 3.0, 1.0), (4.0, 3.0, 1.0))[0] == -1  # between the posts
    low, high = p.getAABB(pillar_id, physicsClientId=c)
    assert low == pytest.approx((0.8, 0.8, 0.0)) and high == pytest.approx((1.2, 1.2, 2.6))
    # The pole is thin but solid, and its arms stick out at 1.65 m.
    assert ray_hit(c, (0.5, 4.0, 1.0), (1.5, 4.0, 1.0))[0] == pole_ids[0]
    assert ray_hit(c, (0.5, 4.005, 1.0), (1.5, 4.005, 1.0))[0] == pole_ids[0]
    assert ray_hit(c, (0.5, 4.05, 1.0), (1.5, 4.05, 1.0))[0] == -1
    assert ray_hit(c, (1.2, 3.0, 1.65), (1.2, 5.0, 1.65))[0] in pole_ids[1:]
    assert len(scene.obstacles()) == 4 + 1 + 1 + 5 + 1 + 5


def test_closest_points_reach_every_part_of_a_multi_part_element(client: tuple[int, int]) -> None:
    c, floor = client
    parts = build_scene(c, Scene("t", tables=(Table((0.0, 0.0), (1.0, 1.0, 0.75)),)), floor)
    probe = p.createMultiBody(
        0.0,
        p.createCollisionShape(p.GEOM_SPHERE, radius=0.05, physicsClientId=c),
        basePosition=(0.7, 0.475, 0.3),
        physicsClientId=c,
    )
    distances = [
        pt[8] for part in parts for pt in p.getClosestPoints(probe, part, 2.0, physicsClientId=c)
    ]
    assert min(distances) == pytest.approx(0.7 - 0.5 - 0.05, abs=1e-6)  # to a leg


@pytest.mark.parametrize(
    ("text", "key", "message"),
    [
        ("tables: [{center_xy_m: [0, 0], size_m: [1, 1, 1], colour: [1, 0, 0, 1]}]\n",
         "tables[0].colour", "unknown key"),
        ("boxes: [{center_m: [0, 0, 0], size_m: [1, -1, 1]}]\n", "boxes[0]", "positive"),
        ("walls: [{start_xy_m: [0, 0], end_xy_m: [2, 0], height_m: 2.5,"
         " doorways: [{offset_m: 1.8}]}]\n", "walls[0]", "past the wall's end"),
        ("walls: [{start_xy_m: [0, 0], end_xy_m: [2, 0], height_m: 2,"
         " doorways: [{offset_m: 1, height_m: 2.5}]}]\n", "walls[0]", "higher than the wall"),
        ("floor: {texture: 'procedural:marble:1'}\n", "floor", "unknown texture kind"),
        ("floor: {color_rgba: [2, 0, 0, 1]}\n", "floor", "[0, 1]"),
        ("shelves: [{center_xy_m: [0, 0], size_m: [1, 1, 1], supports: legs}]\n",
         "shelves[0].supports", "must be one of"),
        ("pillars: [{center_xy_m: [0, 0], radius_m: 0.1}]\n", "pillars[0].height_m", "missing"),
        ("ceiling: {height_m: 2.5}\n", "<root>", "needs walls, rooms or bounds_m"),
        ("rooms: [{name: a, min_xy_m: [0, 0], max_xy_m: [1, 1]},"
         " {name: a, min_xy_m: [1, 0], max_xy_m: [2, 1]}]\n", "<root>", "unique"),
        ("assets: [{path: model.stl, position_m: [0, 0, 0]}]\n", "assets[0]", ".urdf or .obj"),
        ("assets: [{path: missing.urdf, position_m: [0, 0, 0]}]\n", "assets[0].path",
         "file not found"),
        ("walls: [{start_xy_m: [0, 0], end_xy_m: [1, 0], height_m: 2, texture: nope.png}]\n",
         "walls[0].texture", "file not found"),
    ],
)  # fmt: skip
def test_bad_scene_files_name_the_file_and_key(
    tmp_path: Path, text: str, key: str, message: str
) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as error:
        load_scene(path)
    assert str(path) in str(error.value)
    assert f"'{key}'" in str(error.value)
    assert message in str(error.value)


def test_version_must_be_1(tmp_path: Path) -> None:
    path = tmp_path / "v.yaml"
    path.write_text("version: 2\nname: t\n")
    with pytest.raises(ConfigError, match="'version' must be 1"):
        load_scene(path)


def test_asset_paths_resolve_from_pybullet_data_and_the_scene_file(
    tmp_path: Path, client: tuple[int, int], cache: Path
) -> None:
    c, floor = client
    models = tmp_path / "models"
    models.mkdir()
    corners = [(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (0.0, 1.0)]
    faces = [(1, 2, 4, 3), (5, 7, 8, 6), (1, 5, 6, 2), (3, 4, 8, 7), (1, 3, 7, 5), (2, 6, 8, 4)]
    (models / "cube.obj").write_text(
        "".join(f"v {x} {y} {z}\n" for x, y, z in corners)
        + "".join("f " + " ".join(map(str, face)) + "\n" for face in faces)
    )
    (models / "stripes.png").write_bytes(procedural_texture_file("procedural:wood:1").read_bytes())
    path = write(
        tmp_path,
        "assets:\n"
        "  - {path: 'pybullet_data:table/table.urdf', position_m: [3, 0, 0], yaw_deg: 90}\n"
        "  - {path: ../models/cube.obj, position_m: [0, 3, 0], scale: 0.5,"
        " texture: ../models/stripes.png, color_rgba: [1, 1, 1, 1]}\n",
        name="scenes/s.yaml",
    )
    scene = load_scene(path)
    table, cube = scene.assets
    assert table.path == "pybullet_data:table/table.urdf"
    assert Path(cube.path).resolve() == models / "cube.obj"
    assert Path(cube.texture or "").resolve() == models / "stripes.png"
    table_id, cube_id = build_scene(c, scene, floor)
    low, high = p.getAABB(cube_id, physicsClientId=c)
    assert low == pytest.approx((-0.25, 2.75, 0.0), abs=0.05)
    assert high == pytest.approx((0.25, 3.25, 0.5), abs=0.05)
    assert ray_hit(c, (3.0, 0.0, 2.0), (3.0, 0.0, 0.01))[0] == table_id


def test_missing_asset_in_a_built_scene_is_a_clear_error(client: tuple[int, int]) -> None:
    c, floor = client
    scene = Scene("t", assets=(Asset("pybullet_data:nope.urdf", (0.0, 0.0, 0.0)),))
    with pytest.raises(FileNotFoundError, match=r"nope\.urdf"):
        build_scene(c, scene, floor)


def test_names_paths_sets_and_the_shipped_scenes() -> None:
    assert scene_set("train") == ["train_0", "train_1", "train_2", "train_3"]
    assert scene_set("novel") == ["novel_0"]
    with pytest.raises(ConfigError, match="unknown scene set 'test'"):
        scene_set("test")
    assert scene_names("novel") == ["novel_0"] and scene_names("room") == ["room"]
    assert load_scene("room") == load_scene(SCENES_DIR / "room.yaml")
    assert load_scene(str(SCENES_DIR / "empty.yaml")).obstacles() == ()
    room = load_scene("room")
    assert room.interior_bounds() == ((-1.5, -2.5, 0.0), (4.5, 3.5, 2.7))
    assert room.room_of((0.0, 0.0, 1.0)) == "lab" and room.room_of((9.0, 0.0)) is None
    with pytest.raises(ValueError, match="unbounded"):
        load_scene("empty").interior_bounds()


def test_scene_yaml_round_trips(tmp_path: Path) -> None:
    scene = Scene(
        "t",
        ceiling=Ceiling(2.5, texture="procedural:noise:3"),
        walls=(Wall((0.0, 0.0), (4.0, 0.0), 2.5, doorways=(Doorway(2.0, 1.1),)),),
        tables=(Table((1.0, 1.0), (1.2, 0.7, 0.74), yaw_deg=30.0),),
        poles=(Pole((2.0, 2.0), 1.7, arm_count=3),),
    )
    path = tmp_path / "t.yaml"
    path.write_text(scene_to_yaml(scene, "a comment"))
    assert path.read_text().startswith("# a comment\nversion: 1\n")
    assert load_scene(path) == scene


def test_procedural_textures_are_seeded_cached_and_outside_the_repo(cache: Path) -> None:
    for kind in TEXTURE_KINDS:
        image = render_texture(kind, 5)
        assert image.shape == (256, 256, 3) and image.dtype == np.uint8
        assert image.std() > 5.0, kind
        assert np.array_equal(image, render_texture(kind, 5))
        assert not np.array_equal(image, render_texture(kind, 6))
    first = procedural_texture_file("procedural:tiles:42")
    assert first.parent == cache and first.name.startswith("tiles-42")
    assert procedural_texture_file("procedural:tiles:42").read_bytes() == first.read_bytes()
    with pytest.raises(ValueError, match="procedural:<kind>:<seed>"):
        procedural_texture_file("procedural:tiles")


def test_a_texture_shows_in_the_render(client: tuple[int, int], cache: Path) -> None:
    c, floor = client
    wall = Wall((2.0, -3.0), (2.0, 3.0), 3.0, color_rgba=(1.0, 1.0, 1.0, 1.0))
    view = p.computeViewMatrix((0.0, 0.0, 1.0), (1.0, 0.0, 1.0), (0.0, 0.0, 1.0))
    projection = p.computeProjectionMatrixFOV(60.0, 1.0, 0.02, 30.0)

    def render(scene: Scene) -> np.ndarray:
        body_ids = build_scene(c, scene, floor)
        _, _, rgba, _, _ = p.getCameraImage(
            64, 64, view, projection, renderer=p.ER_TINY_RENDERER, physicsClientId=c
        )
        for body in body_ids:
            p.removeBody(body, physicsClientId=c)
        return np.asarray(rgba, dtype=np.uint8).reshape(64, 64, 4)[16:48, 16:48, :3]

    plain = render(Scene("t", walls=(wall,)))
    textured = render(
        Scene("t", walls=(dataclasses.replace(wall, texture="procedural:checker:1"),))
    )
    assert plain.std() < 2.0 < 20.0 < textured.std()
