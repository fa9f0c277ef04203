"""The stand-ins' own bus (ZeroMQ on loopback): the simulator's truth, faults, control.

The simulator process publishes the vehicle's true state (topic ``truth``), the faults
and settings for the other stand-ins (``fault``, ``camera``) and when the navigation
began (``navigation``: the faults given at start-up count from it); it answers
requests on a REP socket (:class:`ControlClient`): ``status``, ``link-stats`` (the
setpoint stream and the mocap forwarding as they arrived), ``fault``,
``camera-format``, ``reboot``, ``reset`` (back on the floor at the start, rebooted,
a charged battery, no faults)
and ``shutdown``.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import zmq

from flight.faults import Fault, FaultSchedule

TRUTH, FAULT, CAMERA, NAVIGATION = b"truth", b"fault", b"camera", b"navigation"
_TRUTH_FORMAT = "<16d"


@dataclass(frozen=True)
class Truth:
    """The simulated vehicle's true state at simulated time ``time_s``."""

    time_s: float
    position_m: np.ndarray
    quat_xyzw: np.ndarray
    velocity_mps: np.ndarray
    body_rates_radps: np.ndarray
    motors_running: bool
    collided: bool

    def pack(self) -> bytes:
        """The message body."""
        return struct.pack(
            _TRUTH_FORMAT,
            self.time_s,
            *self.position_m,
            *self.quat_xyzw,
            *self.velocity_mps,
            *self.body_rates_radps,
            float(self.motors_running),
            float(self.collided),
        )

    @staticmethod
    def unpack(body: bytes) -> Truth:
        """The inverse of :meth:`pack`."""
        values = struct.unpack(_TRUTH_FORMAT, body)
        return Truth(
            values[0],
            np.array(values[1:4]),
            np.array(values[4:8]),
            np.array(values[8:11]),
            np.array(values[11:14]),
            bool(values[14]),
            bool(values[15]),
        )


def drain(
    socket: zmq.Socket[Any], target: str, faults: FaultSchedule
) -> Iterator[tuple[bytes, bytes]]:
    """Every message waiting on a bus subscriber, without blocking. Faults for ``target``
    (``mocap``, ``camera``) go into ``faults`` (``{"clear": true}`` empties it), and the
    navigation's start starts their clock; the other messages are yielded as (topic, body)."""
    while True:
        try:
            topic, body = socket.recv_multipart(zmq.NOBLOCK)
        except zmq.Again:
            return
        if topic == NAVIGATION:
            faults.start(float(json.loads(body)["started_s"]))
            continue
        if topic != FAULT:
            yield topic, body
            continue
        raw = json.loads(body)
        if raw.get("clear"):
            faults.clear()
        elif (fault := Fault.from_dict(raw)).target == target:
            faults.add(fault)


def subscriber(context: zmq.Context[Any], endpoint: str) -> zmq.Socket[Any]:
    """A SUB socket on the bus, subscribed to every topic."""
    socket = context.socket(zmq.SUB)
    socket.setsockopt(zmq.LINGER, 0)
    socket.setsockopt(zmq.SUBSCRIBE, b"")
    socket.connect(endpoint)
    return socket


class ControlClient:
    """Requests to a running ``sim.sitl`` (a fresh REQ socket per request, so a timeout
    never leaves it stuck)."""

    def __init__(self, endpoint: str, timeout_s: float = 5.0) -> None:
        self._endpoint = endpoint
        self._timeout_ms = int(timeout_s * 1000)
        self._context: zmq.Context[Any] = zmq.Context.instance()

    def request(self, command: str, **arguments: Any) -> dict[str, Any]:
        """Send one command; its JSON answer.

        Raises:
            TimeoutError: no answer within the timeout.
            RuntimeError: the simulator refused the command (the message says why).
        """
        socket = self._context.socket(zmq.REQ)
        socket.setsockopt(zmq.LINGER, 0)
        socket.setsockopt(zmq.RCVTIMEO, self._timeout_ms)
        try:
            socket.connect(self._endpoint)
            socket.send_string(json.dumps({"command": command, **arguments}))
            try:
                answer: dict[str, Any] = json.loads(socket.recv_string())
            except zmq.Again:
                raise TimeoutError(
                    f"sim.sitl at {self._endpoint} did not answer {command!r}"
                ) from None
        finally:
            socket.close()
        if "error" in answer:
            raise RuntimeError(answer["error"])
        return answer
