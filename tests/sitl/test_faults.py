"""Faults injected at run time through the control socket, seen by the real clients."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest
from cflib.cpx import CPX
from cflib.cpx.transports import SocketTransport
from cflib.crazyflie.log import LogConfig
from sitl_clients import PROFILE, Mocap, connected, distance, position
from test_mocap_and_camera import read_image

from sim.sitl.bus import ControlClient


def test_mocap_dropout_occluded_then_back(control: ControlClient, mocap: Mocap) -> None:
    control.request("fault", spec="mocap-dropout:ms=500")
    started = time.monotonic()
    time.sleep(1.0)
    frames = mocap.since(started)
    lost = [t - started for t, body in frames if body is None]
    assert len(frames) > 100  # frames go on, without the body
    assert 0.35 < len(lost) / 120.0 < 0.65
    assert frames[-1][1] is not None


def test_mocap_dropout_silent_stops_the_frames(control: ControlClient, mocap: Mocap) -> None:
    control.request("fault", spec="mocap-dropout:ms=500,mode=silent")
    started = time.monotonic()
    time.sleep(1.0)
    stamps = np.array([started] + [t for t, _ in mocap.since(started)])
    assert np.diff(stamps).max() > 0.4
    assert 40 < len(stamps) - 1 < 80


def test_mocap_jump_offsets_the_pose(control: ControlClient, mocap: Mocap) -> None:
    truth = position(control)
    control.request("fault", spec="mocap-jump:ms=300,dx=0.5,dy=-0.2")
    time.sleep(0.1)
    body = mocap.frames[-1][1]
    assert distance(list(body.position), [truth[0] + 0.5, truth[1] - 0.2, truth[2]]) < 2e-3
    time.sleep(0.4)
    assert distance(list(mocap.frames[-1][1].position), truth) < 2e-3


def test_camera_freeze_repeats_the_image(control: ControlClient) -> None:
    host, port = PROFILE.camera.tcp_address
    cpx = CPX(SocketTransport(host, port))
    try:
        live = [read_image(cpx) for _ in range(2)]
        assert live[0][1] != live[1][1]  # sensor noise: no two images alike
        control.request("fault", spec="camera-freeze:ms=600")
        read_image(cpx)  # may have left before the fault
        frozen = [read_image(cpx) for _ in range(3)]
        assert frozen[0][1] == frozen[1][1] == frozen[2][1]
        assert frozen[0][0][6] < frozen[1][0][6] < frozen[2][0][6]  # fresh timestamps
    finally:
        cpx.close()


def test_camera_disconnect_drops_the_client_and_refuses_new_ones(control: ControlClient) -> None:
    address = PROFILE.camera.tcp_address
    with socket.create_connection(address, timeout=2.0) as client:
        assert client.recv(4096)
        control.request("fault", spec="camera-disconnect:ms=800")
        deadline = time.monotonic() + 2.0
        while client.recv(65536) and time.monotonic() < deadline:
            pass  # drain until the deck closes the stream
        assert time.monotonic() < deadline
    with socket.create_connection(address, timeout=2.0) as refused:
        assert refused.recv(4096) == b""
    time.sleep(0.8)
    with socket.create_connection(address, timeout=2.0) as client:
        assert client.recv(4096)


def log_battery(cf, seconds: float, fault: str | None = None, control=None):
    """``pm.vbat`` every 10 ms for ``seconds`` (host time, volts), ``fault`` injected once
    the block runs."""
    received: list[tuple[float, float]] = []
    block = LogConfig("power", period_in_ms=10)
    block.add_variable("pm.vbat", "float")
    block.data_received_cb.add_callback(
        lambda _, data, __: received.append((time.monotonic(), data["pm.vbat"]))
    )
    cf.log.add_config(block)
    block.start()
    time.sleep(0.2)
    started = time.monotonic()
    if fault is not None:
        control.request("fault", spec=fault)
    time.sleep(seconds)
    block.stop()
    block.delete()
    return [(t - started, v) for t, v in received if t >= started]


@pytest.mark.parametrize("percent", [30.0])
def test_radio_loss_drops_that_share_of_log_packets(control: ControlClient, percent: float) -> None:
    with connected() as cf:
        before = control.request("status")["radio"]
        received = log_battery(cf, 1.5, f"radio-loss:ms=2000,percent={percent}", control)
        after = control.request("status")["radio"]
    sent = after["log_packets"] - before["log_packets"]
    lost = after["packets_lost"] - before["packets_lost"]
    # Counted by the SITL, so a loaded host that reads its packets late counts the same.
    assert lost > 20 and 0.5 * percent < 100 * lost / (sent + lost) < 1.5 * percent
    # The host gets what was sent and nothing that was dropped.
    assert 0.5 * sent * (1 - percent / 100) < len(received) <= sent


def test_link_cut_silences_the_link_then_it_recovers(control: ControlClient) -> None:
    with connected() as cf:
        received = log_battery(cf, 1.2, "link-loss:ms=500", control)
    stamps = np.array([0.0] + [t for t, _ in received])
    assert np.diff(stamps).max() > 0.4  # the cut
    assert stamps[-1] > 1.0  # and back


def test_battery_sag_lowers_the_voltage(control: ControlClient) -> None:
    with connected() as cf:
        received = log_battery(cf, 1.5, "battery-low:ms=1000,volts=0.6", control)
    before = received[0][1]
    sagged = np.mean([v for t, v in received if 0.7 < t < 1.0])
    recovered = received[-1][1]
    assert before - sagged == pytest.approx(0.6, abs=0.05)
    assert recovered == pytest.approx(before, abs=0.1)


def test_bad_fault_spec_is_refused_with_the_allowed_kinds(control: ControlClient) -> None:
    with pytest.raises(RuntimeError, match=r"unknown fault 'mocap-explode'.*mocap-dropout"):
        control.request("fault", spec="mocap-explode")
