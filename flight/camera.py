"""Camera sources as :class:`flight.interfaces.Camera`, and the image the network knows.

- :class:`AiDeckCamera`: the AI-deck's Wi-Fi image stream, CPX over TCP (a u16 length
  that counts the 2 routing bytes, the routing byte, the function byte, the payload);
  each image is a 25-byte header packet (magic 0xBC) then its data packets. Raw images
  are the sensor's pixels, one byte each: grey from a monochrome sensor, the RGGB Bayer
  mosaic from a colour one. The deck's own JPEGs are greyscale JPEGs of those same
  pixels; a colour JPEG (3 components) is taken as it is. It reconnects when the stream
  drops.
- :class:`VideoCaptureCamera`: anything ``cv2.VideoCapture`` opens (a UVC or analog
  receiver by index, a file, a stream URL).

Both keep only the latest frame, stamped with the host clock when it was complete.
:class:`NetworkView` turns a frame into the network's image: debayered already, then
undistorted and reprojected onto the training camera's pinhole (size and field of view)
in one remap.
"""

from __future__ import annotations

import math
import socket
import struct
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable

import cv2
import numpy as np

from flight.camera_config import CameraConfig
from flight.hardware_profile import CameraStreamConfig, SensorKind
from flight.types import Frame

IMAGE_MAGIC = 0xBC
IMAGE_HEADER = struct.Struct("<BHHBBIIhhhI")
FORMAT_RAW, FORMAT_JPEG = 0, 1
CPX_FUNCTION_APP = 5
RECONNECT_S = 0.5


class CameraError(RuntimeError):
    """The camera sent nothing usable; the message says what."""


class _FrameReader(ABC):
    """A camera read on a thread of its own (:meth:`_run`, in a subclass), keeping the
    newest frame and how many in a row were identical."""

    def __init__(self, now_s: Callable[[], float]) -> None:
        self._now_s = now_s
        self._lock = threading.Lock()
        self._frame: Frame | None = None
        self._repeats = 0
        self._fresh_s = -math.inf
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    @abstractmethod
    def _run(self) -> None:
        """Read frames (each through :meth:`_put`) until :attr:`_stop` is set."""

    def _put(self, rgb: np.ndarray) -> None:
        frame = Frame(self._now_s(), rgb)
        with self._lock:
            same = self._frame is not None and np.array_equal(self._frame.rgb, rgb)
            self._repeats = self._repeats + 1 if same else 0
            if not same:
                self._fresh_s = frame.stamp_s
            self._frame = frame

    def stop(self) -> None:
        """Stop reading."""
        self._stop.set()
        self._thread.join(2.0)

    def latest(self) -> Frame | None:
        """The newest complete frame, or None before the first."""
        with self._lock:
            return self._frame

    @property
    def repeats(self) -> int:
        """Identical frames in a row just now (0 while the image changes): a frozen camera."""
        with self._lock:
            return self._repeats

    def fresh_age_s(self) -> float:
        """Seconds since a frame that differed from the one before (inf before any)."""
        with self._lock:
            return self._now_s() - self._fresh_s


class AiDeckCamera(_FrameReader):
    """The AI-deck's CPX image stream, read on a thread of its own."""

    def __init__(self, config: CameraStreamConfig, now_s: Callable[[], float]) -> None:
        super().__init__(now_s)
        self._address = config.tcp_address
        self._sensor = config.sensor
        self.error: str | None = None
        """Why the last connection ended, if it did."""

    def start(self) -> None:
        """Start reading (and reconnecting)."""
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                with socket.create_connection(self._address, timeout=2.0) as stream:
                    self._read(stream)
            except (OSError, CameraError) as error:
                self.error = f"{type(error).__name__}: {error}"
            self._stop.wait(RECONNECT_S)

    def _read(self, stream: socket.socket) -> None:
        reader = stream.makefile("rb")
        while not self._stop.is_set():
            payload = _read_app_packet(reader)
            if len(payload) != IMAGE_HEADER.size or payload[0] != IMAGE_MAGIC:
                continue
            _, width, height, _, fmt, size, _, _, _, _, _ = IMAGE_HEADER.unpack(payload)
            data = bytearray()
            while len(data) < size:
                data += _read_app_packet(reader)
            self._put(decode_image(bytes(data), width, height, fmt, self._sensor))


def _read_app_packet(reader: object) -> bytes:
    """The payload of the next CPX packet for the host's APP function."""
    while True:
        head = reader.read(4)  # type: ignore[attr-defined]
        if len(head) < 4:
            raise CameraError("the AI-deck closed the stream")
        length, _, function = struct.unpack("<HBB", head)
        payload = reader.read(length - 2)  # type: ignore[attr-defined]
        if len(payload) < length - 2:
            raise CameraError("the AI-deck closed the stream")
        if function & 0x3F == CPX_FUNCTION_APP:
            return bytes(payload)


def decode_image(data: bytes, width: int, height: int, fmt: int, sensor: SensorKind) -> np.ndarray:
    """An AI-deck image as RGB (height, width, 3) uint8: a monochrome sensor's grey in all
    three channels, a colour sensor's mosaic demosaiced.

    Raises:
        CameraError: the data does not decode to the header's size.
    """
    if fmt == FORMAT_JPEG:
        pixels = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        if pixels is None or pixels.shape[:2] != (height, width):
            raise CameraError(f"a JPEG image did not decode to {width} x {height}")
        if pixels.ndim == 3:
            return cv2.cvtColor(pixels, cv2.COLOR_BGR2RGB)
    elif fmt == FORMAT_RAW and len(data) == width * height:
        pixels = np.frombuffer(data, np.uint8).reshape(height, width)
    else:
        raise CameraError(f"unknown image format {fmt} ({len(data)} bytes for {width} x {height})")
    code = cv2.COLOR_GRAY2RGB if sensor == "mono" else cv2.COLOR_BayerBG2RGB
    return cv2.cvtColor(pixels, code)


class VideoCaptureCamera(_FrameReader):
    """A ``cv2.VideoCapture`` source read on a thread of its own."""

    def __init__(self, source: str, now_s: Callable[[], float]) -> None:
        super().__init__(now_s)
        self._source: int | str = int(source) if source.isdigit() else source
        self._capture: cv2.VideoCapture | None = None

    def start(self) -> None:
        """Open the source and start reading.

        Raises:
            CameraError: OpenCV could not open it.
        """
        capture = cv2.VideoCapture(self._source)
        if not capture.isOpened():
            raise CameraError(f"cv2.VideoCapture could not open camera source {self._source!r}")
        self._capture = capture
        self._thread.start()

    def stop(self) -> None:
        """Stop reading and release the source."""
        super().stop()
        if self._capture is not None:
            self._capture.release()

    def _run(self) -> None:
        assert self._capture is not None
        while not self._stop.is_set():
            ok, bgr = self._capture.read()
            if not ok:
                time.sleep(0.01)
                continue
            self._put(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))


class NetworkView:
    """Undistorts a camera's frames and reprojects them onto the network's pinhole.

    The remap goes to the network's view at the camera's resolution, then an area
    resize brings it to the network's size (no aliasing from the downscale).
    """

    def __init__(self, camera: CameraStreamConfig, network: CameraConfig) -> None:
        self._size = (camera.width_px, camera.height_px)
        self._network_size = (network.width_px, network.height_px)
        scale = max(1.0, camera.width_px / network.width_px)
        fine = (round(network.width_px * scale), round(network.height_px * scale))
        fine_matrix = intrinsics(network) * np.array([[scale], [scale], [1.0]])
        self._maps = cv2.initUndistortRectifyMap(
            intrinsics(camera),
            np.asarray(camera.distortion, dtype=float),
            None,
            fine_matrix,
            fine,
            cv2.CV_16SC2,
        )

    def __call__(self, frame: Frame) -> Frame:
        """The frame as the network's camera would have seen it.

        Raises:
            CameraError: the frame is not the configured size.
        """
        height, width = frame.rgb.shape[:2]
        if (width, height) != self._size:
            raise CameraError(
                f"a {width} x {height} frame from a camera configured as "
                f"{self._size[0]} x {self._size[1]} (camera.width_px, camera.height_px)"
            )
        fine = cv2.remap(frame.rgb, *self._maps, interpolation=cv2.INTER_LINEAR)
        rgb = cv2.resize(fine, self._network_size, interpolation=cv2.INTER_AREA)
        return Frame(frame.stamp_s, rgb)


def intrinsics(camera: CameraConfig) -> np.ndarray:
    """The camera matrix of a pinhole with its principal point at the image centre."""
    focal = camera.focal_px
    return np.array(
        [[focal, 0.0, camera.width_px / 2.0], [0.0, focal, camera.height_px / 2.0], [0.0, 0.0, 1.0]]
    )


class NetworkCamera:
    """A camera source seen through :class:`NetworkView` (what the loop is given)."""

    def __init__(self, source: AiDeckCamera | VideoCaptureCamera, view: NetworkView) -> None:
        self.source = source
        self._view = view

    def latest(self) -> Frame | None:
        """The newest frame in the network's view, or None before the first."""
        frame = self.source.latest()
        return None if frame is None else self._view(frame)
