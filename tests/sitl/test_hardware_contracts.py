"""The seams' contracts (``tests/contracts.py``) on the hardware classes: the Crazyflie over
cflib, OptiTrack over motioncapture, the AI-deck's camera through the network's view and
the perception worker, all against ``sim.sitl`` over loopback, set up by ``flight.fly``'s
own :class:`HardwareFlight` and hovering after its take-off."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from flight.camera import NetworkCamera, NetworkView
from flight.fly import HardwareFlight
from flight.hardware_profile import SITL_PROFILE, load_flight_profile
from flight.sim_profile import load_sim_profile
from sim.sitl.bus import ControlClient
from tests.contracts import CONTRACTS, Rig

TAKEOFF_M = 1.0


@pytest.fixture
def rig(control: ControlClient) -> Iterator[Rig]:
    profile = load_flight_profile(SITL_PROFILE)
    network = load_sim_profile().camera
    flight = HardwareFlight(profile, "learned", None)
    try:
        flight.vehicle.arm()
        start = flight.vehicle.state().position_m
        flight.vehicle.takeoff(float(start[2]) + TAKEOFF_M, 2.0)
        flight.clock.sleep_until_s(flight.clock.now_s() + 3.0)
        yield Rig(
            vehicle=flight.vehicle,
            pose_source=flight.mocap,
            camera=NetworkCamera(flight.source, NetworkView(profile.camera, network)),
            policy=flight.policy,
            clock=flight.clock,
            start_m=flight.vehicle.state().position_m.copy(),
            frame_size_px=(network.height_px, network.width_px),
            hold_tolerance_m=0.05,
        )
        flight.vehicle.stop()
    finally:
        flight.stack.close()


@pytest.mark.parametrize("contract", list(CONTRACTS))
def test_the_hardware_classes_keep_the_contract(contract: str, rig: Rig) -> None:
    assert np.linalg.norm(rig.start_m[2] - TAKEOFF_M) < 0.1  # hovering after the take-off
    CONTRACTS[contract](rig)
