"""The real motioncapture optitrack backend and cflib's CPX client against the stand-ins."""

from __future__ import annotations

import struct
import time

import cv2
import numpy as np
import pytest
from cflib.cpx import CPX, CPXFunction
from cflib.cpx.transports import SocketTransport
from sitl_clients import PROFILE, Mocap, distance, position

from sim.sitl.aideck import FORMAT_JPEG, FORMAT_RAW, HEADER_FORMAT, IMAGE_MAGIC
from sim.sitl.bus import ControlClient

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
