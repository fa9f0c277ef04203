"""The real motioncapture optitrack backend and cflib's CPX client against the stand-ins."""

from __future__ import annotations

import struct
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from cflib.cpx import CPX, CPXFunction
from cflib.cpx.transports import SocketTransport
from sitl_clients import PROFILE, Mocap, distance, position

from flight.camera import AiDeckCamera, NetworkView
from flight.hardware_profile import load_flight_profile
from flight.sim_profile import load_sim_profile
from flight.types import Frame
from sim.aideck_sensor import NOMINAL_LENS
from sim.sitl.aideck import FORMAT_JPEG, FORMAT_RAW, HEADER_FORMAT, IMAGE_MAGIC
from sim.sitl.bus import ControlClient
from sim.sitl.launch import SitlProcess

HEADER_BYTES = struct.calcsize(HEADER_FORMAT)


def test_optitrack_rigid_body_at_rate_and_where_the_sim_has_it(
    control: ControlClient, mocap: Mocap
) -> None:
    time.sleep(0.5)  # the reset leaves the vehicle 1 mm above the floor: let it settle
    started = time.monotonic()
    time.sleep(2.0)
    truth = position(control)
    frames = mocap.since(started)
    bodies = [body for _, body in frames if body is not None]
    assert len(frames) / 2.0 >= 95.0
    assert len(bodies) == len(frames)
    assert bodies[-1].name == PROFILE.mocap.rigid_body
    errors_m = [distance(list(body.position), truth) for body in bodies]
    assert max(errors_m) < 1e-3
    assert abs(bodies[-1].rotation.w) == pytest.approx(1.0, abs=1e-3)  # level, heading 0


def read_image(cpx: CPX) -> tuple[tuple, bytes]:
    """One image as the AI-deck viewer reads it: a header packet, then the data packets."""
    while True:
        packet = cpx.receivePacket(CPXFunction.APP, timeout=5.0)
        if len(packet.data) == HEADER_BYTES and packet.data[0] == IMAGE_MAGIC:
            header = struct.unpack(HEADER_FORMAT, packet.data)
            break
    data = b""
    while len(data) < header[5]:
        data += cpx.receivePacket(CPXFunction.APP, timeout=5.0).data
    return header, data


def switch_format(control: ControlClient, cpx: CPX, name: str) -> tuple[tuple, bytes]:
    """The first image in format ``name`` after asking the stand-in for it."""
    control.request("camera-format", format=name)
    code = FORMAT_JPEG if name == "jpeg" else FORMAT_RAW
    for _ in range(3):  # skip what was on the way before the switch
        header, data = read_image(cpx)
        if header[4] == code:
            return header, data
    raise AssertionError(f"no {name} image after the switch")


def test_cpx_client_decodes_the_decks_greyscale_jpeg_and_raw_frames(
    control: ControlClient,
) -> None:
    """configs/sitl.yaml's default: the monochrome deck's whole array binned to 162 x 162,
    as its greyscale JPEG and raw, read by cflib's CPX and by flight.fly's AiDeckCamera."""
    host, port = PROFILE.camera.tcp_address
    assert (PROFILE.camera.width_px, PROFILE.camera.height_px) == (162, 162)
    assert PROFILE.camera.sensor == "mono"
    cpx = CPX(SocketTransport(host, port))
    try:
        images = {}
        for name in ("jpeg", "raw"):
            header, data = switch_format(control, cpx, name)
            assert header[1:4] == (162, 162, 1)  # one byte a pixel: grey
            if name == "jpeg":
                grey = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
            else:
                grey = np.frombuffer(data, np.uint8).reshape(162, 162)
            assert grey.shape == (162, 162) and 45.0 < grey.mean() < 75.0  # auto exposure
            images[name] = grey.astype(float)
        assert images["jpeg"].std() > 5.0  # the room, not a blank frame
        # The vehicle sits still: both formats show the same view.
        assert np.abs(images["jpeg"] - images["raw"]).mean() < 8.0
    finally:
        control.request("camera-format", format="jpeg")
        cpx.close()
    camera = AiDeckCamera(PROFILE.camera, time.monotonic)
    try:
        camera.start()
        frame = wait_for_frame(camera)
        assert frame.rgb.shape == (162, 162, 3)
        view = NetworkView(PROFILE.camera, load_sim_profile().camera)(frame).rgb
        assert view.shape == (128, 128, 3) and view[32:96, 32:96].std() > 5.0
        rows_with_image = (view.max(axis=(1, 2)) > 0).mean()
        assert rows_with_image > 0.95  # the whole array covers the view top to bottom
    finally:
        camera.stop()


def wait_for_frame(camera: AiDeckCamera) -> Frame:
    deadline = time.monotonic() + 20.0
    while camera.latest() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    frame = camera.latest()
    assert frame is not None, camera.error
    return frame


def dedicated_sitl(
    tmp_path: Path, ports: dict[str, int], camera_yaml: str, *args: str
) -> tuple[SitlProcess, Path]:
    """A sim.sitl of its own on ``ports``, with the camera of ``camera_yaml``, no mocap."""
    profile_path = tmp_path / "camera.yaml"
    profile_path.write_text(
        "version: 1\n"
        f"radio: {{uri: 'udp://127.0.0.1:{ports['radio']}'}}\n"
        "mocap: {system: optitrack, host: 127.0.0.1, port_command: 15530, rigid_body: cf1}\n"
        f"camera: {{source: 'tcp://127.0.0.1:{ports['camera']}', {camera_yaml}}}\n"
        "geofence: {min_m: [-1.5, -2.0, 0], max_m: [4.5, 3.0, 2.5]}\n"
    )
    flags = [f"--{name}-port={ports[name]}" for name in ("bus", "control", "frames")]
    sitl = SitlProcess(
        tmp_path / "sitl.log", *("--config", str(profile_path), *flags, "--no-mocap"), *args
    )
    return sitl, profile_path


RENDER_PORTS = {"radio": 19858, "bus": 19896, "control": 19897, "frames": 19898, "camera": 15040}


def test_the_render_model_streams_colour_jpeg_and_raw_bayer_frames(tmp_path: Path) -> None:
    """``--camera-model render``: the pinhole render, as colour JPEG and as its Bayer
    mosaic, which OpenCV turns back into the same colours."""
    sitl, _ = dedicated_sitl(
        tmp_path,
        RENDER_PORTS,
        "width_px: 128, height_px: 128, horizontal_fov_deg: 90.0, sensor: color",
        *("--camera-model", "render"),
    )
    control = ControlClient(f"tcp://127.0.0.1:{RENDER_PORTS['control']}")
    cpx = CPX(SocketTransport("127.0.0.1", RENDER_PORTS["camera"]))
    try:
        images = {}
        for name in ("jpeg", "raw"):
            header, data = switch_format(control, cpx, name)
            assert header[1:4] == (128, 128, 3 if name == "jpeg" else 1)
            if name == "jpeg":
                bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
            else:
                raw = np.frombuffer(data, np.uint8).reshape(128, 128)
                bgr = cv2.cvtColor(raw, cv2.COLOR_BayerBG2BGR)
            assert bgr.shape == (128, 128, 3)
            images[name] = bgr.astype(float)
        assert images["jpeg"].std() > 10.0  # the room, not a blank frame
        # The vehicle sits still: both formats show the same view, in the same colours.
        assert np.abs(images["jpeg"] - images["raw"]).mean() < 12.0
        channel_means = [images[name].mean(axis=(0, 1)) for name in images]
        assert np.abs(channel_means[0] - channel_means[1]).max() < 6.0
    finally:
        cpx.close()
        assert sitl.stop() == 0, sitl.log.read_text()[-2000:]


DECK_PORTS = {"radio": 19859, "bus": 19893, "control": 19894, "frames": 19895, "camera": 15030}


def test_the_stock_window_streams_324_x_244_frames_to_flight_fly(tmp_path: Path) -> None:
    """The stock streamer's 324 x 244 window of a monochrome deck, raw and as its
    greyscale JPEG, read by flight.fly's AiDeckCamera and seen through its NetworkView."""
    lens = NOMINAL_LENS
    sitl, profile_path = dedicated_sitl(
        tmp_path,
        DECK_PORTS,
        f"width_px: {lens.width_px}, height_px: {lens.height_px}, "
        f"horizontal_fov_deg: {lens.horizontal_fov_deg}, distortion: {list(lens.distortion)}, "
        "sensor: mono",
        *("--camera-format", "raw"),
    )
    profile = load_flight_profile(profile_path)
    camera = AiDeckCamera(profile.camera, time.monotonic)
    try:
        camera.start()
        frame = wait_for_frame(camera)
        assert frame.rgb.shape == (244, 324, 3)
        assert (frame.rgb[:, :, 0] == frame.rgb[:, :, 2]).all()  # monochrome
        assert 45.0 < frame.rgb.mean() < 75.0  # the auto exposure's target, 60 levels
        view = NetworkView(profile.camera, load_sim_profile().camera)(frame).rgb
        assert view.shape == (128, 128, 3) and view.std() > 5.0
        assert view[:15].max() == 0 and view[-15:].max() == 0  # no image above and below
        control = ControlClient(f"tcp://127.0.0.1:{DECK_PORTS['control']}")
        cpx = CPX(SocketTransport("127.0.0.1", DECK_PORTS["camera"]))
        try:
            header, data = switch_format(control, cpx, "jpeg")
        finally:
            cpx.close()
        assert header[1:5] == (324, 244, 1, FORMAT_JPEG)  # the deck's greyscale JPEG
        grey = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        assert grey.shape == (244, 324) and 45.0 < grey.mean() < 75.0
    finally:
        camera.stop()
        assert sitl.stop() == 0, sitl.log.read_text()[-2000:]
