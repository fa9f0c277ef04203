"""A user's lab brought in as models (configs/scenes/README.md, "Bringing a lab in"): its
flyable box from the geometry, caches keyed by file contents, a refusal when it is open,
its rooms and the episodes its geometry offers, its own floor kept out of the clearance
and the render."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from flight.sim_profile import DEFAULT_PROFILE, load_sim_profile
from flight.types import Pose
from planning.occupancy import OccupancyGrid
from sim import expert_maps
from sim.episode_sampler import draw_episodes
from sim.room_map import FoundRooms
from sim.scene_content import scene_dependencies, scene_sha256
from sim.scene_files import load_scene
from sim.truth_log import scene_entities
from sim.world import SimWorld

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "configs" / "scenes" / "examples"


@pytest.fixture
def lab(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A copy of the example lab (URDF and scene file) and a cache of its own."""
    monkeypatch.setenv("CF_NAV_CACHE", str(tmp_path / "cache"))
    for name in ("two_room_lab.urdf", "two_room_lab.yaml"):
        shutil.copy(EXAMPLE / name, tmp_path / name)
    return tmp_path / "two_room_lab.yaml"


def edit_urdf(scene_file: Path, link: str, old: str, new: str) -> None:
    """Replace ``old`` by ``new`` in the given link of the lab's URDF."""
    urdf = scene_file.with_suffix(".urdf")
    text = urdf.read_text()
    pattern = re.compile(rf'(<link name="{link}">.*?</link>)', re.S)
    edited = pattern.sub(lambda m: m[1].replace(old, new), text)
    assert edited != text
    urdf.write_text(edited)


def test_a_scene_of_one_urdf_gets_its_flyable_box_from_the_geometry(lab: Path) -> None:
    scene = load_scene(lab)
    assert not (scene.rooms or scene.walls or scene.ceiling)
    (x0, y0, z0), (x1, y1, z1) = scene.interior_bounds()
    assert (x0, y0, x1, y1) == pytest.approx((-0.1, -0.1, 6.1, 5.1), abs=0.01)  # outer faces
    assert z0 == pytest.approx(0.0, abs=0.01)  # the top of its floor slab
    assert z1 == pytest.approx(2.5, abs=0.01)  # the underside of its ceiling, not its top


def test_editing_a_file_the_scene_names_changes_its_key_and_its_maps(lab: Path) -> None:
    scene = load_scene(lab)
    assert scene_dependencies(scene) == [lab.with_suffix(".urdf")]
    key, grid = scene_sha256(scene), expert_maps.obstacle_grid(scene)
    crate = np.array([[1.5, 3.5, 0.4]])
    assert grid.is_occupied(crate).all()
    edit_urdf(lab, "crate", "1.5 3.5 0.4", "4.5 3.5 0.4")  # the crate moves, the path stays
    moved = load_scene(lab)
    assert moved == scene and scene_sha256(moved) != key
    assert not expert_maps.obstacle_grid(moved).is_occupied(crate).any()


def test_a_mesh_a_urdf_names_and_its_material_count_in_the_key(tmp_path: Path) -> None:
    (tmp_path / "crate.obj").write_text("mtllib crate.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "crate.mtl").write_text("newmtl wood\nmap_Kd -s 2 2 1 wood.png\n")
    (tmp_path / "wood.png").write_bytes(b"first")
    (tmp_path / "lab.urdf").write_text(
        '<robot name="r"><link name="a"><visual><geometry>'
        '<mesh filename="package://crate.obj"/></geometry></visual></link></robot>'
    )
    (tmp_path / "lab.yaml").write_text(
        "version: 1\nname: lab\nbounds_m: [[0, 0, 0], [2, 2, 2]]\n"
        "assets:\n  - {path: lab.urdf, position_m: [0, 0, 0]}\n"
    )
    scene = load_scene(tmp_path / "lab.yaml")
    names = [path.name for path in scene_dependencies(scene)]
    assert names == ["lab.urdf", "crate.obj", "crate.mtl", "wood.png"]
    key = scene_sha256(scene)
    (tmp_path / "wood.png").write_bytes(b"second")
    assert scene_sha256(scene) != key


def test_a_model_open_on_one_side_is_refused_naming_where(lab: Path) -> None:
    urdf = lab.with_suffix(".urdf")
    text = re.sub(r'  <link name="wall_east">.*?</link>\n', "", urdf.read_text(), flags=re.S)
    urdf.write_text(re.sub(r'  <joint name="wall_east_fixed".*?</joint>\n', "", text))
    profile = load_sim_profile(DEFAULT_PROFILE)
    with pytest.raises(ValueError, match=r"open to the void") as refused:
        expert_maps.profile_maps(profile, load_scene(lab))
    x = float(re.search(r"at \(([-\d.]+),", str(refused.value))[1])  # type: ignore[index]
    assert x > 6.0  # on the east side, where the wall is missing


def test_the_sampler_draws_what_the_geometry_offers_and_says_what_it_cannot(
    lab: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    profile = load_sim_profile(DEFAULT_PROFILE)
    episodes = draw_episodes(profile, [str(lab)], 8, 0)
    # Over the crate or the bench, found in the voxels; through the door of the partition,
    # between the two rooms found in the free space.
    assert {episode.category for episode in episodes} == {"corner", "over", "doorway"}
    through = [e for e in episodes if e.category == "doorway"]
    assert all((e.start_m[0] - 3.0) * (e.goal_m[0] - 3.0) < 0 for e in through)
    assert "scene two_room_lab: no under episodes" in capsys.readouterr().err


def room_grid(partition_top_m: float) -> OccupancyGrid:
    """Planning voxels of a 6 m x 4 m floor split at x = 3 m by a partition (up to
    ``partition_top_m``) with a 0.6 m gap at y = 1.7-2.3 m; outer walls all round."""
    resolution = 0.05
    shape = (121, 81, 50)
    occupied = np.zeros(shape, dtype=bool)
    occupied[[0, -1], :, :] = occupied[:, [0, -1], :] = True
    door = slice(round(1.7 / resolution), round(2.3 / resolution))
    top = round(partition_top_m / resolution)
    occupied[60, :, :top] = True
    occupied[60, door, :top] = False
    return OccupancyGrid(np.zeros(3), resolution, occupied)


def test_rooms_are_found_where_a_narrow_passage_parts_the_free_space() -> None:
    rooms = FoundRooms(room_grid(2.4))
    assert len(rooms.names) == 2 and rooms.has_doorways()
    west, east = rooms.room_of((1.0, 1.0, 1.0)), rooms.room_of((5.0, 3.0, 1.0))
    assert west != east and None not in (west, east)
    line = np.linspace((1.0, 2.0, 1.0), (5.0, 2.0, 1.0), 80)  # through the gap
    assert rooms.through_doorway(line)
    assert not rooms.through_doorway(np.linspace((1.0, 1.0, 1.0), (2.0, 3.0, 1.0), 20))


def test_over_a_low_partition_is_one_room_and_no_doorway() -> None:
    rooms = FoundRooms(room_grid(0.4))  # below the flying band: the floor plan is one room
    assert len(rooms.names) == 1 and not rooms.has_doorways()


def test_the_clearance_leaves_the_models_floor_out(lab: Path) -> None:
    profile = load_sim_profile(DEFAULT_PROFILE)
    with SimWorld(profile, load_scene(lab), (1.0, 1.0, 0.3)) as world:
        clearance_m = world.clearance_m()
    assert clearance_m is not None and clearance_m > 0.6  # the walls, 1 m away; the floor is 0.3


@pytest.mark.parametrize("visible", [True, False])
def test_a_hidden_ground_plane_does_not_show_through_the_models_floor(
    lab: Path, visible: bool
) -> None:
    text = lab.read_text().replace("visible: false", f"visible: {str(visible).lower()}")
    lab.write_text(text.replace("floor:\n", "floor:\n  color_rgba: [1.0, 0.0, 0.0, 1.0]\n"))
    profile = load_sim_profile(DEFAULT_PROFILE)
    with SimWorld(profile, load_scene(lab), (4.5, 3.5, 1.5)) as world:
        down = p.getQuaternionFromEuler((0.0, np.pi / 2, 0.0))  # the camera looks down
        rgb, _ = world.camera.render(Pose(0.0, np.array([4.5, 3.5, 1.5]), np.array(down)))
    red = (rgb[..., 0] > 200) & (rgb[..., 1] < 60)
    assert red.any() == visible  # the red plane shows through the coplanar floor only if shown


def test_the_flight_log_shows_the_models_parts(lab: Path, tmp_path: Path) -> None:
    profile = load_sim_profile(DEFAULT_PROFILE)
    with SimWorld(profile, load_scene(lab), (1.0, 1.0, 1.0)) as world:
        boxes = world.model_boxes_m()
        entities = scene_entities(world.scene, boxes)
    assert len(boxes) == 11  # the lab's links: floor, walls, partition, lintel, ceiling...
    cubes = entities["obstacles"]["cubes"]
    assert len(cubes) == 11 and max(c["size"]["x"] for c in cubes) == pytest.approx(6.2, abs=0.01)
