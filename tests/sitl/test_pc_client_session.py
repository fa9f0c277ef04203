"""The Crazyflie PC client's own connect sequence, replayed to ``sim.sitl``.

``tests/data/cfclient-session.json`` holds every datagram cfclient sent in its first 11 s
against the stand-in, ``tests/data/cfclient-param-session.json`` a session that writes
three parameters from its Parameters tab (how each was recorded is in the file). Replayed
in order, each must be understood, each log block the client creates must be accepted and
started, every log packet must carry its whole block (a block id, a 3-byte timestamp and
each variable in the type the client asked it to be sent as), and each parameter written
must be echoed and reach the simulated firmware.
"""

from __future__ import annotations

import json
import socket
import time
from pathlib import Path

import pytest
from sitl_clients import PROFILE

from sim.sitl.bus import ControlClient
from sim.sitl.crtp import Packet
from sim.sitl.crtp import Port as CrtpPort

SESSION = Path(__file__).resolve().parents[1] / "data" / "cfclient-session.json"
PARAM_SESSION = SESSION.with_name("cfclient-param-session.json")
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


def _replay(rows: list[dict[str, object]]) -> list[Packet]:
    """Send the recorded datagrams at their times, then keep the link up ``LISTEN_S``; the
    answers."""
    host, port = PROFILE.radio.udp_address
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
