"""The in-flight monitor: each case's condition, delay and action, and its events."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from flight.config import ConfigError, parse
from flight.events import EventLog
from flight.failsafe import Failsafe, FailsafeConfig, FlightMonitor
from flight.geofence import Geofence
from flight.types import Pose, VehicleState

FENCE = Geofence.box((-2.0, -2.0, 0.0), (2.0, 2.0, 2.0), margin_m=0.2)


@dataclass
class Probes:
    """Probes a test sets by hand."""

    pose: Pose | None = None
    camera_age: float = 0.0
    battery: float = 4.0
    link_age: float = 0.0
    distrusted: list[bool] = field(default_factory=list)

    def mocap_pose(self) -> Pose | None:
        return self.pose

    def camera_age_s(self, now_s: float) -> float:
        return self.camera_age

    def battery_v(self) -> float:
        return self.battery

    def link_age_s(self, now_s: float) -> float:
        return self.link_age

    def distrust_mocap(self) -> None:
        self.distrusted.append(True)


def state(
    now_s: float,
    position: tuple[float, float, float] = (0.0, 0.0, 1.0),
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> VehicleState:
    return VehicleState(
        now_s, np.array(position), np.array(velocity), np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3)
    )


def monitor(probes: Probes, config: FailsafeConfig | None = None) -> tuple[FlightMonitor, EventLog]:
    events = EventLog(0.0)
    return FlightMonitor(config or FailsafeConfig(), events, probes, FENCE), events


def check(mon: FlightMonitor, probes: Probes, now_s: float):
    """One check at ``now_s`` with a fresh mocap pose."""
    probes.pose = Pose(now_s, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 0.0, 1.0]))
    return mon.check(now_s, state(now_s))


def run(mon: FlightMonitor, probes: Probes, times: np.ndarray, fresh_pose: bool = True):
    verdicts = []
    for now_s in times:
        if fresh_pose:
            probes.pose = Pose(now_s, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 0.0, 1.0]))
        verdicts.append(mon.check(now_s, state(now_s)))
    return verdicts


TICKS = np.arange(0.0, 6.0, 0.01)


def test_a_healthy_flight_needs_no_action() -> None:
    probes = Probes()
    mon, events = monitor(probes)
    assert all(v.action is None for v in run(mon, probes, TICKS))
    assert events.kinds() == []


def test_mocap_lost_lands_after_its_delay_and_distrusts_mocap() -> None:
    probes = Probes()
    mon, events = monitor(probes)
    run(mon, probes, TICKS[:100])  # poses up to 0.99 s
    verdicts = run(mon, probes, TICKS[100:200], fresh_pose=False)
    first_land = next(i for i, v in enumerate(verdicts) if v.action == "land")
    assert TICKS[100 + first_land] == pytest.approx(0.99 + 0.3, abs=0.015)
    assert verdicts[first_land].reason == "mocap lost" and verdicts[first_land].hold_policy
    assert events.kinds() == ["mocap-lost"] and probes.distrusted == [True]


def test_a_mocap_jump_is_latched() -> None:
    probes = Probes()
    mon, events = monitor(probes)
    run(mon, probes, TICKS[:50])
    probes.pose = Pose(0.5, np.array([0.6, 0.0, 1.0]), np.array([0.0, 0.0, 0.0, 1.0]))
    assert mon.check(0.5, state(0.5)).action is None  # waits its 0.3 s
    for now_s in np.arange(0.51, 0.9, 0.01):  # consistent poses again, at the jumped place
        probes.pose = Pose(now_s, np.array([0.6, 0.0, 1.0]), np.array([0.0, 0.0, 0.0, 1.0]))
        verdict = mon.check(now_s, state(now_s))
    assert verdict.action == "land"
    assert events.kinds() == ["mocap-jump", "mocap-lost"]


def test_with_the_link_lost_a_pose_off_the_stale_velocity_is_no_jump() -> None:
    probes = Probes()
    mon, events = monitor(probes)
    run(mon, probes, TICKS[:50])
    stale = state(0.49, velocity=(0.5, 0.0, 0.0))  # last heard at 0.5 m/s; it stopped since
    probes.link_age = 1.0
    for now_s in (0.5, 1.4, 2.3):  # checks 0.9 s apart, as while uploads time out
        probes.pose = Pose(now_s, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 0.0, 1.0]))
        mon.check(now_s, stale)
    assert "mocap-jump" not in events.kinds() and "link-lost" in events.kinds()


def test_a_stalled_camera_holds_then_lands_and_a_recovery_resumes() -> None:
    probes = Probes()
    mon, events = monitor(probes)
    probes.camera_age = 0.4
    assert check(mon, probes, 1.0).action is None
    probes.camera_age = 0.6
    hold = check(mon, probes, 1.2)
    assert hold.action == "hold" and hold.hold_policy
    probes.camera_age = 0.0
    assert check(mon, probes, 1.3).action is None
    assert events.kinds() == ["camera-stalled", "camera-stalled-cleared"]
    probes.camera_age = 0.6
    assert check(mon, probes, 2.0).action == "hold"
    probes.camera_age = 2.7
    assert check(mon, probes, 4.1).action == "land"  # held 2 s


def test_perception_failures_hold_at_once_and_land_after_the_configured_time() -> None:
    probes = Probes()
    config = FailsafeConfig(perception=Failsafe("hold", after_s=1.0, land_after_s=1.5))
    mon, _ = monitor(probes, config)
    mon.perception(1.0, True, "NaN")
    assert check(mon, probes, 1.0).action == "hold"
    assert check(mon, probes, 2.4).action == "hold"
    assert check(mon, probes, 2.6).action == "land"
    mon.perception(2.7, False)
    assert check(mon, probes, 2.7).action is None


def test_a_low_battery_lands_once_it_has_lasted() -> None:
    probes = Probes(battery=3.1)
    mon, _ = monitor(probes)
    assert check(mon, probes, 0.0).action is None
    assert check(mon, probes, 0.99).action is None
    assert check(mon, probes, 1.01).action == "land"


def test_a_lost_link_acts_when_it_is_back() -> None:
    probes = Probes(link_age=0.5)
    mon, events = monitor(probes)
    assert check(mon, probes, 1.0).action is None  # nothing sent would arrive
    probes.link_age = 0.0
    assert check(mon, probes, 1.6).action == "land"
    assert events.kinds() == ["link-lost", "link-lost-cleared"]


def test_a_predicted_fence_breach_lands() -> None:
    probes = Probes()
    mon, events = monitor(probes)
    moving = state(0.0, (1.6, 0.0, 1.0), (1.0, 0.0, 0.0))
    probes.pose = Pose(0.0, moving.position_m, moving.quat_xyzw)
    verdict = mon.check(0.0, moving)
    assert verdict.action == "land" and verdict.reason == "geofence"
    assert "geofence" in events.kinds()


def test_warn_only_logs() -> None:
    probes = Probes(battery=3.0)
    config = FailsafeConfig(battery_low=FailsafeConfig().battery_low.__class__("warn", 0.0))
    mon, events = monitor(probes, config)
    assert check(mon, probes, 0.0).action is None
    assert events.kinds() == ["battery-low"]


def test_failsafe_settings_are_checked() -> None:
    with pytest.raises(ValueError, match="land_after_s goes with action 'hold'"):
        Failsafe("land", 0.0, 1.0)
    with pytest.raises(ValueError, match="must not be negative"):
        Failsafe("hold", -1.0)
    with pytest.raises(ConfigError, match=r"failsafe\.camera_stalled\.action' must be one of"):
        parse({"camera_stalled": {"action": "ignore"}}, FailsafeConfig, "f.yaml", "failsafe")
