"""One contract suite per seam, run against every implementation of it.

New backends (SITL stand-ins, hardware) join by adding a fixture parameter.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest

from flight.direct_policy import DirectPolicy
from flight.interfaces import Camera, Clock, Policy, PoseSource, Telemetry, Vehicle
from flight.pacing import WallClock
from flight.sim_profile import load_sim_profile
from flight.types import FlatState, Frame, FullStateSetpoint, Observation, Pose, VehicleState
from sim.backends import LockstepClock
from sim.scene_files import load_scene
from sim.world import SimWorld

START_M = (0.0, 0.0, 1.0)


@pytest.fixture
def world() -> Iterator[SimWorld]:
    with SimWorld(load_sim_profile(), load_scene("room"), START_M) as sim_world:
        yield sim_world


@pytest.fixture(params=["wall", "lockstep"])
def clock(request: pytest.FixtureRequest, world: SimWorld) -> Clock:
    return WallClock() if request.param == "wall" else world.clock


@pytest.fixture(params=["sim"])
def vehicle(request: pytest.FixtureRequest, world: SimWorld) -> Vehicle:
    return world.vehicle


@pytest.fixture(params=["sim"])
def pose_source(request: pytest.FixtureRequest, world: SimWorld) -> PoseSource:
    return world.pose_source


@pytest.fixture(params=["sim"])
def camera(request: pytest.FixtureRequest, world: SimWorld) -> Camera:
    return world.camera


@pytest.fixture(params=["direct"])
def policy(request: pytest.FixtureRequest) -> Policy:
    return DirectPolicy(max_step_m=1.0)


def test_clock_is_monotonic_and_sleeps_to_the_deadline(clock: Clock) -> None:
    assert isinstance(clock, Clock)
    start_s = clock.now_s()
    clock.sleep_until_s(start_s + 0.02)
    after_s = clock.now_s()
    assert after_s >= start_s + 0.02 - 1.5e-3
    assert after_s < start_s + 0.2
    clock.sleep_until_s(start_s)  # in the past: returns at once
    assert clock.now_s() - after_s < 0.01


def _step(world: SimWorld, seconds: float, setpoint: FullStateSetpoint) -> None:
    end_s = world.clock.now_s() + seconds
    while world.clock.now_s() < end_s:
        world.vehicle.send_setpoint(setpoint)
        world.clock.sleep_until_s(world.clock.now_s() + 0.01)


def test_vehicle_holds_a_hover_setpoint(vehicle: Vehicle, world: SimWorld) -> None:
    assert isinstance(vehicle, Vehicle)
    state = vehicle.state()
    assert isinstance(state, VehicleState)
    assert np.allclose(state.position_m, START_M, atol=1e-6)
    _step(world, 1.0, FullStateSetpoint.hover(START_M))
    state = vehicle.state()
    assert np.linalg.norm(state.position_m - START_M) < 0.02
    assert np.linalg.norm(state.velocity_mps) < 0.05
    telemetry = vehicle.telemetry()
    assert isinstance(telemetry, Telemetry)
    assert telemetry.armed and telemetry.flying and not telemetry.locked
    assert 3.0 < telemetry.battery_v < 4.3


def test_vehicle_follows_a_moved_setpoint(vehicle: Vehicle, world: SimWorld) -> None:
    target = (0.3, 0.2, 1.2)
    _step(world, 3.0, FullStateSetpoint.hover(target))
    assert np.linalg.norm(vehicle.state().position_m - target) < 0.05


def test_vehicle_emergency_stop_locks_and_drops(vehicle: Vehicle, world: SimWorld) -> None:
    vehicle.emergency_stop()
    _step(world, 0.3, FullStateSetpoint.hover(START_M))
    telemetry = vehicle.telemetry()
    assert telemetry.locked and not telemetry.flying
    assert vehicle.state().velocity_mps[2] < -1.0  # falling: setpoints are ignored


def test_pose_source_gives_stamped_unit_poses(pose_source: PoseSource, world: SimWorld) -> None:
    assert isinstance(pose_source, PoseSource)
    first = pose_source.latest()
    world.clock.sleep_until_s(world.clock.now_s() + 0.05)
    second = pose_source.latest()
    assert isinstance(first, Pose) and isinstance(second, Pose)
    assert second.stamp_s > first.stamp_s
    assert np.isclose(np.linalg.norm(second.quat_xyzw), 1.0)
    assert np.allclose(first.position_m, START_M, atol=0.01)


def test_camera_gives_rgb_frames_of_the_configured_size(camera: Camera) -> None:
    assert isinstance(camera, Camera)
    frame = camera.latest()
    assert isinstance(frame, Frame)
    config = load_sim_profile().camera
    assert frame.rgb.shape == (config.height_px, config.width_px, 3)
    assert frame.rgb.dtype == np.uint8
    assert frame.rgb.std() > 5.0  # the room is in view, not a blank image


def test_policy_proposes_a_finite_waypoint(policy: Policy, world: SimWorld) -> None:
    assert isinstance(policy, Policy)
    state = world.vehicle.state()
    observation = Observation(
        stamp_s=0.0,
        image=world.camera.latest() if policy.needs_image else None,
        goal_heading_m=np.array([2.0, 1.0, 0.0]),
        velocity_heading_mps=np.zeros(3),
        yaw_rate_radps=0.0,
        state=state,
        goal_world_m=state.position_m + np.array([2.0, 1.0, 0.0]),
        plan_start=FlatState.at_rest(state.position_m),
    )
    waypoint = policy.propose(observation)
    assert np.all(np.isfinite(waypoint.as_array()))
    assert waypoint.position_m[0] > 0.0  # toward the goal


def test_a_real_time_lockstep_clock_keeps_pace_with_the_host(world: SimWorld) -> None:
    clock = LockstepClock(world.physics, real_time=True)
    wall_start_s = time.monotonic()
    clock.sleep_until_s(clock.now_s() + 0.25)
    assert time.monotonic() - wall_start_s >= 0.24
