"""``python -m flight.perception_worker``: the network in a process of its own, behind ZeroMQ.

The flight process sends each decision's image and state on a REQ socket and waits at
most its timeout, so the setpoint stream and the mocap forwarding never wait on torch;
the worker may run on another machine (``--bind tcp://0.0.0.0:5560`` there, and
``perception.endpoint: tcp://HOST:5560`` in the flight profile).

Messages: a request is two frames, a JSON header (``goal_heading_m``,
``velocity_heading_mps``, ``yaw_rate_radps``, ``shape``) and the RGB bytes; or one frame
``{"ping": true}``. The reply is JSON: ``waypoint`` ``[x, y, z, yaw]`` (heading frame)
and ``latency_ms``, the model's ``model_sha256`` for a ping, or ``error``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import zmq
from zmq.auth.thread import ThreadAuthenticator
from zmq.utils.monitor import recv_monitor_message

from flight.child_process import first_line
from flight.cli import ArgumentParser
from flight.faults import POLICY_STALL_S, Fault, FaultError, parse_fault
from flight.types import Observation, Waypoint
from flight.worker_keys import KeysError, client_keys, is_loopback, make_keys, server_keys

READY = "perception worker ready:"
START_TIMEOUT_S = 120.0
TORCH_THREADS = 1
"""One decision on one thread: 4 to 13 ms, where torch's default threads took 4 to 300 ms
with other work on a 2-core laptop."""
SPAWNED_NICENESS = 5
"""A worker spawned by flight.fly runs this much nicer than it (lowering is always allowed)."""
HANDSHAKE_FAILURES = (
    zmq.EVENT_HANDSHAKE_FAILED_NO_DETAIL
    | zmq.EVENT_HANDSHAKE_FAILED_PROTOCOL
    | zmq.EVENT_HANDSHAKE_FAILED_AUTH
)
"""The socket events of a client that could not connect (no or other keys)."""
MAX_REQUEST_BYTES = 8 * 1024 * 1024
"""The largest request the worker reads (a 324 x 324 RGB frame is 0.3 MB); ZeroMQ drops
the connection of a peer that sends more."""


class PerceptionError(RuntimeError):
    """The worker did not answer in time or answered with an error."""


def serve(
    bind: str, model_path: Path | None, faults: Sequence[Fault] = (), keys: Path | None = None
) -> None:
    """Answer requests until interrupted; print the ready line with the bound endpoint.

    ``faults`` (``policy-nan``, ``policy-timeout``; ``at`` counts from the first waypoint
    asked for) rehearse a failing network: a NaN waypoint, or an answer that comes too
    late for any client timeout. With ``keys`` the socket is a CURVE server that answers
    only the clients whose public keys are in that folder; each client it refuses is
    printed and counted (``refused_clients`` in a ping's answer)."""
    from perception.files import SHIPPED_MODEL, file_sha256
    from perception.model import load_model
    from perception.policy import LearnedPolicy, use_threads

    use_threads(TORCH_THREADS)
    path = Path(model_path or SHIPPED_MODEL)
    answers = _Answers(LearnedPolicy(load_model(path)), file_sha256(path), faults)
    context: zmq.Context[Any] = zmq.Context.instance()
    socket = _server_socket(context, keys)
    monitor = socket.get_monitor_socket(HANDSHAKE_FAILURES)
    socket.bind(bind)
    print(f"{READY} {socket.getsockopt_string(zmq.LAST_ENDPOINT)} model {path}", flush=True)
    poller = zmq.Poller()
    poller.register(socket, zmq.POLLIN)
    poller.register(monitor, zmq.POLLIN)
    while True:
        ready = dict(poller.poll())
        if monitor in ready:
            event = recv_monitor_message(monitor)
            answers.refused_clients += 1
            print(f"perception worker: refused a client ({event['event']!r})", file=sys.stderr)
        if socket in ready:
            socket.send_string(json.dumps(answers.answer(socket.recv_multipart())))


def _server_socket(context: zmq.Context[Any], keys: Path | None) -> zmq.Socket[Any]:
    """The worker's REP socket: a size limit on requests and, with ``keys``, CURVE."""
    socket: zmq.Socket[Any] = context.socket(zmq.REP)
    socket.setsockopt(zmq.LINGER, 0)
    socket.setsockopt(zmq.MAXMSGSIZE, MAX_REQUEST_BYTES)
    if keys is not None:
        authenticator = ThreadAuthenticator(context)
        authenticator.start()
        authenticator.configure_curve(domain="*", location=str(keys))
        socket.curve_publickey, socket.curve_secretkey = server_keys(keys)
        socket.curve_server = True
    return socket


class _WaypointModel(Protocol):
    """What the worker asks of the learned policy (``perception.policy.LearnedPolicy``)."""

    def waypoint(
        self,
        rgb: np.ndarray,
        goal_heading_m: np.ndarray,
        velocity_heading_mps: np.ndarray,
        yaw_rate_radps: float,
    ) -> Waypoint: ...


class _Answers:
    """The worker's answer to each request: a ping's status, or the waypoint for a frame
    (with the rehearsed faults); a request it cannot serve gets an error and is counted."""

    def __init__(self, policy: _WaypointModel, model_sha256: str, faults: Sequence[Fault]) -> None:
        self._policy = policy
        self._sha256 = model_sha256
        self._faults = faults
        self._first_request_s: float | None = None
        self.refused = 0
        self.refused_clients = 0

    def answer(self, frames: list[bytes]) -> dict[str, Any]:
        try:
            header = _header(frames)
            if header.get("ping"):
                return {
                    "ready": True,
                    "model_sha256": self._sha256,
                    "refused": self.refused,
                    "refused_clients": self.refused_clients,
                }
            return self._waypoint(header, frames)
        except Exception as error:  # a request it cannot serve is answered; the worker goes on
            self.refused += 1
            return {"error": f"bad request: {type(error).__name__}: {error}"}

    def _waypoint(self, header: dict[str, Any], frames: list[bytes]) -> dict[str, Any]:
        started = time.perf_counter()
        if self._first_request_s is None:
            self._first_request_s = started
        since_s = started - self._first_request_s
        if self._faulty("policy-timeout", since_s):
            time.sleep(POLICY_STALL_S)
        rgb = np.frombuffer(frames[1], np.uint8).reshape(header["shape"])
        waypoint = self._policy.waypoint(
            rgb,
            np.array(header["goal_heading_m"]),
            np.array(header["velocity_heading_mps"]),
            float(header["yaw_rate_radps"]),
        )
        if self._faulty("policy-nan", since_s):
            waypoint = Waypoint(np.full(3, np.nan), float("nan"))
        return {
            "waypoint": waypoint.as_array().tolist(),
            "latency_ms": (time.perf_counter() - started) * 1000.0,
        }

    def _faulty(self, kind: str, since_s: float) -> bool:
        return any(fault.kind == kind and fault.active(since_s) for fault in self._faults)


def _header(frames: list[bytes]) -> dict[str, Any]:
    """The request's JSON header (its first frame), which must be an object."""
    header = json.loads(frames[0])
    if not isinstance(header, dict):
        raise ValueError(f"the header must be a JSON object, got {type(header).__name__}")
    return header


class RemotePolicy:
    """The learned policy in a worker, as a :class:`flight.interfaces.Policy`.

    A request that times out closes its socket (a REQ socket cannot go on after a lost
    reply) and the next one opens a fresh one. With ``keys`` (a folder of
    :mod:`flight.worker_keys`) the connection is CURVE-encrypted and authenticated.
    """

    name = "learned"
    needs_image = True

    def __init__(self, endpoint: str, timeout_s: float, keys: Path | None = None) -> None:
        self.endpoint = endpoint
        self._keys = None if keys is None else client_keys(keys)
        self._timeout_ms = int(timeout_s * 1000)
        self._context: zmq.Context[Any] = zmq.Context.instance()
        self._socket: zmq.Socket[Any] | None = None
        self.latencies_ms: list[float] = []

    def ping(self) -> dict[str, Any]:
        """The worker's answer to a ping (its model's SHA-256).

        Raises:
            PerceptionError: no answer in time.
        """
        return self._request([json.dumps({"ping": True}).encode()])

    def propose(self, observation: Observation) -> Waypoint:
        """The network's waypoint for ``observation``.

        Raises:
            PerceptionError: no frame, no answer in time, an error or a non-finite waypoint.
        """
        if observation.image is None:
            raise PerceptionError("no camera frame to decide on")
        rgb = np.ascontiguousarray(observation.image.rgb, dtype=np.uint8)
        header = {
            "goal_heading_m": observation.goal_heading_m.tolist(),
            "velocity_heading_mps": observation.velocity_heading_mps.tolist(),
            "yaw_rate_radps": observation.yaw_rate_radps,
            "shape": list(rgb.shape),
        }
        answer = self._request([json.dumps(header).encode(), rgb.tobytes()])
        waypoint = np.asarray(answer["waypoint"], dtype=float)
        if waypoint.shape != (4,) or not np.isfinite(waypoint).all():
            raise PerceptionError(f"the worker proposed a bad waypoint {answer['waypoint']}")
        self.latencies_ms.append(float(answer["latency_ms"]))
        return Waypoint(waypoint[:3], float(waypoint[3]))

    def close(self) -> None:
        """Close the socket."""
        if self._socket is not None:
            self._socket.close()
            self._socket = None

    def _request(self, frames: list[bytes]) -> dict[str, Any]:
        if self._socket is None:
            self._socket = self._context.socket(zmq.REQ)
            self._socket.setsockopt(zmq.LINGER, 0)
            self._socket.setsockopt(zmq.RCVTIMEO, self._timeout_ms)
            if self._keys is not None:
                self._socket.curve_publickey = self._keys.public
                self._socket.curve_secretkey = self._keys.secret
                self._socket.curve_serverkey = self._keys.server_public
            self._socket.connect(self.endpoint)
        self._socket.send_multipart(frames)
        try:
            answer: dict[str, Any] = json.loads(self._socket.recv_string())
        except zmq.Again:
            self.close()
            raise PerceptionError(
                f"the perception worker at {self.endpoint} did not answer in {self._timeout_ms} ms"
            ) from None
        if "error" in answer:
            raise PerceptionError(f"the perception worker refused: {answer['error']}")
        return answer


class WorkerProcess:
    """A worker started on this machine (``perception.endpoint: spawn``), on loopback;
    with ``keys`` it also answers only the clients whose keys are in that folder."""

    def __init__(self, model: Path | None, keys: Path | None = None) -> None:
        command = [sys.executable, "-m", "flight.perception_worker", "--bind", "tcp://127.0.0.1:*"]
        if model is not None:
            command += ["--model", str(model)]
        if keys is not None:
            command += ["--keys", str(keys)]
        self.process = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
        # Below the flight's own process: a decision may wait, the setpoints may not.
        os.setpriority(os.PRIO_PROCESS, self.process.pid, SPAWNED_NICENESS)
        self.endpoint = self._wait_ready()

    def _wait_ready(self) -> str:
        line = first_line(self.process, START_TIMEOUT_S)
        if not line.startswith(READY):
            self.stop()
            raise PerceptionError("the perception worker did not start (see its messages above)")
        return line.split()[3]

    def stop(self) -> None:
        """Stop the worker."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(5.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def main(argv: list[str] | None = None) -> int:
    """Serve until interrupted."""
    parser = ArgumentParser(prog="python -m flight.perception_worker", description=__doc__)
    parser.add_argument("--bind", default="tcp://127.0.0.1:5560", help="ZeroMQ endpoint to bind")
    parser.add_argument("--model", type=Path, help="model file (default: the shipped one)")
    parser.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="KIND[:at=S,ms=MS]",
        help="rehearse a failing network (repeatable): policy-nan, policy-timeout; "
        "at counts from the first waypoint asked for",
    )
    parser.add_argument(
        "--keys",
        type=Path,
        metavar="DIR",
        help="answer only the clients whose keys are in DIR (CURVE); needed to bind beyond "
        "this machine",
    )
    parser.add_argument(
        "--make-keys", type=Path, metavar="DIR", help="write a worker and a client key pair"
    )
    args = parser.parse_args(argv)
    if args.make_keys is not None:
        try:
            make_keys(args.make_keys)
        except KeysError as error:
            print(f"error: --make-keys: {error}", file=sys.stderr)
            return 2
        print(
            f"keys written to {args.make_keys}: give --keys {args.make_keys} to the worker "
            "and perception.keys to flight.fly; keep the *.key_secret files private"
        )
        return 0
    if args.keys is None and not is_loopback(args.bind):
        print(
            f"error: --bind {args.bind} reaches beyond this machine: give --keys DIR (make "
            "them with --make-keys DIR), or bind tcp://127.0.0.1:PORT",
            file=sys.stderr,
        )
        return 2
    if args.model is not None and not args.model.is_file():
        print(f"error: --model {args.model} is not a file", file=sys.stderr)
        return 2
    try:
        faults = [parse_fault(spec) for spec in args.fault]
        for fault in faults:
            if fault.target != "policy":
                raise FaultError(
                    f"--fault {fault.kind}: the worker injects policy-nan, policy-timeout"
                )
    except FaultError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    try:
        serve(args.bind, args.model, faults, args.keys)
    except KeysError as error:
        print(f"error: --keys: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 0
    except zmq.ZMQError as error:
        print(f"error: cannot bind {args.bind}: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
