"""The seams' contracts (``tests/contracts.py``) on the in-process sim, and the clocks'.

The hardware classes keep the same contracts against ``sim.sitl``
(``tests/sitl/test_hardware_contracts.py``).
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest

from flight.direct_policy import DirectPolicy
from flight.interfaces import Clock
from flight.pacing import WallClock
from flight.sim_profile import load_sim_profile
from flight.types import FlatState, Observation
from sim.backends import LockstepClock
from sim.scene_files import load_scene
from sim.world import SimWorld
from tests.contracts import CONTRACTS, Rig

START_M = (0.0, 0.0, 1.0)


@pytest.fixture
def world() -> Iterator[SimWorld]:
    with SimWorld(load_sim_profile(), load_scene("room"), START_M) as sim_world:
        yield sim_world


@pytest.fixture(params=["wall", "lockstep"])
def clock(request: pytest.FixtureRequest, world: SimWorld) -> Clock:
    return WallClock() if request.param == "wall" else world.clock


@pytest.fixture
def rig(world: SimWorld) -> Rig:
    config = load_sim_profile().camera
    return Rig(
        vehicle=world.vehicle,
        pose_source=world.pose_source,
        camera=world.camera,
        policy=DirectPolicy(max_step_m=1.0),
        clock=world.clock,
        start_m=np.array(START_M),
        frame_size_px=(config.height_px, config.width_px),
        hold_tolerance_m=0.02,
    )


def test_clock_is_monotonic_and_sleeps_to_the_deadline(clock: Clock) -> None:
    assert isinstance(clock, Clock)
    start_s = clock.now_s()
    clock.sleep_until_s(start_s + 0.02)
    after_s = clock.now_s()
    assert after_s >= start_s + 0.02 - 1.5e-3
    assert after_s < start_s + 0.2
    clock.sleep_until_s(start_s)  # in the past: returns at once
    assert clock.now_s() - after_s < 0.01


@pytest.mark.parametrize("contract", list(CONTRACTS))
def test_the_sim_keeps_the_contract(contract: str, rig: Rig) -> None:
    CONTRACTS[contract](rig)


def test_the_direct_policy_heads_for_the_goal(rig: Rig) -> None:
    state = rig.vehicle.state()
    waypoint = rig.policy.propose(
        Observation(
            stamp_s=0.0,
            image=None,
            goal_heading_m=np.array([2.0, 1.0, 0.0]),
            velocity_heading_mps=np.zeros(3),
            yaw_rate_radps=0.0,
            state=state,
            goal_world_m=state.position_m + np.array([2.0, 1.0, 0.0]),
            plan_start=FlatState.at_rest(state.position_m),
        )
    )
    assert waypoint.position_m[0] > 0.0


def test_a_real_time_lockstep_clock_keeps_pace_with_the_host(world: SimWorld) -> None:
    clock = LockstepClock(world.physics, real_time=True)
    wall_start_s = time.monotonic()
    clock.sleep_until_s(clock.now_s() + 0.25)
    assert time.monotonic() - wall_start_s >= 0.24
