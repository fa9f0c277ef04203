"""Random lights for the renders (sim/lighting.py): drawn within their ranges, they light
the faces turned to them, the default is the renderer's own, and a light lasts one flight
of a world."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pybullet as p
import pytest

from flight.camera_config import CameraConfig
from flight.sim_profile import load_sim_profile
from flight.types import Pose
from sim.camera import PinholeRenderer
from sim.lighting import ELEVATION_DEG, Lighting, draw_lighting
from sim.scene_files import load_scene
from sim.world import SimWorld

CAMERA = CameraConfig(width_px=64, height_px=64, horizontal_fov_deg=90.0)
LOOKING_DOWN = Pose(
    0.0, np.array([0.0, 0.0, 1.5]), np.array([0.0, np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4)])
)


def light(direction: tuple[float, float, float]) -> Lighting:
    return Lighting(direction, (1.0, 1.0, 1.0), 0.2, 0.8, 0.0)


@pytest.fixture(scope="module")
def client() -> Iterator[int]:
    """A white floor, seen from above."""
    client = p.connect(p.DIRECT)
    floor = p.createVisualShape(
        p.GEOM_BOX, halfExtents=[5, 5, 0.01], rgbaColor=[1, 1, 1, 1], physicsClientId=client
    )
    p.createMultiBody(0, -1, floor, basePosition=[0, 0, -0.01], physicsClientId=client)
    yield client
    p.disconnect(physicsClientId=client)


def test_lights_are_drawn_within_their_ranges_from_the_seed() -> None:
    lights = [draw_lighting(np.random.default_rng(seed)) for seed in range(200)]
    assert draw_lighting(np.random.default_rng(3)) == lights[3]
    elevations = [np.degrees(np.arcsin(light.direction[2])) for light in lights]
    assert ELEVATION_DEG[0] <= min(elevations) and max(elevations) <= ELEVATION_DEG[1]
    assert all(np.linalg.norm(light.direction) == pytest.approx(1.0) for light in lights)
    assert len({light.direction for light in lights}) == 200


def test_a_light_brightens_what_faces_it(client: int) -> None:
    renderer = PinholeRenderer(client, CAMERA)
    renderer.lighting = light((0.0, 0.0, 1.0))
    overhead = renderer.render(LOOKING_DOWN)[0].astype(float)
    renderer.lighting = light((1.0, 0.0, 0.05))
    grazing = renderer.render(LOOKING_DOWN)[0].astype(float)
    # The floor faces up: lit by a light overhead, hardly by one at the horizon.
    assert overhead[2:8, 2:8].mean() > grazing[2:8, 2:8].mean() + 60.0


def test_the_default_light_is_the_renderers_own() -> None:
    client = p.connect(p.DIRECT)
    try:
        shape = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.3] * 3, physicsClientId=client)
        p.createMultiBody(0, -1, shape, basePosition=[2, 0.3, 1.2], physicsClientId=client)
        renderer = PinholeRenderer(client, CAMERA)
        pose = Pose(0.0, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 0.0, 1.0]))
        ours = renderer.render(pose)[0]
        view = p.computeViewMatrix([0.02, 0, 1.015], [1.02, 0, 1.015], [0, 0, 1])
        projection = p.computeProjectionMatrixFOV(90.0, 1.0, CAMERA.near_m, CAMERA.far_m)
        _, _, own, _, _ = p.getCameraImage(
            64, 64, view, projection, renderer=p.ER_TINY_RENDERER, physicsClientId=client
        )
    finally:
        p.disconnect(physicsClientId=client)
    assert np.array_equal(ours, np.asarray(own, np.uint8).reshape(64, 64, 4)[:, :, :3])


def test_a_world_lit_for_a_flight_is_back_in_the_default_light_after_a_restart() -> None:
    with SimWorld(load_sim_profile(), load_scene("room"), [0.0, 0.0, 1.0]) as world:
        default = world.camera.latest().rgb
        world.light(light((0.0, 1.0, 0.2)))
        lit = world.camera.latest().rgb
        world.restart([0.0, 0.0, 1.0])
        again = world.camera.latest().rgb
    assert np.abs(lit.astype(int) - default).mean() > 5.0
    assert np.array_equal(again, default)
