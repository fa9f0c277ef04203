"""One ``python -m sim.sitl`` serves the whole session (configs/sitl.yaml's ports); every
test starts from a ``reset`` (the vehicle rebooted, on the floor at the start). The
clients are the real ones: cflib over ``udp://``, libmotioncapture's optitrack backend,
and cflib's CPX over TCP.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from sitl_clients import CONTROL, Mocap

from sim.sitl.bus import ControlClient
from sim.sitl.launch import SitlProcess


@pytest.fixture(scope="session")
def sitl(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SitlProcess]:
    folder = tmp_path_factory.mktemp("sitl")
    process = SitlProcess(folder / "sitl.log", "--mocap-noise-mm", "0.1", "--seed", "1")
    yield process
    assert process.stop() == 0, process.log.read_text()[-2000:]


@pytest.fixture()
def control(sitl: SitlProcess) -> ControlClient:
    """The control socket, after a reset."""
    client = ControlClient(CONTROL)
    client.request("reset")
    return client


@pytest.fixture(scope="module")
def mocap(sitl: SitlProcess) -> Iterator[Mocap]:
    """A motioncapture client for one module's tests: NatNet unicast reaches one socket
    per host port, so it must be gone before flight.fly connects its own."""
    client = Mocap()
    yield client
    client.close()
