"""The hardware path's parts on their own: image decoding, the network's view, the worker
client's timeout, the checks before take-off, the profile's validation."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
import zmq

from flight.camera import NetworkView, decode_image
from flight.camera_config import CameraConfig
from flight.config import ConfigError
from flight.hardware_profile import SITL_PROFILE, CameraStreamConfig, load_flight_profile
from flight.interfaces import Telemetry
from flight.perception_worker import PerceptionError, RemotePolicy
from flight.preflight import PreflightInputs, format_table, run_checks
from flight.realtime import LOOP_PRIORITY, realtime
from flight.types import Frame, Observation, Pose, VehicleState
from sim.aideck_sensor import bayer_mosaic
from sim.sitl.aideck import FORMAT_JPEG, FORMAT_RAW, encode_image

PROFILE = load_flight_profile(SITL_PROFILE)


def smooth_image(height: int = 64, width: int = 80) -> np.ndarray:
    y, x = np.mgrid[0:height, 0:width]
    return np.stack([x * 3 % 256, y * 4 % 256, (x + y) * 2 % 256], axis=2).astype(np.uint8)


def test_raw_bayer_and_jpeg_decode_back_to_the_image() -> None:
    rgb = smooth_image()
    raw = decode_image(bayer_mosaic(rgb).tobytes(), 80, 64, FORMAT_RAW, "color")
    assert np.abs(raw[2:-2, 2:-2].astype(int) - rgb[2:-2, 2:-2]).mean() < 3.0
    data, fmt, _ = encode_image(rgb, "jpeg", 95)
    jpeg = decode_image(data, 80, 64, fmt, "color")
    assert fmt == FORMAT_JPEG and np.abs(jpeg.astype(int) - rgb).mean() < 4.0


def test_network_view_reprojects_onto_the_training_pinhole() -> None:
    camera = CameraStreamConfig(width_px=324, height_px=324, horizontal_fov_deg=90.0)
    network = CameraConfig(width_px=128, height_px=128, horizontal_fov_deg=45.0)
    image = np.zeros((camera.height_px, camera.width_px, 3), np.uint8)
    cv2.circle(image, (162, 162), 40, (255, 255, 255), -1)  # 40 px radius at f = 162 px
    view = NetworkView(camera, network)(Frame(0.0, image))
    assert view.rgb.shape == (128, 128, 3)
    # At 45 degrees the network's focal length is 154.5 px: the disc spans ~38 px of radius.
    row = view.rgb[64, :, 0] > 127
    radius_px = row.sum() / 2.0
    assert radius_px == pytest.approx(40 * network.focal_px / camera.focal_px, abs=2.0)
    with pytest.raises(RuntimeError, match="configured as 324 x 324"):
        NetworkView(camera, network)(Frame(0.0, image[:100]))


def observation() -> Observation:
    zero = np.zeros(3)
    state = VehicleState(0.0, zero, zero, np.array([0, 0, 0, 1.0]), zero)
    return Observation(
        stamp_s=0.0,
        image=Frame(0.0, np.zeros((8, 8, 3), np.uint8)),
        goal_heading_m=np.array([1.0, 0.0, 0.0]),
        velocity_heading_mps=zero,
        yaw_rate_radps=0.0,
        state=state,
        goal_world_m=np.array([1.0, 0.0, 1.0]),
        plan_start=None,
    )


def test_remote_policy_times_out_and_recovers_with_a_fresh_socket() -> None:
    server = zmq.Context.instance().socket(zmq.ROUTER)  # takes requests, answers when it likes
    port = server.bind_to_random_port("tcp://127.0.0.1")
    policy = RemotePolicy(f"tcp://127.0.0.1:{port}", timeout_s=0.2)
    started = time.monotonic()
    with pytest.raises(PerceptionError, match="did not answer in 200 ms"):
        policy.propose(observation())
    assert time.monotonic() - started < 1.0
    server.recv_multipart()  # the request that got no answer

    def answer() -> None:
        client, empty, *_ = server.recv_multipart()
        reply = b'{"waypoint": [0.5, 0.0, 0.0, 0.1], "latency_ms": 1.0}'
        server.send_multipart([client, empty, reply])

    responder = threading.Thread(target=answer)
    responder.start()
    waypoint = policy.propose(observation())
    responder.join()
    assert waypoint.position_m[0] == 0.5 and waypoint.yaw_rad == pytest.approx(0.1)
    policy.close()
    server.close()


def inputs(**changes: object) -> PreflightInputs:
    zero = np.zeros(3)
    pose = Pose(0.0, np.array([0.0, 0.0, 0.02]), np.array([0.0, 0.0, 0.0, 1.0]))
    values: dict[str, object] = {
        "telemetry": Telemetry(4.1, False, False, False, False, 1.0),
        "telemetry_age_s": 0.05,
        "estimate": VehicleState(0.0, pose.position_m, zero, pose.quat_xyzw, zero),
        "mocap_pose": pose,
        "mocap_rate_hz": 120.0,
        "mocap_age_s": 0.01,
        "frame": Frame(0.0, np.zeros((4, 4, 3), np.uint8)),
        "frame_age_s": 0.05,
        "frame_repeats": 0,
        "perception": lambda: "answers",
        "goal_m": (2.0, 1.0, 1.0),
    }
    values.update(changes)
    return PreflightInputs(**values)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("changes", "failed"),
    [
        ({}, None),
        ({"telemetry": Telemetry(3.6, False, False, False, False, 1.0)}, "battery"),
        ({"goal_m": (9.0, 1.0, 1.0)}, "goal in fence"),
        ({"mocap_rate_hz": 40.0}, "mocap rate"),
        ({"mocap_pose": None}, "mocap pose"),
        ({"frame_age_s": 2.0}, "camera"),
        ({"frame_repeats": 3}, "camera"),
        ({"telemetry": Telemetry(4.1, False, False, False, True, 1.0)}, "supervisor"),
    ],
)
def test_preflight_names_the_failed_check(changes: dict, failed: str | None) -> None:
    results = run_checks(PROFILE, inputs(**changes))
    failures = [result.name for result in results if not result.passed]
    assert failures == ([] if failed is None else [failed])
    table = format_table(results)
    assert ("FAIL" in table) == (failed is not None)


def test_flight_profile_errors_name_the_file_and_key(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    text = SITL_PROFILE.read_text()
    bad.write_text(text.replace("host: 127.0.0.1", "host: localhost"))
    with pytest.raises(ConfigError, match=r"bad.yaml.*mocap.*IPv4"):
        load_flight_profile(bad)
    bad.write_text(text.replace("rigid_body: cf1", "rigid_body: cf1\n  rate: 3"))
    with pytest.raises(ConfigError, match=r"unknown key 'mocap\.rate'"):
        load_flight_profile(bad)


def test_the_loop_thread_runs_realtime_where_allowed_and_gets_its_policy_back() -> None:
    before = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    with realtime(LOOP_PRIORITY) as granted:
        inside = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    assert inside == ((os.SCHED_FIFO, LOOP_PRIORITY) if granted else before)
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
