"""Cameras off their nominal (sim/camera_mounts.py, SimWorld.mount): drawn within their
ranges, flown for one flight, and seen by the network as if nominal."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from flight.sim_profile import load_sim_profile
from flight.types import Pose
from sim.aideck_sensor import aideck_lens
from sim.camera import PinholeRenderer
from sim.camera_mounts import FOV_ERROR_DEG, HEIGHT_M, PITCH_DEG, draw_mount
from sim.scene_files import load_scene
from sim.world import SimWorld

PROFILE = load_sim_profile()
START = [0.0, 0.0, 1.0]


def test_mounts_are_drawn_about_the_nominal_from_the_seed() -> None:
    nominal = PROFILE.camera
    mounts = [draw_mount(nominal, np.random.default_rng(seed)) for seed in range(100)]
    assert draw_mount(nominal, np.random.default_rng(7)) == mounts[7]
    fov = np.array([m.horizontal_fov_deg for m in mounts]) - nominal.horizontal_fov_deg
    pitch = np.array([m.pitch_deg for m in mounts]) - nominal.pitch_deg
    height = np.array([m.offset_m[2] for m in mounts]) - nominal.offset_m[2]
    assert np.abs(fov).max() <= FOV_ERROR_DEG and fov.std() > FOV_ERROR_DEG / 3
    assert np.abs(pitch).max() <= PITCH_DEG and pitch.std() > PITCH_DEG / 3
    assert HEIGHT_M[0] <= height.min() and height.max() <= HEIGHT_M[1]
    assert all(m.width_px == nominal.width_px for m in mounts)


def test_a_mounted_camera_sees_as_its_pitch_says_until_the_restart() -> None:
    level = dataclasses.replace(PROFILE.camera, offset_m=(0.0, 0.0, 0.0))
    pitched = dataclasses.replace(level, pitch_deg=5.0)
    profile = dataclasses.replace(PROFILE, camera=level)
    with SimWorld(profile, load_scene("room"), START) as world:
        nominal = world.camera.latest().rgb
        world.mount(pitched)
        mounted = world.camera.latest().rgb
        # A camera pitched up 5 degrees on a level body sees what the level camera sees
        # from a body pitched nose-up by 5 degrees (about -y).
        half = np.radians(-5.0) / 2.0
        nose_up = Pose(0.0, np.array(START), np.array([0.0, np.sin(half), 0.0, np.cos(half)]))
        expected = PinholeRenderer(world.physics.client, level).render(nose_up)[0]
        world.restart(START)
        again = world.camera.latest().rgb
    assert np.abs(mounted.astype(int) - nominal).mean() > 2.0
    assert np.abs(mounted.astype(int) - expected).mean() < 0.5
    assert np.array_equal(again, nominal)


@pytest.mark.parametrize("fov_error_deg", [-4.0, 4.0])
def test_the_decks_view_takes_a_mounted_lens_for_the_nominal(fov_error_deg: float) -> None:
    profile = dataclasses.replace(PROFILE, camera_model="aideck-mono")
    wider = dataclasses.replace(
        profile.camera, horizontal_fov_deg=profile.camera.horizontal_fov_deg + fov_error_deg
    )
    with SimWorld(profile, load_scene("room"), START) as world:
        nominal = world.camera.latest().rgb.astype(float)
        world.mount(wider)
        mounted = world.camera.latest().rgb.astype(float)
    # The view still takes the lens for the nominal one: its band of no image above and
    # below stays where the nominal lens puts it, and what the true lens sees is scaled
    # about the centre by the ratio of the true focal length to the believed one.
    bands = [image.mean(axis=(1, 2)) < 1.0 for image in (nominal, mounted)]
    assert bands[0].sum() > 20 and np.array_equal(bands[0], bands[1])
    believed = aideck_lens("aideck-mono", profile.camera)
    true_fov = np.radians(believed.horizontal_fov_deg + fov_error_deg)
    scale = (believed.width_px / 2 / np.tan(true_fov / 2)) / believed.focal_px
    zoom = cv2.getRotationMatrix2D((63.5, 63.5), 0.0, scale)
    scaled = cv2.warpAffine(nominal, zoom, (128, 128), flags=cv2.INTER_LINEAR)
    centre = (slice(40, 88), slice(30, 98))
    assert (
        np.abs(mounted[centre] - scaled[centre]).mean()
        < 0.6 * np.abs(mounted[centre] - nominal[centre]).mean()
    )
