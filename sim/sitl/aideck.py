"""The AI-deck stand-in: the Wi-Fi image streamer's CPX-over-TCP stream, rendered in the sim.

As the AI-deck's ``wifi-img-streamer`` does, it starts sending when a client connects
and never reads from it. Each image is one CPX packet (GAP8 to the Wi-Fi host,
function APP) holding the 25-byte image header, then the image in packets of at most
:data:`CHUNK_BYTES`. On the TCP stream each CPX packet is a little-endian u16 length
(the 2 routing bytes included), the routing byte, the function byte and the payload.

Image header ``<BHHBBIIhhhI``: magic 0xBC, width, height, depth (bytes per pixel),
format (0 raw, 1 JPEG), size, timestamp (ms of simulated time), the vehicle's x, y, z
(mm) and compressed attitude at the exposure.

Two image models (``CameraSettings.model``):

- ``aideck``: the deck's own frames, from the image model of ``sim.aideck_sensor`` with
  the profile's lens and sensor (distortion, rolling shutter and motion blur from the
  vehicle's rates, auto exposure, noise): ``raw`` is the sensor's pixels, grey or the
  RGGB mosaic, one byte each; ``jpeg`` the deck's greyscale JPEG of them (depth 1).
- ``render``: the pinhole render itself with Gaussian noise: ``raw`` its Bayer mosaic
  (red at (0, 0), which OpenCV turns back to colour with ``COLOR_BayerBG2BGR``, as the
  AI-deck viewer does), ``jpeg`` a colour JPEG (depth 3), what a colour pipeline on the
  GAP8 would send.

The image is rendered at the instant it is sent.

Faults: ``camera-freeze`` (the last image again, with fresh timestamps) and
``camera-disconnect`` (clients dropped, new connections closed at once).
"""

from __future__ import annotations

import json
import socket
import struct
import time
from dataclasses import dataclass
from typing import Any, Literal

import cv2
import numpy as np
import pybullet as p
import zmq

from flight.faults import FaultSchedule
from flight.hardware_profile import CameraStreamConfig
from flight.types import Pose
from sim.aideck_sensor import AiDeckSensor, SensorSettings, bayer_mosaic, encode_frame
from sim.camera import SimCamera
from sim.scene import Scene
from sim.scene_build import build_scene
from sim.sitl.bus import CAMERA, TRUTH, Truth, drain, subscriber
from sim.sitl.crtp import compress_quaternion

IMAGE_MAGIC = 0xBC
HEADER_FORMAT = "<BHHBBIIhhhI"
FORMAT_RAW, FORMAT_JPEG = 0, 1
CPX_GAP8, CPX_HOST, CPX_APP = 4, 3, 5
CPX_LAST_PACKET = 0x40
CHUNK_BYTES = 1000
SEND_TIMEOUT_S = 1.0
ImageFormat = Literal["jpeg", "raw"]


@dataclass(frozen=True)
class CameraSettings:
    """What the AI-deck stand-in streams."""

    host: str
    port: int
    camera: CameraStreamConfig
    rate_hz: float = 10.0
    image_format: ImageFormat = "jpeg"
    jpeg_quality: int = 80
    noise_levels: float = 2.0
    """Standard deviation of the sensor noise, in grey levels (``aideck``: the read noise
    at unit gain)."""
    seed: int = 0
    model: Literal["render", "aideck"] = "render"


def cpx_packet(payload: bytes) -> bytes:
    """One CPX packet on the TCP stream, from the GAP8 to the host, function APP."""
    routing = CPX_LAST_PACKET | CPX_GAP8 << 3 | CPX_HOST
    return struct.pack("<HBB", len(payload) + 2, routing, CPX_APP) + payload


def encode_image(
    rgb: np.ndarray, image_format: ImageFormat, jpeg_quality: int
) -> tuple[bytes, int, int]:
    """The image's bytes, its format code and its depth."""
    if image_format == "raw":
        return bayer_mosaic(rgb).tobytes(), FORMAT_RAW, 1
    ok, jpeg = cv2.imencode(
        ".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality]
    )
    if not ok:
        raise RuntimeError("OpenCV could not encode a JPEG")
    return jpeg.tobytes(), FORMAT_JPEG, 3


def image_packets(
    image: bytes, width: int, height: int, fmt: int, depth: int, stamp_ms: int, pose: Pose
) -> bytes:
    """The header packet and the image's packets, as sent on the stream."""
    x, y, z = (int(np.clip(round(v * 1000.0), -32768, 32767)) for v in pose.position_m)
    header = struct.pack(
        HEADER_FORMAT,
        IMAGE_MAGIC,
        width,
        height,
        depth,
        fmt,
        len(image),
        stamp_ms & 0xFFFFFFFF,
        x,
        y,
        z,
        compress_quaternion(tuple(pose.quat_xyzw)),
    )
    chunks = [image[i : i + CHUNK_BYTES] for i in range(0, len(image), CHUNK_BYTES)]
    return cpx_packet(header) + b"".join(cpx_packet(chunk) for chunk in chunks)


class AiDeckStreamer:
    """Renders the scene from the vehicle's camera and streams it until stopped."""

    def __init__(
        self, settings: CameraSettings, scene: Scene, bus: str, faults: FaultSchedule
    ) -> None:
        self.settings = settings
        self._faults = faults
        self._format: ImageFormat = settings.image_format
        self._client = p.connect(p.DIRECT)
        floor = p.createMultiBody(
            0.0,
            p.createCollisionShape(p.GEOM_PLANE, physicsClientId=self._client),
            physicsClientId=self._client,
        )
        build_scene(self._client, scene, floor)
        self._truth: Truth | None = None
        self._camera = SimCamera(self._client, settings.camera, self._pose, self._now_s)
        self._sensor = (
            AiDeckSensor(
                self._client,
                settings.camera,
                SensorSettings(read_noise_levels=settings.noise_levels),
                settings.seed,
            )
            if settings.model == "aideck"
            else None
        )
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listener.bind((settings.host, settings.port))
        self._listener.listen(4)
        self._listener.setblocking(False)
        self._clients: list[socket.socket] = []
        self._bus = subscriber(zmq.Context.instance(), bus)
        self._frozen: tuple[bytes, int, int] | None = None
        self._rng = np.random.default_rng(settings.seed)

    def _pose(self) -> Pose:
        truth = self._truth
        assert truth is not None
        return Pose(truth.time_s, truth.position_m, truth.quat_xyzw)

    def _now_s(self) -> float:
        return 0.0 if self._truth is None else self._truth.time_s

    def serve(self, stopped: Any) -> None:
        """Accept clients and stream to them until ``stopped()`` is true; then close."""
        period_s = 1.0 / self.settings.rate_hz
        next_frame_s = time.monotonic()
        try:
            while not stopped():
                self._read_bus(max(0.0, next_frame_s - time.monotonic()))
                self._accept()
                now = time.monotonic()
                if now >= next_frame_s:
                    next_frame_s = max(next_frame_s + period_s, now)
                    if self._clients and self._truth is not None:
                        self._send_frame()
        finally:
            for client in self._clients:
                client.close()
            self._listener.close()
            self._bus.close()
            p.disconnect(physicsClientId=self._client)

    def _read_bus(self, wait_s: float) -> None:
        if not self._bus.poll(int(wait_s * 1000)):
            return
        for topic, body in drain(self._bus, "camera", self._faults):
            if topic == TRUTH:
                self._truth = Truth.unpack(body)
            elif topic == CAMERA:
                self._format = json.loads(body)["format"]

    def _accept(self) -> None:
        try:
            client, _ = self._listener.accept()
        except BlockingIOError:
            return
        if self._faults.active("camera-disconnect", self._now_s()):
            client.close()
            return
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        client.settimeout(SEND_TIMEOUT_S)  # a client that stops reading is dropped
        self._clients.append(client)

    def _send_frame(self) -> None:
        now_s = self._now_s()
        if self._faults.active("camera-disconnect", now_s):
            for client in self._clients:
                client.close()
            self._clients = []
            return
        if self._faults.active("camera-freeze", now_s) and self._frozen is not None:
            image = self._frozen
        else:
            image = self._image()
            self._frozen = image
        data, fmt, depth = image
        camera = self.settings.camera
        stream = image_packets(
            data, camera.width_px, camera.height_px, fmt, depth, round(now_s * 1000.0), self._pose()
        )
        for client in list(self._clients):
            try:
                client.sendall(stream)
            except OSError:
                client.close()
                self._clients.remove(client)

    def _image(self) -> tuple[bytes, int, int]:
        """A new image: its bytes, format code and depth."""
        if self._sensor is not None:
            assert self._truth is not None
            pixels = self._sensor.capture(self._pose(), self._truth.body_rates_radps)
            image = encode_frame(pixels, self._format, self.settings.jpeg_quality)
            return image.data, image.fmt, 1
        rgb, _ = self._camera.render(self._pose())
        noise = self._rng.normal(0.0, self.settings.noise_levels, rgb.shape)
        rgb = np.clip(rgb + noise, 0, 255).astype(np.uint8)
        return encode_image(rgb, self._format, self.settings.jpeg_quality)
