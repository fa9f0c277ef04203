"""Benchmark of the ``sim.sitl`` stand-ins, measured with the real clients.

Starts ``python -m sim.sitl`` (configs/sitl.yaml's ports), then measures: cflib's connect
to ``connected`` with an empty TOC cache and from the cache (medians of 5, and their
ratio); the link's round trip, a parameter write until cflib has its echo (median and
p99 of 50, on loopback: the host stack and the stand-in, no radio); a 20 ms log block's
period from the onboard timestamps and on the host (median and p99 of the intervals over
3 s); the OptiTrack frames' rate and their largest
distance from the simulator's truth over 2 s (the vehicle at rest); the AI-deck's frame
rate and image sizes in both formats.
"""

from __future__ import annotations

import logging
import struct
import tempfile
import threading
import time
from pathlib import Path

import cflib.crtp
import motioncapture
import numpy as np
from cflib.cpx import CPX, CPXFunction
from cflib.cpx.transports import SocketTransport
from cflib.crazyflie import Crazyflie
from cflib.crazyflie.log import LogConfig
from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

from flight.hardware_profile import SITL_PROFILE, load_flight_profile
from sim.sitl.aideck import HEADER_FORMAT, IMAGE_MAGIC
from sim.sitl.bus import ControlClient
from sim.sitl.launch import SitlProcess

CONTROL = "tcp://127.0.0.1:19871"
REPEATS = 5
LOG_PERIOD_MS = 20
ROUND_TRIPS = 50
ROUND_TRIP_PARAM = "kalman.initialX"  # read only when the estimator is reset


def _open_link_ms(uri: str, cache: Path) -> float:
    scf = SyncCrazyflie(uri, cf=Crazyflie(rw_cache=str(cache)))
    started = time.perf_counter()
    scf.open_link()
    elapsed_ms = (time.perf_counter() - started) * 1000.0
    scf.close_link()
    return elapsed_ms


def _round_trips_ms(uri: str) -> np.ndarray:
    echoed = threading.Event()
    times_ms = []
    with SyncCrazyflie(uri, cf=Crazyflie()) as scf:
        scf.wait_for_params()
        group, name = ROUND_TRIP_PARAM.split(".")
        scf.cf.param.add_update_callback(group=group, name=name, cb=lambda *_: echoed.set())
        for index in range(ROUND_TRIPS):
            echoed.clear()
            started = time.perf_counter()
            scf.cf.param.set_value(ROUND_TRIP_PARAM, 0.001 * (index % 2))
            if not echoed.wait(1.0):
                raise RuntimeError(f"no echo of the write to {ROUND_TRIP_PARAM} within 1 s")
            times_ms.append((time.perf_counter() - started) * 1000.0)
    return np.array(times_ms)


def _log_intervals_ms(uri: str) -> tuple[np.ndarray, np.ndarray]:
    received: list[tuple[int, float]] = []
    with SyncCrazyflie(uri, cf=Crazyflie()) as scf:
        block = LogConfig("bench", period_in_ms=LOG_PERIOD_MS)
        block.add_variable("stateEstimate.z", "float")
        block.data_received_cb.add_callback(
            lambda stamp, _, __: received.append((stamp, time.perf_counter()))
        )
        scf.cf.log.add_config(block)
        block.start()
        time.sleep(3.0)
        block.stop()
    onboard = np.diff([stamp for stamp, _ in received]).astype(float)
    host = np.diff([host for _, host in received]) * 1000.0
    return onboard, host


def _mocap(truth: list[float]) -> tuple[float, float]:
    profile = load_flight_profile(SITL_PROFILE)
    client = motioncapture.connect(
        "optitrack",
        {"hostname": profile.mocap.host, "port_command": str(profile.mocap.port_command)},
    )
    errors, started = [], time.perf_counter()
    while time.perf_counter() - started < 2.0:
        client.waitForNextFrame()
        body = client.rigidBodies[profile.mocap.rigid_body]
        errors.append(float(np.linalg.norm(np.asarray(body.position) - truth)))
    return len(errors) / (time.perf_counter() - started), max(errors) * 1000.0


def _camera(control: ControlClient) -> dict[str, float]:
    host, port = load_flight_profile(SITL_PROFILE).camera.tcp_address
    cpx = CPX(SocketTransport(host, port))
    header_bytes = struct.calcsize(HEADER_FORMAT)
    figures: dict[str, float] = {}
    try:
        for name in ("jpeg", "raw"):
            control.request("camera-format", format=name)
            headers = []
            started = time.perf_counter()
            while time.perf_counter() - started < 2.0:
                packet = cpx.receivePacket(CPXFunction.APP, timeout=5.0)
                if len(packet.data) == header_bytes and packet.data[0] == IMAGE_MAGIC:
                    headers.append(struct.unpack(HEADER_FORMAT, packet.data))
            figures[f"camera_{name}_fps"] = len(headers) / 2.0
            figures[f"camera_{name}_image_kb"] = headers[-1][5] / 1000.0
    finally:
        control.request("camera-format", format="jpeg")
        cpx.close()
    return figures


def run() -> dict[str, float]:
    """Start the stand-ins, measure, stop them."""
    logging.basicConfig(level=logging.ERROR)
    cflib.crtp.init_drivers()
    uri = load_flight_profile(SITL_PROFILE).radio.uri
    with tempfile.TemporaryDirectory() as folder:
        sitl = SitlProcess(Path(folder) / "sitl.log", "--mocap-noise-mm", "0.1")
        try:
            control = ControlClient(CONTROL)
            fresh = [_open_link_ms(uri, Path(folder) / f"fresh{i}") for i in range(REPEATS)]
            cached = [_open_link_ms(uri, Path(folder) / "fresh0") for _ in range(REPEATS)]
            round_trips = _round_trips_ms(uri)
            onboard, host = _log_intervals_ms(uri)
            mocap_hz, mocap_error_mm = _mocap(control.request("status")["position_m"])
            camera = _camera(control)
        finally:
            sitl.stop()
    return {
        "connect_fresh_ms": float(np.median(fresh)),
        "connect_cached_ms": float(np.median(cached)),
        "connect_fresh_over_cached": float(np.median(fresh) / np.median(cached)),
        "link_round_trip_median_ms": float(np.median(round_trips)),
        "link_round_trip_p99_ms": float(np.percentile(round_trips, 99)),
        "log_period_requested_ms": float(LOG_PERIOD_MS),
        "log_period_onboard_median_ms": float(np.median(onboard)),
        "log_period_onboard_mean_ms": float(np.mean(onboard)),
        "log_period_host_median_ms": float(np.median(host)),
        "log_period_host_p99_ms": float(np.percentile(host, 99)),
        "mocap_rate_hz": mocap_hz,
        "mocap_error_max_mm": mocap_error_mm,
        **camera,
    }
