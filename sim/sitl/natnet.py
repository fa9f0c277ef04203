"""The OptiTrack stand-in: a NatNet 3.0 server as libmotioncapture 1.1's backend expects.

On its command port it answers ``NAT_CONNECT`` with the server info (NatNet 3.0.0.0,
unicast, the data port, a 1 MHz clock) and ``NAT_REQUEST_MODELDEF`` with one rigid
body. Frames of data go, at the configured rate, to the data port of every host that
connected, with the rigid body's pose from the simulator's truth: delayed by the
latency, with Gaussian noise, and lost in the configured share of frames (the
tracking-valid flag cleared, as when markers are occluded).

Faults: ``mocap-dropout`` (occluded: frames without a valid body; silent: no frames)
and ``mocap-jump`` (the pose offset by dx, dy, dz). With ``up_axis: y`` the frames are
in Motive's default Y-up convention (x, z, -y) instead of the Z-up one a Crazyflie lab
streams.
"""

from __future__ import annotations

import collections
import contextlib
import socket
import struct
import time
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import zmq

from flight.faults import FaultSchedule
from flight.frames import quat_multiply
from sim.sitl.bus import TRUTH, Truth, drain, subscriber

NAT_CONNECT, NAT_SERVERINFO, NAT_REQUEST_MODELDEF, NAT_MODELDEF, NAT_FRAMEOFDATA = 0, 1, 4, 5, 7
NATNET_VERSION = (3, 0, 0, 0)
CLOCK_HZ = 1_000_000
RIGID_BODY_ID = 1
HISTORY_S = 1.0
TRACKING_VALID = 0x01
Y_UP_QUAT = np.array([-np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)])
"""The turn from Z-up to Y-up coordinates: (x, y, z) -> (x, z, -y)."""


@dataclass(frozen=True)
class MocapSettings:
    """What the OptiTrack stand-in serves."""

    host: str
    port_command: int
    rigid_body: str
    rate_hz: float = 120.0
    noise_m: float = 0.0003
    noise_rad: float = 0.001
    latency_s: float = 0.004
    dropout_percent: float = 0.0
    up_axis: Literal["z", "y"] = "z"
    seed: int = 0
    frames_endpoint: str | None = None
    """Where to push each sent pose's position bytes and send time (``sim.sitl.radio``)."""

    @property
    def port_data(self) -> int:
        """The data port: the command port + 1, as Motive's defaults 1510 and 1511."""
        return self.port_command + 1


def server_info(port_data: int) -> bytes:
    """``NAT_SERVERINFO``: application name and version, NatNet version, clock, data port."""
    body = struct.pack(
        "<256s4B4BQH?4B",
        b"sim.sitl OptiTrack stand-in",
        *NATNET_VERSION,
        *NATNET_VERSION,
        CLOCK_HZ,
        port_data,
        False,
        0,
        0,
        0,
        0,
    )
    return struct.pack("<HH", NAT_SERVERINFO, len(body)) + body


def model_definitions(rigid_body: str) -> bytes:
    """``NAT_MODELDEF`` with one rigid body, no offset and no markers (NatNet 3.0 layout)."""
    body = struct.pack("<ii", 1, 1)  # one dataset, of type rigid body
    body += rigid_body.encode() + b"\0"
    body += struct.pack("<ii3fi", RIGID_BODY_ID, -1, 0.0, 0.0, 0.0, 0)
    return struct.pack("<HH", NAT_MODELDEF, len(body)) + body


def frame_of_data(
    number: int,
    position_m: np.ndarray,
    quat_xyzw: np.ndarray,
    valid: bool,
    exposure_ticks: int,
    transmit_ticks: int,
    timestamp_s: float,
) -> bytes:
    """``NAT_FRAMEOFDATA`` with one rigid body (NatNet 3.0 layout)."""
    body = struct.pack("<iii", number, 0, 0)  # frame, marker sets, other markers
    body += struct.pack("<i", 1)
    body += struct.pack(
        "<i3f4ffh", RIGID_BODY_ID, *position_m, *quat_xyzw, 0.0, TRACKING_VALID if valid else 0
    )
    body += struct.pack("<iiii", 0, 0, 0, 0)  # skeletons, labeled markers, force plates, devices
    body += struct.pack("<IId", 0, 0, timestamp_s)
    body += struct.pack("<QQQh", exposure_ticks, transmit_ticks - 100, transmit_ticks, 0)
    return struct.pack("<HH", NAT_FRAMEOFDATA, len(body)) + body


class NatNetServer:
    """Serves NatNet until its stop flag is set."""

    def __init__(self, settings: MocapSettings, bus: str, faults: FaultSchedule) -> None:
        self.settings = settings
        self._faults = faults
        self._rng = np.random.default_rng(settings.seed)
        self._command = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._command.bind((settings.host, settings.port_command))
        self._data = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._clients: set[str] = set()
        self._bus = subscriber(zmq.Context.instance(), bus)
        self._history: collections.deque[Truth] = collections.deque()
        self._frame = 0
        self._frames: zmq.Socket[Any] | None = None
        if settings.frames_endpoint is not None:
            self._frames = zmq.Context.instance().socket(zmq.PUSH)
            self._frames.setsockopt(zmq.LINGER, 0)
            self._frames.setsockopt(zmq.SNDHWM, 1000)
            self._frames.connect(settings.frames_endpoint)

    def serve(self, stopped: Any) -> None:
        """Answer commands and send frames until ``stopped()`` is true; then close."""
        poller = zmq.Poller()
        poller.register(self._bus, zmq.POLLIN)
        poller.register(self._command, zmq.POLLIN)
        period_s = 1.0 / self.settings.rate_hz
        next_frame_s = time.monotonic()
        try:
            while not stopped():
                wait_ms = max(0.0, (next_frame_s - time.monotonic()) * 1000.0)
                for item, _ in poller.poll(int(wait_ms)):
                    if item is self._bus:
                        self._read_bus()
                    else:
                        self._answer_command()
                now = time.monotonic()
                if now >= next_frame_s:
                    self._send_frame(now)
                    next_frame_s = max(next_frame_s + period_s, now)
        finally:
            self._bus.close()
            self._command.close()
            self._data.close()
            if self._frames is not None:
                self._frames.close()

    def _read_bus(self) -> None:
        for topic, body in drain(self._bus, "mocap", self._faults):
            if topic == TRUTH:
                truth = Truth.unpack(body)
                self._history.append(truth)
                while self._history[0].time_s < truth.time_s - HISTORY_S:
                    self._history.popleft()

    def _answer_command(self) -> None:
        message, sender = self._command.recvfrom(1024)
        if len(message) < 4:
            return
        message_id = struct.unpack_from("<H", message)[0]
        if message_id == NAT_CONNECT:
            self._clients.add(sender[0])
            self._command.sendto(server_info(self.settings.port_data), sender)
        elif message_id == NAT_REQUEST_MODELDEF:
            self._command.sendto(model_definitions(self.settings.rigid_body), sender)

    def _send_frame(self, wall_s: float) -> None:
        if not self._history or not self._clients:
            return
        latest = self._history[-1]
        truth = next(
            (
                t
                for t in reversed(self._history)
                if t.time_s <= latest.time_s - self.settings.latency_s
            ),
            self._history[0],
        )
        now_s = latest.time_s
        dropout = self._faults.active("mocap-dropout", now_s)
        if dropout is not None and dropout.values.get("mode") == "silent":
            return
        valid = dropout is None and self._rng.uniform(0.0, 100.0) >= self.settings.dropout_percent
        position, quat = self._measured(truth)
        jump = self._faults.active("mocap-jump", now_s)
        if jump is not None:
            position = position + np.array([jump.number(k) for k in ("dx", "dy", "dz")])
        if self.settings.up_axis == "y":
            position = np.array([position[0], position[2], -position[1]])
            quat = quat_multiply(quat_multiply(Y_UP_QUAT, quat), Y_UP_QUAT * [-1, -1, -1, 1])
        transmit = int(wall_s * CLOCK_HZ)
        exposure = transmit - int((latest.time_s - truth.time_s) * CLOCK_HZ)
        datagram = frame_of_data(
            self._frame, position, quat, valid, exposure, transmit, truth.time_s
        )
        self._frame += 1
        for host in self._clients:
            self._data.sendto(datagram, (host, self.settings.port_data))
        if self._frames is not None and valid:
            key = struct.pack("<3f", *position)
            with contextlib.suppress(zmq.Again):
                self._frames.send(key + struct.pack("<d", time.monotonic()), zmq.NOBLOCK)

    def _measured(self, truth: Truth) -> tuple[np.ndarray, np.ndarray]:
        position = truth.position_m + self._rng.normal(0.0, self.settings.noise_m, 3)
        half_angles = 0.5 * self._rng.normal(0.0, self.settings.noise_rad, 3)
        nudge = np.append(half_angles, 1.0)
        quat = quat_multiply(nudge / np.linalg.norm(nudge), truth.quat_xyzw)
        return position, quat / np.linalg.norm(quat)
