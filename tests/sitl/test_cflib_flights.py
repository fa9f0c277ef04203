"""Plain cflib scripts fly the simulated Crazyflie on forwarded mocap poses."""

from __future__ import annotations

import time

import numpy as np
from cflib.crazyflie.mem import MemoryElement, Poly4D
from sitl_clients import Mocap, distance, flying_on_mocap, position

from flight.types import FlatState
from planning.minsnap import EndCondition, plan_segment
from sim.sitl.bus import ControlClient

TARGET = [-0.5, -1.0, 1.0]  # clear of the lab's furniture


def landed_below(control: ControlClient, target: list[float]) -> bool:
    status = control.request("status")
    here = status["position_m"]
    return not status["motors_running"] and here[2] < 0.05 and distance(here[:2], target[:2]) < 0.1


def test_high_level_takeoff_go_to_land(control: ControlClient, mocap: Mocap) -> None:
    with flying_on_mocap(mocap) as cf:
        commander = cf.high_level_commander
        commander.takeoff(1.0, 2.0)
        time.sleep(2.5)
        assert abs(position(control)[2] - 1.0) < 0.1
        commander.go_to(*TARGET, 0.0, 3.0)
        time.sleep(3.5)
        assert distance(position(control), TARGET) < 0.1
        commander.land(0.0, 2.0)
        time.sleep(2.5)
        assert landed_below(control, TARGET)
    assert not control.request("status")["collided"]


def test_streamed_full_state_setpoints(control: ControlClient, mocap: Mocap) -> None:
    start = np.array(position(control))
    hover = start + np.array([0.0, 0.0, 1.0])
    legs = [
        plan_segment(FlatState.at_rest(start), np.append(hover, 0.0), 2.0, EndCondition.REST),
        plan_segment(FlatState.at_rest(hover), np.append(TARGET, 0.0), 3.0, EndCondition.REST),
    ]
    with flying_on_mocap(mocap) as cf:
        for plan in legs:
            t0 = time.monotonic()
            while (elapsed := time.monotonic() - t0) < plan.duration_s + 0.5:
                state = plan.sample(min(elapsed, plan.duration_s))
                half = 0.5 * state.yaw_rad
                cf.commander.send_full_state_setpoint(
                    state.position_m,
                    state.velocity_mps,
                    state.acceleration_mps2,
                    [0.0, 0.0, np.sin(half), np.cos(half)],
                    0.0,
                    0.0,
                    0.0,
                )
                time.sleep(0.01)
        assert distance(position(control), TARGET) < 0.1
        cf.commander.send_notify_setpoint_stop()
        cf.high_level_commander.land(0.0, 2.0)
        time.sleep(2.5)
        assert landed_below(control, TARGET)


def test_uploaded_poly4d_trajectory(control: ControlClient, mocap: Mocap) -> None:
    climb = plan_segment(
        FlatState.at_rest(np.zeros(3)), np.array([*TARGET[:2], 0.0, 0.0]), 3.0, EndCondition.REST
    )
    with flying_on_mocap(mocap) as cf:
        memory = cf.mem.get_mems(MemoryElement.TYPE_TRAJ)[0]
        memory.trajectory = [
            Poly4D(
                piece.duration_s,
                *(Poly4D.Poly(list(row)) for row in piece.coeffs),
            )
            for piece in climb.pieces
        ]
        assert memory.write_data_sync()
        commander = cf.high_level_commander
        commander.define_trajectory(1, 0, len(climb.pieces))
        commander.takeoff(1.0, 2.0)
        time.sleep(2.5)
        commander.start_trajectory(1, 1.0, relative_position=True)  # from where it hovers
        time.sleep(climb.duration_s + 0.5)
        assert distance(position(control), TARGET) < 0.1
        commander.land(0.0, 2.0)
        time.sleep(2.5)
        assert landed_below(control, TARGET)


def test_a_contact_with_an_obstacle_is_latched_with_when_and_where(
    control: ControlClient, mocap: Mocap
) -> None:
    box_face_x_m = 2.5  # the lab's 1 m box, 2.5 <= x <= 3.1, -1.7 <= y <= -1.1
    with flying_on_mocap(mocap) as cf:
        commander = cf.high_level_commander
        commander.takeoff(1.0, 2.0)
        time.sleep(2.5)
        before = control.request("status")
        assert not before["collided"] and before["collision"] is None
        commander.go_to(2.8, -1.4, 0.6, 0.0, 4.0)  # straight into the box's side
        time.sleep(4.5)
        commander.stop()
    status = control.request("status")
    contact = status["collision"]
    assert status["collided"] and contact is not None
    assert before["time_s"] < contact["time_s"] < status["time_s"]
    x_m, y_m, z_m = contact["position_m"]
    assert box_face_x_m - 0.15 < x_m < box_face_x_m and -1.75 < y_m < -1.05 and 0.3 < z_m < 1.05
    assert contact["body"]
