"""The stand-ins' parts on their own: TOCs, quaternion packing, faults, estimator, battery."""

from __future__ import annotations

import dataclasses
import socket
import sys
import time

import numpy as np
import pytest
from cflib.crazyflie.log import LogTocElement
from cflib.crazyflie.param import ParamTocElement
from cflib.utils.encoding import compress_quaternion as cflib_compress

from flight.faults import FaultError, FaultSchedule, parse_fault
from flight.types import FlatState, FullStateSetpoint, VehicleState
from planning.polynomial import Piece, PiecewisePolynomial
from sim.physics import Physics
from sim.sitl.battery import Battery
from sim.sitl.crtp import Packet, compress_quaternion, decompress_quaternion
from sim.sitl.estimator import ExternalPoseEstimator
from sim.sitl.firmware import SimFirmware, _reversed, _scaled, relative_plan
from sim.sitl.flow_deck import FlowDeck
from sim.sitl.radio import receive_stamped, stamped_socket
from sim.sitl.toc import LOG_TOC, PARAM_DEFAULTS, PARAM_TOC, PARAM_TYPE_IDS, Entry, Toc
from sim.vehicle_params import load_vehicle


def test_toc_elements_parse_in_cflib_with_their_names_types_and_access() -> None:
    for index, entry in enumerate(LOG_TOC.entries):
        element = LogTocElement(index, LOG_TOC.element(index))
        assert (element.group, element.name) == (entry.group, entry.name)
        assert element.ctype.startswith(entry.ctype)
    for index, entry in enumerate(PARAM_TOC.entries):
        element = ParamTocElement(index, PARAM_TOC.element(index))
        assert (element.group, element.name) == (entry.group, entry.name)
        assert element.ctype.startswith(entry.ctype)
        assert (element.access == ParamTocElement.RO_ACCESS) == entry.read_only
        assert not element.extended


def test_toc_crc_changes_with_the_content() -> None:
    entries = PARAM_TOC.entries
    same = Toc(entries, PARAM_TYPE_IDS)
    renamed = Toc(
        (*entries[:-1], Entry(entries[-1].group, "renamed", entries[-1].ctype)), PARAM_TYPE_IDS
    )
    retyped = Toc(
        (*entries[:-1], Entry(entries[-1].group, entries[-1].name, "int32")), PARAM_TYPE_IDS
    )
    shorter = Toc(entries[:-1], PARAM_TYPE_IDS)
    assert same.crc32 == PARAM_TOC.crc32  # a function of the content alone
    crcs = {PARAM_TOC.crc32, renamed.crc32, retyped.crc32, shorter.crc32, LOG_TOC.crc32}
    assert len(crcs) == 5  # any change of a name, a type or the length changes it


def test_quaternions_pack_as_cflib_packs_them_and_unpack_within_a_thousandth() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        packed = compress_quaternion(tuple(quat))
        assert packed == cflib_compress(quat)
        unpacked = np.array(decompress_quaternion(packed))
        assert min(np.abs(unpacked - quat).max(), np.abs(unpacked + quat).max()) < 2e-3


def test_packets_round_trip_and_refuse_long_payloads() -> None:
    packet = Packet(7, 1, b"\x00\x01\x02")
    assert packet.encode()[0] == 0x7D
    assert Packet.decode(packet.encode()) == packet
    with pytest.raises(ValueError, match="at most 30 bytes"):
        Packet(2, 0, bytes(31))


def test_fault_specs_parse_with_defaults_and_name_what_is_wrong() -> None:
    fault = parse_fault("mocap-dropout:at=2,ms=500,mode=silent")
    assert (fault.at_s, fault.duration_s, fault.values["mode"]) == (2.0, 0.5, "silent")
    assert fault.active(2.2) and not fault.active(1.9) and not fault.active(2.5)
    assert parse_fault("radio-loss", now_s=7.0).values["percent"] == 20.0
    assert parse_fault("link-loss", now_s=7.0).active(1e6)
    assert parse_fault("camera-freeze:at=2", now_s=7.0).at_s == 9.0  # at run time: from now
    for spec, message in [
        ("mocap-dropout:mode=dark", "mode must be one of"),
        ("mocap-jump:dq=1", "unknown key 'dq'"),
        ("battery-low:volts=-1", "volts must not be negative"),
        ("camera-freeze:ms", "is not key=value"),
        ("camera-freeze:ms=nan", "ms must be finite"),
    ]:
        with pytest.raises(FaultError, match=message):
            parse_fault(spec)


def test_scheduled_faults_wait_for_the_navigation_and_count_from_its_start() -> None:
    schedule = FaultSchedule([parse_fault("mocap-jump:at=2,ms=1000")])
    assert schedule.active("mocap-jump", 2.5) is None  # the navigation has not started
    schedule.add(parse_fault("battery-low", now_s=1.0))  # injected at run time: at once
    assert schedule.active("battery-low", 1.0) is not None
    schedule.start(10.0)
    assert schedule.active("mocap-jump", 11.9) is None
    assert schedule.active("mocap-jump", 12.5) is not None
    assert schedule.active("mocap-jump", 13.1) is None
    schedule = FaultSchedule([parse_fault("mocap-jump")])
    schedule.clear()
    schedule.start(0.0)
    assert schedule.active("mocap-jump", 1.0) is None  # cleared before it started


def test_the_firmware_marks_the_navigation_at_its_first_setpoint_after_a_take_off() -> None:
    with Physics(load_vehicle("cf21"), 500.0) as physics:
        firmware = SimFirmware(physics, np.random.default_rng(0), require_arming=False)
        hover = FullStateSetpoint.hover(np.array([0.0, 0.0, 1.0]), 0.0)
        firmware.stream(hover, 1.0)
        assert firmware.navigation_started_s is None  # no take-off yet
        firmware.takeoff(1.0, None, 2.0, 2.0)
        assert firmware.navigation_started_s is None  # the take-off's own plan is not it
        firmware.stream(hover, 4.5)
        firmware.stream(hover, 4.6)
        assert firmware.navigation_started_s == 4.5
        firmware.reboot()
        assert firmware.navigation_started_s is None


def test_a_flow_deck_gives_a_good_height_and_a_slowly_drifting_position() -> None:
    deck = FlowDeck(np.random.default_rng(0))
    hovering = state_at([1.0, 2.0, 0.8])
    readings = []
    for step in range(1000):  # 2 s of 500 Hz physics steps
        reading = deck.measure(dataclasses.replace(hovering, stamp_s=step * 0.002))
        if reading is not None:
            readings.append(reading[0])
    assert len(readings) == 200  # 2 s at 100 Hz
    errors = np.array(readings) - np.array([1.0, 2.0, 0.8])
    assert np.abs(errors[:, 2]).max() < 0.03  # the ranger
    drift_m = np.linalg.norm(errors[-1, :2])
    assert 0.001 < drift_m < 0.15  # the flow: a random walk of 2 cm per square-root second
    too_high = dataclasses.replace(state_at([1.0, 2.0, 5.0]), stamp_s=10.0)
    assert deck.measure(too_high) is None  # beyond the ranger's 4 m


def test_a_flow_deck_is_listed_kept_through_a_reboot_and_picks_the_kalman_filter() -> None:
    with Physics(load_vehicle("cf21"), 500.0) as physics:
        plain = SimFirmware(physics, np.random.default_rng(0))
        assert plain.params["deck.bcFlow2"] == 0 and not plain._kalman()
        firmware = SimFirmware(physics, np.random.default_rng(0), flow_deck=True)
        firmware.reboot()
        assert firmware.params["deck.bcFlow2"] == 1 and firmware._kalman()
        firmware.params["stabilizer.estimator"] = 1  # the complementary filter, chosen
        assert not firmware._kalman()


def state_at(position: list[float]) -> VehicleState:
    zero = np.zeros(3)
    return VehicleState(0.0, np.array(position), zero, np.array([0.0, 0.0, 0.0, 1.0]), zero)


def test_estimator_drifts_without_poses_and_converges_with_them() -> None:
    estimator = ExternalPoseEstimator(np.random.default_rng(0))
    truth = state_at([1.0, 2.0, 1.0])
    estimator.reset(truth, np.zeros(3), 0.0)
    assert np.linalg.norm(estimator.estimate(truth).position_m) < 1e-9  # the initial guess
    for _ in range(100):  # 1 s of mocap at 100 Hz
        estimator.predict(0.01)
        estimator.correct_position(truth, truth.position_m, 0.01)
    converged = np.linalg.norm(estimator.estimate(truth).position_m - truth.position_m)
    assert converged < 2e-3 and estimator.variance_m2.max() < 1e-3
    for _ in range(200):  # 2 s without
        estimator.predict(0.01)
    drifted = np.linalg.norm(estimator.estimate(truth).position_m - truth.position_m)
    assert 0.05 < drifted < 0.5
    assert estimator.variance_m2.min() > 1e-3


def test_battery_sags_with_thrust_and_drains_with_time() -> None:
    idle, hover = Battery(), Battery()
    for _ in range(1000):
        idle.step(0.01, 0.0)
        hover.step(0.01, 0.31)
    assert 0.2 < idle.voltage_v - hover.voltage_v < 0.4
    assert hover.charge < idle.charge < 0.95


def test_trajectory_pieces_scale_in_time_and_reverse() -> None:
    coeffs = np.zeros((4, 8))
    coeffs[0, :3] = [1.0, 2.0, 3.0]  # x(t) = 1 + 2t + 3t^2
    piece = Piece(1.0, coeffs)
    row = (*coeffs.ravel(), 1.0)
    slow = _scaled(row, 2.0)
    assert np.polyval(slow[0, ::-1], 2.0) == pytest.approx(np.polyval(coeffs[0, ::-1], 1.0))
    back = _reversed(piece)
    for t in (0.0, 0.3, 1.0):
        assert np.polyval(back[0, ::-1], t) == pytest.approx(np.polyval(coeffs[0, ::-1], 1.0 - t))


@pytest.mark.skipif(sys.platform != "linux", reason="the kernel's receive stamps are Linux's")
def test_a_datagram_is_stamped_when_it_arrived_not_when_it_was_read() -> None:
    receiver = stamped_socket("127.0.0.1", 0)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sent_s = time.monotonic()
        sender.sendto(b"\x3c\x00", receiver.getsockname())
        time.sleep(0.2)  # a busy simulator reads it late
        datagram, source, arrived_s = receive_stamped(receiver)
        assert datagram == b"\x3c\x00" and source[1] == sender.getsockname()[1]
        assert sent_s <= arrived_s < sent_s + 0.05 < time.monotonic() - 0.1
    finally:
        sender.close()
        receiver.close()


def test_a_relative_trajectory_moves_and_turns_as_the_firmware_does() -> None:
    # x(t) = 1 + t, yaw 0: it starts at p0 = (1, 0, 0) and flies +x.
    coeffs = np.zeros((4, 8))
    coeffs[0, :2] = [1.0, 1.0]
    plan = PiecewisePolynomial((Piece(2.0, coeffs),))
    here = FlatState.at_rest(np.array([0.0, 0.0, 1.0]), np.pi / 2)
    shifted = relative_plan(plan, here, relative_yaw=False).sample(0.5)
    assert shifted.position_m == pytest.approx([0.5, 0.0, 1.0])
    assert shifted.velocity_mps == pytest.approx([1.0, 0.0, 0.0]) and shifted.yaw_rad == 0.0
    # Turned a quarter about the trajectory's origin, then shifted by start - p0: it
    # begins at R p0 + start - p0 = (-1, 1, 1), not at the start, and flies +y.
    turned = relative_plan(plan, here, relative_yaw=True)
    assert turned.sample(0.0).position_m == pytest.approx([-1.0, 1.0, 1.0])
    assert turned.sample(0.5).velocity_mps == pytest.approx([0.0, 1.0, 0.0], abs=1e-12)
    assert turned.sample(0.5).yaw_rad == pytest.approx(np.pi / 2)


def test_the_param_toc_lists_every_deck_flag_the_pc_client_reads() -> None:
    names = {entry.full_name: entry for entry in PARAM_TOC.entries}
    for deck in ("bcZRanger", "bcZRanger2", "bcFlow", "bcFlow2", "bcLighthouse4", "bcLedRing"):
        entry = names[f"deck.{deck}"]
        assert entry.ctype == "uint8" and entry.read_only and PARAM_DEFAULTS[f"deck.{deck}"] == 0
    assert PARAM_DEFAULTS["deck.bcAI"] == 1


# The variables of the log blocks the PC client (cfclient 2026.8.1) starts at connect: its
# default blocks (stabilizer, the PID-tuning plots) and its flight tab.
PC_CLIENT_LOG_VARIABLES = (
    *(f"controller.{axis}{rate}" for axis in ("roll", "pitch", "yaw") for rate in ("", "Rate")),
    *(f"gyro.{axis}" for axis in "xyz"),
    *(f"posCtl.target{kind}{axis}" for kind in ("", "V") for axis in "XYZ"),
    *(f"stabilizer.{angle}" for angle in ("roll", "pitch", "yaw")),
    *(
        f"stateEstimate.{name}"
        for name in ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw")
    ),
)


def test_the_log_toc_has_every_variable_the_pc_client_logs_and_each_has_a_value() -> None:
    names = {entry.full_name: entry for entry in LOG_TOC.entries}
    assert all(names[name].ctype == "float" for name in PC_CLIENT_LOG_VARIABLES)
    with Physics(load_vehicle("cf21"), 500.0) as physics:
        values = SimFirmware(physics, np.random.default_rng(0)).log_values(physics.time_s)
    assert set(PC_CLIENT_LOG_VARIABLES) <= set(values)
    assert values["acc.z"] == pytest.approx(1.0, abs=1e-6)  # at rest: 1 g up, in the body
    assert values["acc.x"] == pytest.approx(0.0, abs=1e-6) and values["gyro.z"] == 0.0
