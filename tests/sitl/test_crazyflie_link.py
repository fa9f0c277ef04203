"""Unmodified cflib against the simulated Crazyflie: connect, TOCs and cache, parameters, logs."""

from __future__ import annotations

import time
from pathlib import Path

import cflib.crtp
import numpy as np
import pytest
from cflib.crazyflie import Crazyflie
from cflib.crazyflie.log import LogConfig
from cflib.crazyflie.syncCrazyflie import SyncCrazyflie
from sitl_clients import URI, connected

from sim.sitl.bus import ControlClient
from sim.sitl.toc import LOG_TOC, PARAM_TOC


def test_scan_finds_the_simulated_crazyflie(control: ControlClient) -> None:
    assert [URI, ""] in cflib.crtp.scan_interfaces()


def open_link_s(cache: Path) -> float:
    """Seconds until cflib's ``connected`` (both TOCs in hand, before parameter values)."""
    scf = SyncCrazyflie(URI, cf=Crazyflie(rw_cache=str(cache)))
    started = time.monotonic()
    scf.open_link()
    elapsed = time.monotonic() - started
    scf.close_link()
    return elapsed


def test_connect_reads_the_tocs_and_the_second_connect_uses_the_cache(
    control: ControlClient, tmp_path: Path
) -> None:
    sent_before = control.request("status")["radio"]["toc_items_sent"]
    with connected(tmp_path / "cache") as cf:
        assert cf.platform.get_protocol_version() == 12
        assert len(cf.log.toc.toc["stateEstimate"]) == 16
        assert "varPX" in cf.log.toc.toc["kalman"]
        assert "estimator" in cf.param.toc.toc["stabilizer"]
    fetched = control.request("status")["radio"]["toc_items_sent"] - sent_before
    assert fetched == len(LOG_TOC) + len(PARAM_TOC)
    assert sorted((tmp_path / "cache").glob("*.json")), "cflib wrote no TOC cache"
    with connected(tmp_path / "cache") as cf:
        assert len(cf.param.toc.toc["kalman"]) == 5
    assert control.request("status")["radio"]["toc_items_sent"] - sent_before == fetched
    # Timed: three first connects (each with an empty cache) against three from the cache.
    fresh_s = [open_link_s(tmp_path / f"fresh{i}") for i in range(3)]
    cached_s = [open_link_s(tmp_path / "cache") for _ in range(3)]
    assert np.median(cached_s) < np.median(fresh_s)


def test_parameters_read_write_and_refuse_read_only(control: ControlClient) -> None:
    with connected() as cf:
        assert cf.param.get_value("stabilizer.estimator") == "0"
        assert float(cf.param.get_value("locSrv.extPosStdDev")) == pytest.approx(0.01)
        cf.param.set_value("stabilizer.estimator", 2)
        cf.param.set_value("kalman.initialX", 1.25)
        time.sleep(0.2)
        assert cf.param.get_value("stabilizer.estimator") == "2"
        assert float(cf.param.get_value("kalman.initialX")) == pytest.approx(1.25)
        with pytest.raises(AttributeError):
            cf.param.set_value("cpu.flash", 1)
    with connected() as cf:  # the values live onboard, not in the client
        assert cf.param.get_value("stabilizer.estimator") == "2"


def test_controller_parameters_written_over_the_link_change_the_simulated_controller(
    control: ControlClient,
) -> None:
    control.request("reboot")
    status = control.request("status")
    assert status["controller"] == "pid"  # the firmware's auto-select on a Crazyflie 2.x
    assert status["controller_params"]["ctrlMel.kp_xy"] == pytest.approx(0.4)
    with connected() as cf:
        assert float(cf.param.get_value("pid_rate.roll_kp")) == pytest.approx(250.0)
        cf.param.set_value("stabilizer.controller", 2)
        cf.param.set_value("ctrlMel.kp_xy", 0.55)
        cf.param.set_value("posCtlPid.thrustBase", 41000)
        time.sleep(0.2)
        status = control.request("status")
        assert status["controller"] == "mellinger"
        assert status["controller_params"]["ctrlMel.kp_xy"] == pytest.approx(0.55)
        assert status["controller_params"]["posCtlPid.thrustBase"] == 41000
        cf.param.set_value("stabilizer.controller", 3)  # INDI: not simulated
        time.sleep(0.2)
        status = control.request("status")
        assert status["controller"] == "mellinger" and status["commander"] == "locked"
    control.request("reboot")
    status = control.request("status")
    assert status["controller"] == "pid" and status["commander"] == "idle"
    assert status["controller_params"]["ctrlMel.kp_xy"] == pytest.approx(0.4)


@pytest.mark.parametrize("period_ms", [20, 100])
def test_log_data_arrives_at_the_requested_period(control: ControlClient, period_ms: int) -> None:
    received: list[tuple[int, float, dict]] = []
    with connected() as cf:
        block = LogConfig("battery", period_in_ms=period_ms)
        block.add_variable("pm.vbat", "float")
        block.add_variable("supervisor.info", "uint16_t")
        block.add_variable("stateEstimate.z", "float")
        block.data_received_cb.add_callback(
            lambda stamp, data, _: received.append((stamp, time.monotonic(), data))
        )
        cf.log.add_config(block)
        block.start()
        time.sleep(2.0)
        block.stop()
    assert len(received) >= 0.9 * 2000 / period_ms
    onboard_ms = np.diff([stamp for stamp, _, _ in received])
    host_ms = np.diff([host for _, host, _ in received]) * 1000.0
    assert abs(np.mean(onboard_ms) - period_ms) <= 0.1 * period_ms
    assert abs(np.median(host_ms) - period_ms) <= 0.1 * period_ms
    assert 3.0 < received[-1][2]["pm.vbat"] < 4.25
    assert received[-1][2]["supervisor.info"] & 1  # can be armed


def test_two_clients_at_once_each_get_their_own_log_blocks_whole(
    control: ControlClient, tmp_path: Path
) -> None:
    # Each cflib numbers its blocks from 1: the battery block of one and the pose block of
    # the other share an id. Each must get only its own packets, whole (the PC client's
    # short log packets and its battery at -0.000 V came from another peer's blocks).
    errors: list[str] = []
    received: dict[str, list[dict[str, float]]] = {"battery": [], "pose": []}
    layouts = {"battery": ["pm.vbat"], "pose": ["stateEstimate.x", "stateEstimate.y"]}
    with connected(tmp_path / "a") as first, connected(tmp_path / "b") as second:
        for cf, name in ((first, "battery"), (second, "pose")):
            config = LogConfig(name=name, period_in_ms=20)
            for variable in layouts[name]:
                config.add_variable(variable, "float")
            cf.log.add_config(config)
            config.data_received_cb.add_callback(
                lambda _t, data, _c, name=name: received[name].append(data)
            )
            config.error_cb.add_callback(lambda _c, message: errors.append(message))
            config.start()
        time.sleep(1.5)
    assert not errors
    assert len(received["battery"]) > 20 and len(received["pose"]) > 20
    assert all(set(row) == {"pm.vbat"} and row["pm.vbat"] > 3.0 for row in received["battery"])
    assert all(set(row) == set(layouts["pose"]) for row in received["pose"])
