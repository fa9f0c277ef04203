"""The Crazyflie PC client's own connect sequence, replayed to ``sim.sitl``.

``tests/data/cfclient-session.json`` holds every datagram cfclient sent in its first 11 s
against the stand-in, ``tests/data/cfclient-param-session.json`` a session that writes
three parameters from its Parameters tab, ``tests/data/cfclient-flight-session.json`` one
that flies its command-based flight (take off, forward, land) on a Crazyflie with a flow
deck (how each was recorded is in the file). Replayed
in order, each must be understood, each log block the client creates must be accepted and
started, every log packet must carry its whole block (a block id, a 3-byte timestamp and
each variable in the type the client asked it to be sent as), and each parameter written
must be echoed and reach the simulated firmware.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from sitl_clients import PROFILE

from sim.sitl.bus import ControlClient
from sim.sitl.crtp import Packet
from sim.sitl.crtp import Port as CrtpPort
from sim.sitl.launch import SitlProcess

SESSION = Path(__file__).resolve().parents[1] / "data" / "cfclient-session.json"
PARAM_SESSION = SESSION.with_name("cfclient-param-session.json")
FLIGHT_SESSION = SESSION.with_name("cfclient-flight-session.json")
FLOW_PORTS = {"radio": 19857, "bus": 19884, "control": 19885, "frames": 19886}
LOG_SIZES = {1: 1, 2: 2, 3: 4, 4: 1, 5: 2, 6: 4, 7: 4, 8: 2}
"""Bytes of each log type id (``log.h``)."""
CREATE, APPEND, START, START_V2 = 6, 7, 3, 8
TIMESTAMPED_BYTES = 4  # the block id and the 3-byte millisecond timestamp
LISTEN_S = 3.0


def _block_sizes(datagrams: list[bytes]) -> dict[int, int]:
    """Each created block's log packet length, from the client's create and append commands."""
    sizes: dict[int, int] = {}
    for datagram in datagrams:
        packet = Packet.decode(datagram)
        if packet.port != CrtpPort.LOG or packet.channel != 1 or len(packet.data) < 2:
            continue
        command, block_id, items = packet.data[0], packet.data[1], packet.data[2:]
        if command in (CREATE, APPEND):
            variables = sum(LOG_SIZES[items[i] & 0x0F] for i in range(0, len(items) - 2, 3))
            sizes[block_id] = sizes.get(block_id, TIMESTAMPED_BYTES) + variables
    return sizes


def test_the_pc_client_session_is_answered_and_its_log_blocks_stream_whole(
    control: ControlClient,
) -> None:
    rows = json.loads(SESSION.read_text())["datagrams"]
    datagrams = [bytes.fromhex(row["hex"]) for row in rows]
    expected = _block_sizes(datagrams)
    assert len(expected) >= 3  # the client's stabilizer and PID-tuning blocks
    malformed_before = control.request("link-stats")["packets_malformed"]  # the fuzz tests'
    answers = _replay(rows)
    assert control.request("link-stats")["packets_malformed"] == malformed_before
    log_control = [a.data for a in answers if a.port == CrtpPort.LOG and a.channel == 1]
    created = [d for d in log_control if d[0] in (CREATE, APPEND, START, START_V2)]
    assert created and all(status == 0 for _, _, status in created), created
    data = [a.data for a in answers if a.port == CrtpPort.LOG and a.channel == 2]
    by_block = {block_id: [d for d in data if d[0] == block_id] for block_id in expected}
    assert all(by_block[block_id] for block_id in expected), {
        k: len(v) for k, v in by_block.items()
    }
    short = [(d[0], len(d)) for d in data if len(d) != expected[d[0]]]
    assert not short, (short[:5], expected)


def test_the_pc_clients_parameter_writes_reach_the_simulated_firmware(
    control: ControlClient,
) -> None:
    control.request("reboot")
    rows = json.loads(PARAM_SESSION.read_text())["datagrams"]
    sent = [Packet.decode(bytes.fromhex(row["hex"])) for row in rows]
    writes = [p.data for p in sent if p.port == CrtpPort.PARAM and p.channel == 2]
    assert len(writes) == 3  # kp_xy, the estimator, the thrust base, from its Parameters tab
    answers = _replay(rows)
    echoes = [a.data for a in answers if a.port == CrtpPort.PARAM and a.channel == 2]
    assert echoes == writes  # each written value echoed back, as the firmware does
    parameters = control.request("status")["controller_params"]
    assert parameters["ctrlMel.kp_xy"] == pytest.approx(0.55)
    assert parameters["posCtlPid.thrustBase"] == 41000
    control.request("reboot")


def test_the_pc_clients_command_based_flight_flies_a_crazyflie_with_a_flow_deck(
    tmp_path: Path,
) -> None:
    profile = tmp_path / "sitl.yaml"
    profile.write_text(
        "version: 1\n"
        f"radio: {{uri: 'udp://127.0.0.1:{FLOW_PORTS['radio']}'}}\n"
        "mocap: {system: optitrack, host: 127.0.0.1, port_command: 15520, rigid_body: cf1}\n"
        "camera: {source: 'tcp://127.0.0.1:15020', width_px: 64, height_px: 48}\n"
        "geofence: {min_m: [-1.5, -2.0, 0], max_m: [4.5, 3.0, 2.5]}\n"
    )
    ports = [f"--{name}-port={FLOW_PORTS[name]}" for name in ("bus", "control", "frames")]
    sitl = SitlProcess(
        tmp_path / "sitl.log",
        "--config",
        str(profile),
        *ports,
        "--no-mocap",
        "--no-camera",
        "--flow-deck",
    )
    control = ControlClient(f"tcp://127.0.0.1:{FLOW_PORTS['control']}")
    track: list[tuple[list[float], bool, bool]] = []
    done = threading.Event()

    def watch() -> None:
        while not done.is_set():
            status = control.request("status")
            track.append((status["position_m"], status["motors_running"], status["collided"]))
            time.sleep(0.05)

    watcher = threading.Thread(target=watch, daemon=True)
    try:
        watcher.start()
        rows = json.loads(FLIGHT_SESSION.read_text())["datagrams"]
        _replay(rows, ("127.0.0.1", FLOW_PORTS["radio"]))
        done.set()
        watcher.join()
    finally:
        sitl.stop()
    start = np.array(track[0][0])
    heights = [position[2] for position, _, _ in track]
    forward = [position[0] - start[0] for position, _, _ in track]
    assert max(heights) > start[2] + 0.4  # Take off: half a metre up
    assert max(forward) == pytest.approx(0.5, abs=0.15)  # Forward: half a metre
    final, running, _ = track[-1]
    assert final[2] < start[2] + 0.05 and not running  # Land: down, the motors off
    assert not any(collided for _, _, collided in track)


def _replay(
    rows: list[dict[str, object]], address: tuple[str, int] = PROFILE.radio.udp_address
) -> list[Packet]:
    """Send the recorded datagrams at their times to ``address``, then keep the link up
    ``LISTEN_S``; the answers."""
    host, port = address
    answers: list[Packet] = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as link:
        link.settimeout(0.005)
        started_s = time.monotonic()
        for row in rows:
            while time.monotonic() - started_s < float(row["t_s"]):  # type: ignore[arg-type]
                _receive(link, answers)
            link.sendto(bytes.fromhex(str(row["hex"])), (host, port))
        listen_until_s = time.monotonic() + LISTEN_S
        while time.monotonic() < listen_until_s:
            link.sendto(b"\xff", (host, port))  # the client's null packets keep the link up
            _receive(link, answers)
    return answers


def _receive(link: socket.socket, answers: list[Packet]) -> None:
    try:
        datagram = link.recv(64)
    except TimeoutError:
        return
    answers.append(Packet.decode(datagram))
