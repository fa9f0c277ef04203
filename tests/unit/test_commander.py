"""The commander's setpoint semantics and the firmware watchdog, alone and in the physics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flight.frames import quat_to_yaw, tilt_rad
from flight.types import FullStateSetpoint, VehicleState
from sim.commander import (
    COMMANDER_WDT_TIMEOUT_SHUTDOWN_S,
    COMMANDER_WDT_TIMEOUT_STABILIZE_S,
    Commander,
    CommanderMode,
)
from sim.physics import Physics
from sim.stabilizer.setpoint import Mode, Setpoint
from sim.vehicle_params import load_vehicle

HOVER_M = np.array([0.2, -0.3, 1.0])
SETPOINT = FullStateSetpoint.hover(HOVER_M, yaw_rad=0.7)
CRUISE_MPS = 0.3


def state_at(position_m: np.ndarray | list[float]) -> VehicleState:
    level = np.array([0.0, 0.0, 0.0, 1.0])
    return VehicleState(0.0, np.asarray(position_m), np.zeros(3), level, np.zeros(3))


def test_idle_until_the_first_setpoint_and_never_locks() -> None:
    commander = Commander()
    assert commander.mode is CommanderMode.IDLE
    assert commander.active_setpoint(100.0) is None
    assert not commander.locked


def test_streaming_then_level_hold_then_locked() -> None:
    commander = Commander()
    assert commander.set_setpoint(SETPOINT, 1.0)
    assert commander.active_setpoint(1.0 + 0.49) is SETPOINT
    assert commander.mode is CommanderMode.STREAMING

    held = commander.active_setpoint(1.0 + COMMANDER_WDT_TIMEOUT_STABILIZE_S + 0.01)
    assert commander.mode is CommanderMode.LEVEL_HOLD
    # The firmware's level-out: no horizontal control, level, zero yaw rate, the last z.
    assert isinstance(held, Setpoint)
    assert (held.mode_x, held.mode_y, held.mode_z) == (Mode.DISABLE, Mode.DISABLE, Mode.ABS)
    assert (held.mode_roll, held.mode_pitch, held.mode_yaw) == (Mode.ABS, Mode.ABS, Mode.VELOCITY)
    assert held.attitude_deg[:2] == (0.0, 0.0) and held.attitude_rate_dps[2] == 0.0
    assert held.position_m[2] == pytest.approx(HOVER_M[2])

    late_s = 1.0 + COMMANDER_WDT_TIMEOUT_SHUTDOWN_S + 0.01
    assert commander.active_setpoint(late_s) is None
    assert commander.mode is CommanderMode.LOCKED
    assert commander.locked
    assert not commander.set_setpoint(SETPOINT, late_s)
    assert commander.active_setpoint(late_s) is None

    commander.reset_lock()
    assert commander.mode is CommanderMode.IDLE
    assert commander.set_setpoint(SETPOINT, late_s + 1.0)
    assert commander.active_setpoint(late_s + 1.0) is SETPOINT


def test_a_late_setpoint_finds_the_commander_locked() -> None:
    # The watchdog runs on every call, not only when the controller asks.
    commander = Commander()
    commander.set_setpoint(SETPOINT, 0.0)
    assert not commander.set_setpoint(SETPOINT, COMMANDER_WDT_TIMEOUT_SHUTDOWN_S + 0.1)
    assert commander.locked


def test_a_fresh_setpoint_leaves_level_hold() -> None:
    commander = Commander()
    commander.set_setpoint(SETPOINT, 0.0)
    commander.active_setpoint(1.0)
    assert commander.mode is CommanderMode.LEVEL_HOLD
    assert commander.set_setpoint(SETPOINT, 1.5)
    assert commander.active_setpoint(1.5) is SETPOINT


def test_stop_turns_the_motors_off_without_locking() -> None:
    commander = Commander()
    commander.set_setpoint(SETPOINT, 0.0)
    commander.stop(0.1)
    assert commander.mode is CommanderMode.IDLE
    assert commander.active_setpoint(10.0) is None
    assert not commander.locked
    assert commander.set_setpoint(SETPOINT, 10.0)
    assert commander.mode is CommanderMode.STREAMING


def test_emergency_stop_locks() -> None:
    commander = Commander()
    commander.set_setpoint(SETPOINT, 0.0)
    commander.emergency_stop(0.1)
    assert commander.locked
    assert commander.active_setpoint(0.1) is None
    assert not commander.set_setpoint(SETPOINT, 0.2)


def cruise_setpoint(t_s: float) -> FullStateSetpoint:
    """Flying along +x at CRUISE_MPS through HOVER_M, heading 0.7 rad."""
    return FullStateSetpoint(
        position_m=HOVER_M + np.array([CRUISE_MPS * t_s, 0.0, 0.0]),
        velocity_mps=np.array([CRUISE_MPS, 0.0, 0.0]),
        acceleration_mps2=np.zeros(3),
        quat_xyzw=SETPOINT.quat_xyzw,
        body_rates_radps=np.zeros(3),
    )


def test_watchdog_in_flight_levels_holds_altitude_then_stops_and_locks() -> None:
    params = load_vehicle("cf21")
    with Physics(params) as physics:
        physics.reset(HOVER_M, yaw_rad=0.7, hovering=True)
        while physics.time_s < 2.0:  # streaming at 100 Hz, cruising at CRUISE_MPS
            physics.commander.set_setpoint(cruise_setpoint(physics.time_s), physics.time_s)
            physics.step_for(0.01)
        last_setpoint_s = physics.time_s - 0.01
        assert physics.state().velocity_mps[0] == pytest.approx(CRUISE_MPS, abs=0.05)

        physics.step_for(COMMANDER_WDT_TIMEOUT_STABILIZE_S + 0.01)
        assert physics.commander.mode is CommanderMode.LEVEL_HOLD
        speed_at_switch_mps = np.linalg.norm(physics.state().velocity_mps[:2])
        tilts, heights = [], []
        while physics.time_s < last_setpoint_s + COMMANDER_WDT_TIMEOUT_STABILIZE_S + 1.0:
            physics.step()
            state = physics.state()
            tilts.append(tilt_rad(state.quat_xyzw))
            heights.append(state.position_m[2])
        # Level at the last setpoint's altitude, with no horizontal control: it drifts on,
        # only drag slowing it (the firmware's level-out; measured 0.14 -> 0.05 m/s in 1 s).
        assert max(tilts) < math.radians(5.0)
        assert max(abs(z - HOVER_M[2]) for z in heights) < 0.10
        speed_mps = np.linalg.norm(physics.state().velocity_mps[:2])
        assert 0.2 * speed_at_switch_mps < speed_mps < 0.9 * speed_at_switch_mps
        assert physics.motors_running

        physics.step_for(last_setpoint_s + COMMANDER_WDT_TIMEOUT_SHUTDOWN_S + 0.01 - physics.time_s)
        assert physics.commander.mode is CommanderMode.LOCKED
        assert not physics.motors_running
        z_locked_m = physics.state().position_m[2]

        assert not physics.commander.set_setpoint(SETPOINT, physics.time_s)
        physics.step_for(0.4)
        # The motors spin down (first order, 0.07 s) and the vehicle falls.
        assert np.all(physics.vehicle.motor_thrusts_n < 0.1 * params.hover_thrust_per_motor_n)
        state = physics.state()
        assert state.velocity_mps[2] < -1.0
        assert state.position_m[2] < z_locked_m - 0.2
        assert physics.commander.locked


def test_high_level_commands_wait_for_notify_setpoint_stop() -> None:
    commander = Commander()
    assert commander.set_setpoint(SETPOINT, 0.0)
    assert not commander.land(0.0, 2.0, 0.1, state_at(HOVER_M))  # ignored while streaming
    assert commander.mode is CommanderMode.STREAMING
    commander.notify_setpoint_stop(0.1, state_at(HOVER_M))
    assert commander.mode is CommanderMode.HIGH_LEVEL
    held = commander.active_setpoint(0.5)
    assert held is not None
    np.testing.assert_allclose(held.position_m, HOVER_M, atol=1e-9)  # holds the last setpoint
    assert quat_to_yaw(held.quat_xyzw) == pytest.approx(0.7)
    assert commander.go_to(np.array([1.0, 1.0, 1.5, 0.0]), 2.0, 0.5, state_at(HOVER_M))
    assert commander.set_setpoint(SETPOINT, 0.6)  # a streamed setpoint preempts it
    assert commander.mode is CommanderMode.STREAMING


def test_take_off_then_land_in_the_physics() -> None:
    with Physics(load_vehicle("cf21")) as physics:
        physics.reset(np.array([0.5, 0.0, 0.02]), yaw_rad=0.3, hovering=False)
        assert physics.commander.takeoff(1.0, 2.0, physics.time_s, physics.state())
        physics.step_for(3.0)
        state = physics.state()
        np.testing.assert_allclose(state.position_m, [0.5, 0.0, 1.0], atol=0.03)
        assert quat_to_yaw(state.quat_xyzw) == pytest.approx(0.3, abs=0.02)
        assert physics.commander.land(0.0, 2.5, physics.time_s, state)
        physics.step_for(1.0)
        assert 0.3 < physics.state().position_m[2] < 0.95  # descending, not dropped
        physics.step_for(2.5)
        assert physics.commander.mode is CommanderMode.IDLE and not physics.motors_running
        assert physics.state().position_m[2] < 0.05
        assert not physics.commander.locked


def test_a_landing_tail_holds_then_descends_to_the_floor_where_the_plan_ends() -> None:
    from flight.loop import LOST_LINK_HOLD_S, MIN_LANDING_S, with_landing_tail
    from flight.types import FlatState
    from planning.minsnap import EndCondition, plan_segment

    start = FlatState.at_rest(HOVER_M, 0.7)
    plan = plan_segment(start, np.array([1.2, 0.2, 1.2, 0.3]), 1.5, EndCondition.REST)
    tailed = with_landing_tail(plan, landing_speed_mps=0.2)
    assert tailed.duration_s == pytest.approx(1.5 + LOST_LINK_HOLD_S + max(MIN_LANDING_S, 6.0))
    for t_s in (0.0, 0.7, 1.5):  # the plan itself is unchanged
        np.testing.assert_allclose(tailed.evaluate(t_s), plan.evaluate(t_s), atol=1e-12)
    held = tailed.sample(1.5 + LOST_LINK_HOLD_S)
    np.testing.assert_allclose(held.position_m, [1.2, 0.2, 1.2], atol=1e-9)
    np.testing.assert_allclose(held.velocity_mps, 0.0, atol=1e-9)
    end = tailed.sample(tailed.duration_s)
    np.testing.assert_allclose(end.position_m, [1.2, 0.2, 0.0], atol=1e-9)
    np.testing.assert_allclose(end.velocity_mps, 0.0, atol=1e-9)
    assert end.yaw_rad == pytest.approx(0.3)
    commander = Commander()
    assert commander.fly_plan(tailed, 10.0)
    assert not commander.descending_to_floor(10.0 + 1.5 + LOST_LINK_HOLD_S - 0.01)
    assert commander.descending_to_floor(10.0 + 1.5 + LOST_LINK_HOLD_S + 0.01)
    assert commander.descending_to_floor(10.0 + tailed.duration_s + 5.0)  # resting there
    assert not Commander().descending_to_floor(0.0)
