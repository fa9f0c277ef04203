"""OptiTrack (or any libmotioncapture system) as a :class:`flight.interfaces.PoseSource`.

A thread of its own waits for each frame, stamps the configured rigid body's pose with
the host clock at its arrival and hands it to the listeners (the Crazyflie forwards it
with ``send_extpose`` at once). The rate and the staleness are kept; the frame
convention is checked on the first poses: the project's world is Z up with the rigid
body's x axis forward, and a level body seen in Motive's Y-up default is tilted by 90
degrees.
"""

from __future__ import annotations

import socket
import struct
import threading
import time
from collections import deque
from collections.abc import Callable

import motioncapture
import numpy as np

from flight.frames import tilt_rad
from flight.hardware_profile import MocapConfig
from flight.realtime import MOCAP_PRIORITY, make_realtime
from flight.types import Pose

RATE_WINDOW_S = 1.0
CONNECT_TIMEOUT_S = 4.0
STOP_TIMEOUT_S = 1.0
"""How long :meth:`MocapPoseSource.stop` waits for the reader to leave the client's wait
for a frame. A reader still inside it when the interpreter exits aborts the process as it
takes the GIL back (pybind11's release ends in ``std::terminate``)."""
NAT_CONNECT = 0
NAT_PING = b"Ping\0"
"""NatNet's connect request and the payload its SDK clients send with it."""
Z_UP_TILT_RAD = np.radians(45.0)


class MocapError(RuntimeError):
    """The mocap system could not be reached or does not show the rigid body as needed."""


class MocapPoseSource:
    """The latest pose of one rigid body, its rate and its age."""

    def __init__(self, config: MocapConfig, now_s: Callable[[], float]) -> None:
        self._config = config
        self._now_s = now_s
        self._latest: Pose | None = None
        self._stamps: deque[float] = deque()
        self._frames_without_body = 0
        self._listeners: list[Callable[[Pose], None]] = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    def start(self) -> None:
        """Connect and start reading frames.

        Raises:
            MocapError: the server did not answer within ``CONNECT_TIMEOUT_S``. Its command
                port is asked first (:func:`_ask_server`): libmotioncapture waits forever
                for an answer, holding the interpreter, so nothing else could report it.
        """
        config = self._config
        _ask_server(config.host, config.port_command)
        clients: list[object] = []

        def connect() -> None:
            options = {"hostname": config.host, "port_command": str(config.port_command)}
            clients.append(motioncapture.connect(config.system, options))

        connecting = threading.Thread(target=connect, daemon=True)
        connecting.start()
        connecting.join(CONNECT_TIMEOUT_S)
        if not clients:
            raise MocapError(
                f"no {config.system} server answered at {config.host}:{config.port_command} "
                f"within {CONNECT_TIMEOUT_S} s (is Motive streaming, with unicast or multicast "
                "to this machine?)"
            )
        self._thread = threading.Thread(target=self._read, args=(clients[0],), daemon=True)
        self._thread.start()

    def add_listener(self, listener: Callable[[Pose], None]) -> None:
        """Call ``listener(pose)`` on the reader thread for every pose that arrives."""
        self._listeners = [*self._listeners, listener]

    def remove_listener(self, listener: Callable[[Pose], None]) -> None:
        """Stop calling ``listener`` (from any thread)."""
        self._listeners = [known for known in self._listeners if known != listener]

    def stop(self) -> None:
        """Stop reading: the thread ends at the next frame, waited for up to
        ``STOP_TIMEOUT_S``."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(STOP_TIMEOUT_S)

    def latest(self) -> Pose | None:
        """The newest pose, or None before the first."""
        with self._lock:
            return self._latest

    @property
    def rate_hz(self) -> float:
        """Poses of the rigid body per second over the last second."""
        now_s = self._now_s()
        with self._lock:
            return sum(1 for stamp in self._stamps if stamp > now_s - RATE_WINDOW_S) / RATE_WINDOW_S

    @property
    def age_s(self) -> float:
        """Time since the newest pose (inf before any)."""
        latest = self.latest()
        return float("inf") if latest is None else self._now_s() - latest.stamp_s

    def wait_for_pose(self, timeout_s: float) -> Pose:
        """The first pose, checked for the frame convention.

        Raises:
            MocapError: no pose of the rigid body in time, or it looks Y-up.
        """
        deadline = time.monotonic() + timeout_s
        while (pose := self.latest()) is None:
            if time.monotonic() > deadline:
                raise MocapError(
                    f"no pose of rigid body {self._config.rigid_body!r} in {timeout_s} s "
                    f"({self._frames_without_body} frames without it: check its name in Motive)"
                )
            time.sleep(0.01)
        if tilt_rad(pose.quat_xyzw) > Z_UP_TILT_RAD:
            raise MocapError(
                f"rigid body {self._config.rigid_body!r} is tilted "
                f"{np.degrees(tilt_rad(pose.quat_xyzw)):.0f} degrees: the stream looks Y-up; "
                "set Motive's streaming Up Axis to Z"
            )
        return pose

    def _read(self, client: object) -> None:
        make_realtime(MOCAP_PRIORITY)  # where allowed: poses forwarded the moment they arrive
        name = self._config.rigid_body
        while not self._stop.is_set():
            client.waitForNextFrame()  # type: ignore[attr-defined]
            stamp_s = self._now_s()
            body = client.rigidBodies.get(name)  # type: ignore[attr-defined]
            if body is None:
                self._frames_without_body += 1
                continue
            rotation = body.rotation
            pose = Pose(
                stamp_s,
                np.asarray(body.position, dtype=float),
                np.array([rotation.x, rotation.y, rotation.z, rotation.w]),
            )
            with self._lock:
                self._latest = pose
                self._stamps.append(stamp_s)
                while self._stamps and self._stamps[0] < stamp_s - RATE_WINDOW_S:
                    self._stamps.popleft()
            for listener in self._listeners:
                listener(pose)


def _ask_server(host: str, port_command: int) -> None:
    """Send NatNet's connect request to the command port and wait for any answer (Motive
    answers ``NAT_CONNECT``, message 0, with its server info, message 1).

    Raises:
        MocapError: no answer within ``CONNECT_TIMEOUT_S``, or the port refused it.
    """
    request = struct.pack("<HH", NAT_CONNECT, len(NAT_PING)) + NAT_PING
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.settimeout(CONNECT_TIMEOUT_S)
        try:
            probe.sendto(request, (host, port_command))
            probe.recvfrom(4096)
        except OSError as error:
            why = "no answer" if isinstance(error, TimeoutError) else type(error).__name__
            raise MocapError(
                f"no mocap server at {host}:{port_command} ({why} in {CONNECT_TIMEOUT_S} s): "
                "is Motive streaming (NatNet, unicast or multicast to this computer), and is "
                "mocap.host its address?"
            ) from None
