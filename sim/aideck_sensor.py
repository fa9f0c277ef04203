"""The AI-deck's camera as an image model: the frame its sensor and Wi-Fi streamer would
send from the simulated vehicle, and the network's image ``flight.fly`` makes of it.

From a pinhole render that covers the lens's view:

- a line kernel blurs the image motion of the exposure (from the body's rates);
- one remap applies the lens's barrel distortion and the rolling shutter's skew (each
  row is read :attr:`SensorSettings.line_time_s` after the one above while the body
  turns);
- the auto-exposure's gain scales the light toward a target mean, a fraction of the
  error corrected per frame, so a turn toward a brighter view overshoots and saturates;
- the sensor keeps one value per pixel (grey, or the RGGB mosaic of a colour sensor),
  adds shot and read noise, both amplified by the gain, and quantises to 8 bits;
- the streamer sends that raw or as its greyscale JPEG of the same pixels.

:class:`ModelledCamera` then decodes the frame with ``flight.camera.decode_image`` and
reprojects it with ``flight.camera.NetworkView``, the path a real frame takes. The nominal
lens and sensor figures, with their sources, are in ``docs/aideck-camera.md``.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from flight.camera import FORMAT_JPEG, FORMAT_RAW, NetworkView, decode_image, intrinsics
from flight.camera_config import CameraConfig
from flight.hardware_profile import CameraStreamConfig, SensorKind
from flight.sim_profile import CameraModel
from flight.types import Frame, Pose, VehicleState
from sim.camera import PinholeRenderer

NOMINAL_LENS = CameraStreamConfig(
    width_px=324,
    height_px=244,
    horizontal_fov_deg=82.4,
    distortion=(-0.0856, 0.0, 0.0, 0.0, 0.0),
)
"""The AI-deck's streamed frame through its nominal lens: 87 degrees across the full
324-pixel width and 115 across the diagonal of the 324 x 324 array, fitted by a focal
length of 185 px and one radial coefficient (docs/aideck-camera.md)."""


@dataclass(frozen=True)
class SensorSettings:
    """How the sensor and the streamer turn light into a frame.

    Attributes:
        exposure_s: integration time (the motion blur's length).
        line_time_s: time between the reads of two rows (the rolling shutter's skew).
        target_mean_levels: the auto-exposure's target mean, in 8-bit levels.
        exposure_adapt: fraction of the brightness error (in log) it corrects per frame.
        light_level: the fraction of a rendered level the sensor collects in an exposure
            at unit gain: the room's light, set so that views of the project's rooms need
            a gain of about 2, which the AI-deck's NanoCockpit streamer uses indoors at
            10 ms.
        light_spread: standard deviation of a flight's log light level: a dimmer or
            brighter room, which the gain makes up for and the noise shows.
        read_noise_levels: read noise at unit gain (std, levels).
        shot_noise_levels2: shot-noise variance per level of signal at unit gain.
        image_format: ``raw`` (the deck's default) or ``jpeg``.
        jpeg_quality: the streamer's JPEG quality.
    """

    exposure_s: float = 0.010
    line_time_s: float = 62.7e-6
    target_mean_levels: float = 60.0
    exposure_adapt: float = 0.5
    light_level: float = 0.25
    light_spread: float = 0.3
    read_noise_levels: float = 1.0
    shot_noise_levels2: float = 0.031
    image_format: Literal["raw", "jpeg"] = "raw"
    jpeg_quality: int = 50


@dataclass(frozen=True)
class StreamedImage:
    """One frame as the streamer sends it: its bytes and format code (``flight.camera``)."""

    data: bytes
    fmt: int


class AiDeckSensor:
    """Makes the frames an AI-deck with ``lens`` would stream, from renders in ``client``."""

    def __init__(
        self,
        client: int,
        lens: CameraStreamConfig,
        settings: SensorSettings = SensorSettings(),
        seed: int = 0,
    ) -> None:
        self.lens = lens
        self.settings = settings
        self._focal_px = float(lens.focal_px)
        render_config, self._map_x, self._map_y = _render_geometry(lens)
        self.renderer = PinholeRenderer(client, render_config)
        rows = np.arange(lens.height_px, dtype=np.float32) - (lens.height_px - 1) / 2.0
        self._row_delay_s = rows[:, None] * np.float32(settings.line_time_s)
        self._rng = np.random.default_rng(seed)
        self._light = settings.light_level * float(
            np.exp(self._rng.normal(0.0, settings.light_spread))
        )
        self._gain: float | None = None

    @property
    def gain(self) -> float | None:
        """The auto-exposure's gain now (None before the first frame)."""
        return self._gain

    def capture(self, pose: Pose, body_rates_radps: np.ndarray) -> np.ndarray:
        """The sensor's 8-bit pixels (height, width) of the frame exposed at ``pose``
        while the body turns at ``body_rates_radps``."""
        rgb, _ = self.renderer.render(pose)
        rates = np.asarray(body_rates_radps, dtype=float)
        yaw_px_s = self._focal_px * float(rates @ self.renderer.up_body)  # the image moves right
        pitch_px_s = -self._focal_px * float(rates[1])  # and up when pitching down
        light = _motion_blur(rgb, yaw_px_s, pitch_px_s, self.settings.exposure_s)
        map_x = self._map_x - yaw_px_s * self._row_delay_s
        map_y = self._map_y - pitch_px_s * self._row_delay_s
        light = cv2.remap(light, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        if self.lens.sensor == "mono":
            sensed = cv2.cvtColor(light, cv2.COLOR_RGB2GRAY).astype(np.float32)
        else:
            sensed = bayer_mosaic(light).astype(np.float32)
        return self._expose(sensed * np.float32(self._light))

    def _expose(self, light: np.ndarray) -> np.ndarray:
        """The 8-bit pixels after the gain, the noise and the quantisation; the gain then
        moves toward the target for the next frame."""
        settings = self.settings
        mean = max(float(light.mean()), 1e-3)
        if self._gain is None:  # the deck streamed before the flight: converged
            self._gain = settings.target_mean_levels / mean
        gain = self._gain
        signal = np.minimum(light * np.float32(gain), 255.0)
        read, shot = settings.read_noise_levels, settings.shot_noise_levels2
        variance = gain * (gain * read**2 + shot * signal)
        noisy = signal + self._rng.standard_normal(signal.shape, np.float32) * np.sqrt(variance)
        error = settings.target_mean_levels / (mean * gain)
        self._gain = gain * error**settings.exposure_adapt
        return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)


def bayer_mosaic(rgb: np.ndarray) -> np.ndarray:
    """The RGGB mosaic (red at (0, 0)) a colour sensor reads of an RGB image."""
    mosaic = np.empty(rgb.shape[:2], dtype=rgb.dtype)
    mosaic[0::2, 0::2] = rgb[0::2, 0::2, 0]
    mosaic[0::2, 1::2] = rgb[0::2, 1::2, 1]
    mosaic[1::2, 0::2] = rgb[1::2, 0::2, 1]
    mosaic[1::2, 1::2] = rgb[1::2, 1::2, 2]
    return mosaic


def encode_frame(
    pixels: np.ndarray, image_format: Literal["raw", "jpeg"], jpeg_quality: int
) -> StreamedImage:
    """The sensor's pixels as the streamer sends them: raw, or its greyscale JPEG."""
    if image_format == "raw":
        return StreamedImage(pixels.tobytes(), FORMAT_RAW)
    ok, jpeg = cv2.imencode(".jpg", pixels, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
    if not ok:
        raise RuntimeError("OpenCV could not encode a JPEG")
    return StreamedImage(jpeg.tobytes(), FORMAT_JPEG)


@functools.lru_cache(maxsize=8)
def _render_geometry(lens: CameraStreamConfig) -> tuple[CameraConfig, np.ndarray, np.ndarray]:
    """The pinhole to render (the lens's focal length, covering every ray the lens
    sees) and, for each sensor pixel, where its ray falls in that render."""
    width, height = lens.width_px, lens.height_px
    camera_matrix = intrinsics(lens)
    distortion = np.asarray(lens.distortion, dtype=float)
    pixels = np.stack(np.meshgrid(np.arange(width), np.arange(height)), axis=-1)
    rays = cv2.undistortPoints(
        pixels.reshape(-1, 1, 2).astype(np.float64), camera_matrix, distortion
    ).reshape(height, width, 2)
    focal = lens.focal_px
    render_width = 2 * int(np.ceil(np.abs(rays[..., 0]).max() * focal)) + 2
    render_height = 2 * int(np.ceil(np.abs(rays[..., 1]).max() * focal)) + 2
    render = dataclasses.replace(
        CameraConfig(),
        width_px=render_width,
        height_px=render_height,
        horizontal_fov_deg=float(np.degrees(2.0 * np.arctan(render_width / (2.0 * focal)))),
        offset_m=lens.offset_m,
        pitch_deg=lens.pitch_deg,
        near_m=lens.near_m,
        far_m=lens.far_m,
    )
    # A render's pixel i covers [i, i + 1) about the principal point at width / 2.
    map_x = (rays[..., 0] * focal + render_width / 2.0 - 0.5).astype(np.float32)
    map_y = (rays[..., 1] * focal + render_height / 2.0 - 0.5).astype(np.float32)
    return render, map_x, map_y


def _motion_blur(rgb: np.ndarray, x_px_s: float, y_px_s: float, exposure_s: float) -> np.ndarray:
    """``rgb`` averaged along the image motion of one exposure (unchanged below half a pixel)."""
    dx, dy = x_px_s * exposure_s, y_px_s * exposure_s
    length = float(np.hypot(dx, dy))
    if length < 0.5:
        return rgb
    half = int(np.ceil(length / 2.0))
    kernel = np.zeros((2 * half + 1, 2 * half + 1), np.float32)
    steps = int(np.ceil(length)) * 4 + 1
    for t in np.linspace(-0.5, 0.5, steps):
        kernel[round(half + t * dy), round(half + t * dx)] += 1.0
    return cv2.filter2D(rgb, -1, kernel / kernel.sum(), borderType=cv2.BORDER_REPLICATE)


class ModelledCamera:
    """A simulated camera seen through the AI-deck's image model: its frames are the
    network's view of what the deck would stream (``latest``, ``render``), made as
    ``flight.fly`` makes it from a profile that states ``believed_lens`` (default: the
    sensor's own lens, a perfect calibration)."""

    def __init__(
        self,
        sensor: AiDeckSensor,
        network: CameraConfig,
        state: Callable[[], VehicleState],
        now_s: Callable[[], float],
        believed_lens: CameraStreamConfig | None = None,
    ) -> None:
        self.sensor = sensor
        self._lens = believed_lens or sensor.lens
        self._view = NetworkView(self._lens, network)
        self._state = state
        self._now_s = now_s

    def latest(self) -> Frame:
        """The network's image of the frame exposed now."""
        state = self._state()
        rgb, _ = self.render(Pose(state.stamp_s, state.position_m, state.quat_xyzw))
        return Frame(stamp_s=self._now_s(), rgb=rgb)

    def render(self, pose: Pose, depth: bool = False) -> tuple[np.ndarray, None]:
        """The network's image of a frame exposed at ``pose`` at the body's rates now.

        Raises:
            ValueError: ``depth`` asked for (the deck has no depth).
        """
        if depth:
            raise ValueError("the AI-deck camera model gives no depth; use the ideal camera")
        sensor = self.sensor
        pixels = sensor.capture(pose, self._state().body_rates_radps)
        image = encode_frame(pixels, sensor.settings.image_format, sensor.settings.jpeg_quality)
        lens = self._lens
        rgb = decode_image(image.data, lens.width_px, lens.height_px, image.fmt, lens.sensor)
        return self._view(Frame(pose.stamp_s, rgb)).rgb, None


AIDECK_FRAMES: dict[str, tuple[int, int]] = {
    "": (324, 244),
    "-full": (324, 324),
    "-half": (162, 162),
}
"""The frames a camera model's name may end with and their size (width, height): the
streamer's window of the array (the stock Wi-Fi streamer's), the whole array, or the whole
array binned 2 x 2 (the Himax formats QVGA, FULL and HALF, docs/aideck-camera.md)."""


def aideck_lens(model: CameraModel, mount: CameraConfig) -> CameraStreamConfig:
    """The nominal AI-deck lens of ``model`` (``aideck-mono``, ``aideck-color``, either
    with ``-full`` or ``-half``), on the mount (offset, pitch, clipping) of ``mount``.

    Every frame spans the array's width, so it keeps the lens's ``horizontal_fov_deg``
    and distortion: a binned frame has half the focal length in pixels.

    Raises:
        ValueError: ``model`` is not an AI-deck model.
    """
    sensors: dict[str, SensorKind] = {"aideck-mono": "mono", "aideck-color": "color"}
    lenses = {
        f"{name}{suffix}": (sensor, size)
        for name, sensor in sensors.items()
        for suffix, size in AIDECK_FRAMES.items()
    }
    if model not in lenses:
        raise ValueError(f"camera model {model!r} is not one of {list(lenses)}")
    sensor, (width_px, height_px) = lenses[model]
    return dataclasses.replace(
        NOMINAL_LENS,
        width_px=width_px,
        height_px=height_px,
        sensor=sensor,
        offset_m=mount.offset_m,
        pitch_deg=mount.pitch_deg,
        near_m=mount.near_m,
        far_m=mount.far_m,
    )
