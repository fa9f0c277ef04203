"""The AI-deck's image model (sim/aideck_sensor.py): the lens's geometry undone by the
network's view, the rolling shutter's skew and the motion blur of a turn, the noise, the
auto-exposure, the decoding of both sensors, and the worlds that fly with it."""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pybullet as p
import pytest

from flight.camera import FORMAT_JPEG, FORMAT_RAW, NetworkView, decode_image, intrinsics
from flight.camera_config import CameraConfig
from flight.hardware_profile import load_flight_profile
from flight.sim_profile import load_sim_profile
from flight.types import Frame, Pose
from sim.aideck_sensor import (
    NOMINAL_LENS,
    AiDeckSensor,
    SensorSettings,
    aideck_lens,
    bayer_mosaic,
    encode_frame,
)
from sim.camera import PinholeRenderer
from sim.scene_files import load_scene
from sim.world import SimWorld

ROOT = Path(__file__).resolve().parents[2]
NETWORK = CameraConfig(width_px=128, height_px=128, horizontal_fov_deg=90.0)
LENS = aideck_lens("aideck-mono", NETWORK)
QUIET = SensorSettings(read_noise_levels=0.0, shot_noise_levels2=0.0, light_spread=0.0)
WALL_M = 2.0
EYE = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def client() -> Iterator[int]:
    """A wall 2 m ahead: white left of an edge 35 degrees to the left, dark right of it,
    and a white wall to the right of the vehicle (to look at a brighter view)."""
    client = p.connect(p.DIRECT)
    edge_y_m = WALL_M * np.tan(np.radians(35.0))

    def box(centre: list[float], half: list[float], grey: float) -> None:
        shape = p.createVisualShape(
            p.GEOM_BOX, halfExtents=half, rgbaColor=[grey, grey, grey, 1], physicsClientId=client
        )
        p.createMultiBody(0, -1, shape, basePosition=centre, physicsClientId=client)

    box([WALL_M + 0.05, edge_y_m + 5.0, 1.0], [0.05, 5.0, 5.0], 0.9)
    box([WALL_M + 0.05, edge_y_m - 5.0, 1.0], [0.05, 5.0, 5.0], 0.15)
    box([0.0, -WALL_M - 0.05, 1.0], [5.0, 0.05, 5.0], 0.9)
    yield client
    p.disconnect(physicsClientId=client)


def pose(yaw_deg: float = 0.0) -> Pose:
    half = np.radians(yaw_deg) / 2.0
    return Pose(0.0, EYE, np.array([0.0, 0.0, np.sin(half), np.cos(half)]))


def edge_column(row: np.ndarray) -> float:
    """Where a row crosses halfway from its bright left plateau to its dark right one
    (after the first bright pixel: a black margin of no image may come first)."""
    values = row.astype(float)
    middle = (np.percentile(values, 95) + np.percentile(values, 5)) / 2.0
    first = int(np.argmax(values > middle))
    index = first + int(np.argmax(values[first:] < middle))
    before, after = values[index - 1], values[index]
    return index - 1 + (before - middle) / (before - after)


def transition_px(row: np.ndarray) -> float:
    """The width of the row's bright-to-dark edge, 10 % to 90 % of the step."""
    values = row.astype(float)
    high, low = np.percentile(values, 95), np.percentile(values, 5)
    return float(np.sum((values < high - 0.1 * (high - low)) & (values > low + 0.1 * (high - low))))


def network_view(client: int, rates: np.ndarray, lens=LENS, settings=QUIET) -> np.ndarray:
    pixels = AiDeckSensor(client, lens, settings).capture(pose(), rates)
    rgb = decode_image(pixels.tobytes(), lens.width_px, lens.height_px, FORMAT_RAW, lens.sensor)
    return NetworkView(lens, NETWORK)(Frame(0.0, rgb)).rgb


def test_the_network_view_of_a_still_frame_undoes_the_lens(client: int) -> None:
    view = network_view(client, np.zeros(3))
    # An edge 35 degrees left of the axis: 64 - 64 tan(35) on the network's pinhole. Not
    # undoing the barrel distortion would put it 1.8 px further right.
    assert edge_column(view[64, :, 0]) == pytest.approx(64 - 64 * np.tan(np.radians(35)), abs=0.7)
    ideal = PinholeRenderer(client, NETWORK).render(pose())[0].mean(axis=2)
    white = np.full((LENS.height_px, LENS.width_px, 3), 255, np.uint8)
    seen = NetworkView(LENS, NETWORK)(Frame(0.0, white)).rgb[:, :, 0] > 250
    assert np.corrcoef(ideal[seen], view[:, :, 0][seen].astype(float))[0, 1] > 0.98
    # 244 rows at a focal length of 185 px see 34.6 degrees up and down: the network's
    # 90 degrees keep a band of no image above and below.
    rows = np.flatnonzero(seen[:, 64])
    assert 18 <= rows[0] <= 24 and 104 <= rows[-1] <= 110


@pytest.mark.parametrize("model", ["aideck-mono-full", "aideck-color-half"])
def test_the_whole_array_covers_the_network_view_to_its_edges(client: int, model: str) -> None:
    lens = aideck_lens(model, NETWORK)
    assert lens.horizontal_fov_deg == NOMINAL_LENS.horizontal_fov_deg
    white = np.full((lens.height_px, lens.width_px, 3), 255, np.uint8)
    seen = NetworkView(lens, NETWORK)(Frame(0.0, white)).rgb[:, :, 0] > 250
    rows = np.flatnonzero(seen[:, 64])
    # 43.5 degrees at the middle of the array's edge: all but 4 of the view's 128 rows (the
    # QVGA window's band is 18 to 24 rows).
    assert rows[0] <= 4 and rows[-1] >= 123
    view = network_view(client, np.zeros(3), lens)
    ideal = PinholeRenderer(client, NETWORK).render(pose())[0].mean(axis=2)
    assert np.corrcoef(ideal[seen], view[:, :, 0][seen].astype(float))[0, 1] > 0.95
    assert edge_column(view[64, :, 0]) == pytest.approx(64 - 64 * np.tan(np.radians(35)), abs=1.0)


def test_an_unknown_deck_frame_is_refused_naming_the_models() -> None:
    with pytest.raises(ValueError, match="aideck-mono-half"):
        aideck_lens("aideck-mono-quarter", NETWORK)  # type: ignore[arg-type]


def test_a_turn_skews_the_rows_and_blurs_the_edge(client: int) -> None:
    straight = dataclasses.replace(LENS, distortion=(0.0,) * 5)  # a vertical edge stays one
    edge_ahead = pose(35.0)  # the edge straight ahead
    still = AiDeckSensor(client, straight, QUIET).capture(edge_ahead, np.zeros(3))
    yaw_radps = 3.0
    turning = AiDeckSensor(client, straight, QUIET).capture(edge_ahead, np.array([0, 0, yaw_radps]))
    top, bottom = 20, 224
    # Each row is read 62.7 us after the one above while the view turns left: lower rows
    # see the scene further right.
    skew_px = edge_column(turning[bottom]) - edge_column(turning[top])
    expected_px = straight.focal_px * yaw_radps * (bottom - top) * 62.7e-6
    assert abs(edge_column(still[bottom]) - edge_column(still[top])) < 0.5
    assert skew_px == pytest.approx(expected_px, abs=1.0)
    # In 10 ms of exposure the edge sweeps 185 * 3 * 0.01 = 5.5 px.
    assert transition_px(turning[122]) - transition_px(still[122]) > 3.0


def test_the_noise_follows_the_gain_and_the_signal(client: int) -> None:
    settings = SensorSettings(light_spread=0.0)
    sensor = AiDeckSensor(client, LENS, settings)
    patch = sensor.capture(pose(-90.0), np.zeros(3))[100:140, 140:180].astype(float)
    gain = sensor.gain
    assert gain is not None
    signal = patch.mean()
    expected = np.sqrt(gain * (gain * settings.read_noise_levels**2 + 0.031 * signal))
    assert patch.std() == pytest.approx(expected, rel=0.15)


def test_the_auto_exposure_overshoots_a_brighter_view_then_settles(client: int) -> None:
    sensor = AiDeckSensor(client, LENS, QUIET)
    dark = sensor.capture(pose(35.0), np.zeros(3))  # half dark wall, converged
    assert dark.mean() == pytest.approx(60.0, abs=3.0)
    means = [sensor.capture(pose(-90.0), np.zeros(3)).mean() for _ in range(10)]
    assert means[0] > 80.0  # the gain of the darker view, on the white wall
    assert means[-1] == pytest.approx(60.0, abs=3.0)
    assert all(a >= b - 0.5 for a, b in itertools.pairwise(means))


def test_both_sensors_decode_raw_and_jpeg_as_flight_fly_does() -> None:
    y, x = np.mgrid[0:64, 0:80]
    rgb = np.stack([x * 3 % 256, y * 4 % 256, (x + y) * 2 % 256], axis=2).astype(np.uint8)
    mosaic = bayer_mosaic(rgb)
    for fmt in ("raw", "jpeg"):
        image = encode_frame(mosaic, fmt, 95)
        assert image.fmt == (FORMAT_RAW if fmt == "raw" else FORMAT_JPEG)
        colour = decode_image(image.data, 80, 64, image.fmt, "color")
        assert np.abs(colour[2:-2, 2:-2].astype(int) - rgb[2:-2, 2:-2]).mean() < 8.0, fmt
        grey = decode_image(image.data, 80, 64, image.fmt, "mono")
        assert (grey[:, :, 0] == grey[:, :, 1]).all() and (grey[:, :, 1] == grey[:, :, 2]).all()
        assert np.abs(grey[:, :, 0].astype(int) - mosaic).mean() < (0.1 if fmt == "raw" else 4.0)


def test_a_world_with_the_deck_camera_sees_its_frames_drawn_from_the_start() -> None:
    profile = dataclasses.replace(load_sim_profile(), camera_model="aideck-mono")
    scene = load_scene("room")
    frames = []
    for start in ([0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.01, 1.0]):
        with SimWorld(profile, scene, start) as world:
            frames.append(world.camera.latest().rgb)
    assert frames[0].shape == (128, 128, 3)
    assert (frames[0][:, :, 0] == frames[0][:, :, 2]).all()  # monochrome
    assert np.array_equal(frames[0], frames[1])  # the same start: the same noise
    assert not np.array_equal(frames[0], frames[2])
    with SimWorld(load_sim_profile(), scene, [0.0, 0.0, 1.0]) as world:
        ideal = world.camera.latest().rgb
        assert not (ideal[:, :, 0] == ideal[:, :, 2]).all()
        world.use_camera_model("aideck-mono-half")  # this flight only
        deck = world.camera.latest().rgb
        assert (deck[:, :, 0] == deck[:, :, 2]).all()
        assert frames[0][:4].max() == 0 and deck[:4].mean() > 20.0  # the QVGA band, no band
        world.restart([0.0, 0.0, 1.0])
        assert np.array_equal(world.camera.latest().rgb, ideal)


def test_the_modelled_lens_is_the_one_flight_fly_is_configured_for() -> None:
    camera = load_flight_profile(ROOT / "configs" / "flight.yaml").camera
    geometry = ("width_px", "height_px", "horizontal_fov_deg", "distortion")
    assert [getattr(camera, k) for k in geometry] == [getattr(NOMINAL_LENS, k) for k in geometry]
    # The nominal lens spans the datasheet's 87 degrees across the full width.
    matrix = intrinsics(NOMINAL_LENS)
    edge = cv2.undistortPoints(
        np.array([[[0.0, 122.0]]]), matrix, np.asarray(NOMINAL_LENS.distortion)
    )
    assert 2 * np.degrees(np.arctan(abs(edge[0, 0, 0]))) == pytest.approx(87.0, abs=0.3)
