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


def test_cpx_client_decodes_jpeg_and_raw_bayer_frames(control: ControlClient) -> None:
    host, port = PROFILE.camera.tcp_address
    width, height = PROFILE.camera.width_px, PROFILE.camera.height_px
    cpx = CPX(SocketTransport(host, port))
    try:
        images = {}
        for name, code in (("jpeg", FORMAT_JPEG), ("raw", FORMAT_RAW)):
            control.request("camera-format", format=name)
            for _ in range(3):  # skip what was on the way before the switch
                header, data = read_image(cpx)
                if header[4] == code:
                    break
            assert header[1:5] == (width, height, 3 if name == "jpeg" else 1, code)
            if name == "jpeg":
                bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
            else:
                raw = np.frombuffer(data, np.uint8).reshape(height, width)
                bgr = cv2.cvtColor(raw, cv2.COLOR_BayerBG2BGR)
            assert bgr.shape == (height, width, 3)
            images[name] = bgr.astype(float)
        assert images["jpeg"].std() > 10.0  # the room, not a blank frame
        # The vehicle sits still: both formats show the same view, in the same colours.
        assert np.abs(images["jpeg"] - images["raw"]).mean() < 12.0
        channel_means = [images[name].mean(axis=(0, 1)) for name in images]
        assert np.abs(channel_means[0] - channel_means[1]).max() < 6.0
    finally:
        control.request("camera-format", format="jpeg")
        cpx.close()


DECK_PORTS = {"radio": 19859, "bus": 19893, "control": 19894, "frames": 19895, "camera": 15030}


def test_the_deck_model_streams_the_decks_own_frames_to_flight_fly(tmp_path: Path) -> None:
    """``--camera-model aideck``: a monochrome deck's 324 x 244 frames, raw and as its
    greyscale JPEG, read by flight.fly's AiDeckCamera and seen through its NetworkView."""
    lens = NOMINAL_LENS
    profile_path = tmp_path / "deck.yaml"
    profile_path.write_text(
        "version: 1\n"
        f"radio: {{uri: 'udp://127.0.0.1:{DECK_PORTS['radio']}'}}\n"
        "mocap: {system: optitrack, host: 127.0.0.1, port_command: 15530, rigid_body: cf1}\n"
        f"camera: {{source: 'tcp://127.0.0.1:{DECK_PORTS['camera']}', width_px: {lens.width_px}, "
        f"height_px: {lens.height_px}, horizontal_fov_deg: {lens.horizontal_fov_deg}, "
        f"distortion: {list(lens.distortion)}, sensor: mono}}\n"
        "geofence: {min_m: [-1.5, -2.0, 0], max_m: [4.5, 3.0, 2.5]}\n"
    )
    ports = [f"--{name}-port={DECK_PORTS[name]}" for name in ("bus", "control", "frames")]
    sitl = SitlProcess(
        tmp_path / "sitl.log",
        *("--config", str(profile_path), *ports, "--no-mocap"),
        *("--camera-model", "aideck", "--camera-format", "raw"),
    )
    profile = load_flight_profile(profile_path)
    camera = AiDeckCamera(profile.camera, time.monotonic)
    try:
        camera.start()
        deadline = time.monotonic() + 20.0
        while camera.latest() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        frame = camera.latest()
        assert frame is not None, camera.error
        assert frame.rgb.shape == (244, 324, 3)
        assert (frame.rgb[:, :, 0] == frame.rgb[:, :, 2]).all()  # monochrome
        assert 45.0 < frame.rgb.mean() < 75.0  # the auto exposure's target, 60 levels
        view = NetworkView(profile.camera, load_sim_profile().camera)(frame).rgb
        assert view.shape == (128, 128, 3) and view.std() > 5.0
        assert view[:15].max() == 0 and view[-15:].max() == 0  # no image above and below
        control = ControlClient(f"tcp://127.0.0.1:{DECK_PORTS['control']}")
        control.request("camera-format", format="jpeg")
        cpx = CPX(SocketTransport("127.0.0.1", DECK_PORTS["camera"]))
        try:
            for _ in range(3):  # skip what was on the way before the switch
                header, data = read_image(cpx)
                if header[4] == FORMAT_JPEG:
                    break
        finally:
            cpx.close()
        assert header[1:5] == (324, 244, 1, FORMAT_JPEG)  # the deck's greyscale JPEG
        grey = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        assert grey.shape == (244, 324) and 45.0 < grey.mean() < 75.0
    finally:
        camera.stop()
        assert sitl.stop() == 0, sitl.log.read_text()[-2000:]
