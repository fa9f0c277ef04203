"""The contract of each seam (``flight.interfaces``), one check per behaviour, run against
every implementation: the in-process sim's (``tests/unit/test_contracts.py``) and the
hardware classes against ``sim.sitl`` over loopback (``tests/sitl/test_hardware_contracts.py``).

A :class:`Rig` is one implementation of every seam, with the vehicle hovering at
``start_m`` and a way to stream setpoints to it on its own clock.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from flight.interfaces import Camera, Clock, Policy, PoseSource, Telemetry, Vehicle
from flight.types import FlatState, Frame, FullStateSetpoint, Observation, Pose, VehicleState

SETPOINT_PERIOD_S = 0.01
TELEMETRY_WAITS = 25
FOLLOW_TOLERANCE_M = 0.08
"""A step of 0.4 m is followed to within this in 3 s."""


@dataclass
class Rig:
    """One implementation of each seam; the vehicle hovers at ``start_m``."""

    vehicle: Vehicle
    pose_source: PoseSource
    camera: Camera
    policy: Policy
    clock: Clock
    start_m: np.ndarray
    frame_size_px: tuple[int, int]
    """(height, width) of the frames the loop is given."""
    hold_tolerance_m: float = 0.05
    """How near a hover setpoint the vehicle must hold (mocap noise and the estimator)."""

    def stream(self, seconds: float, setpoint: FullStateSetpoint) -> None:
        """Send ``setpoint`` every 10 ms for ``seconds`` on the rig's clock."""
        end_s = self.clock.now_s() + seconds
        while (now_s := self.clock.now_s()) < end_s:
            self.vehicle.send_setpoint(setpoint)
            self.clock.sleep_until_s(now_s + SETPOINT_PERIOD_S)


def vehicle_holds_a_hover_setpoint(rig: Rig) -> None:
    assert isinstance(rig.vehicle, Vehicle)
    rig.stream(1.0, FullStateSetpoint.hover(rig.start_m))
    state = rig.vehicle.state()
    assert isinstance(state, VehicleState)
    assert np.linalg.norm(state.position_m - rig.start_m) < rig.hold_tolerance_m
    assert np.linalg.norm(state.velocity_mps) < 0.1
    telemetry = rig.vehicle.telemetry()
    assert isinstance(telemetry, Telemetry)
    assert telemetry.armed and telemetry.flying and not telemetry.locked
    assert 3.0 < telemetry.battery_v < 4.3


def vehicle_follows_a_moved_setpoint(rig: Rig) -> None:
    target = rig.start_m + np.array([0.3, 0.2, 0.2])
    rig.stream(3.0, FullStateSetpoint.hover(target))
    assert np.linalg.norm(rig.vehicle.state().position_m - target) < FOLLOW_TOLERANCE_M


def vehicle_emergency_stop_locks_and_drops(rig: Rig) -> None:
    rig.vehicle.emergency_stop()
    rig.stream(0.3, FullStateSetpoint.hover(rig.start_m))
    assert rig.vehicle.state().velocity_mps[2] < -1.0  # falling: setpoints are ignored
    telemetry = rig.vehicle.telemetry()
    # The firmware keeps its flying flag 2 s after the motors stop (and sends it at 10 Hz).
    for _ in range(TELEMETRY_WAITS):
        if telemetry.locked and not telemetry.flying:
            break
        rig.stream(0.1, FullStateSetpoint.hover(rig.start_m))
        telemetry = rig.vehicle.telemetry()
    assert telemetry.locked and not telemetry.flying, telemetry


def pose_source_gives_stamped_unit_poses(rig: Rig) -> None:
    assert isinstance(rig.pose_source, PoseSource)
    first = rig.pose_source.latest()
    rig.clock.sleep_until_s(rig.clock.now_s() + 0.05)
    second = rig.pose_source.latest()
    assert isinstance(first, Pose) and isinstance(second, Pose)
    assert second.stamp_s > first.stamp_s
    assert np.isclose(np.linalg.norm(second.quat_xyzw), 1.0)
    assert np.allclose(first.position_m, rig.start_m, atol=rig.hold_tolerance_m)


def camera_gives_rgb_frames_of_the_configured_size(rig: Rig) -> None:
    assert isinstance(rig.camera, Camera)
    frame = rig.camera.latest()
    assert isinstance(frame, Frame)
    assert frame.rgb.shape == (*rig.frame_size_px, 3)
    assert frame.rgb.dtype == np.uint8
    assert frame.rgb.std() > 5.0  # the room is in view, not a blank image


def policy_proposes_a_finite_waypoint(rig: Rig) -> None:
    assert isinstance(rig.policy, Policy)
    state = rig.vehicle.state()
    toward = np.array([2.0, 1.0, 0.0])
    observation = Observation(
        stamp_s=0.0,
        image=rig.camera.latest() if rig.policy.needs_image else None,
        goal_heading_m=toward,
        velocity_heading_mps=np.zeros(3),
        yaw_rate_radps=0.0,
        state=state,
        goal_world_m=state.position_m + toward,
        plan_start=FlatState.at_rest(state.position_m),
    )
    waypoint = rig.policy.propose(observation)
    assert np.all(np.isfinite(waypoint.as_array()))
    assert np.linalg.norm(waypoint.position_m) <= 2.0  # within a decision's reach


CONTRACTS: dict[str, Callable[[Rig], None]] = {
    check.__name__: check
    for check in (
        vehicle_holds_a_hover_setpoint,
        vehicle_follows_a_moved_setpoint,
        vehicle_emergency_stop_locks_and_drops,
        pose_source_gives_stamped_unit_poses,
        camera_gives_rgb_frames_of_the_configured_size,
        policy_proposes_a_finite_waypoint,
    )
}
"""Every contract, by name."""
