"""Faults in the in-process sim (``sim.fly --fault``): the seams of one flight, made faulty.

- ``mocap-dropout``: the mocap pose stops updating (its stamp stays old).
- ``mocap-jump``: the mocap pose is offset by ``dx, dy, dz``.
- ``camera-freeze``: the camera gives the frame it had when the fault began.
- ``policy-nan``: the policy's waypoint is NaN.
- ``policy-timeout``: the policy's answer comes ``POLICY_STALL_S`` of simulated time
  late (:class:`LateDecider`), so the loop gives the decision up at its timeout, as a
  flight does when the perception worker answers late.
- ``battery-low``: the battery reads ``volts`` lower.
- ``link-loss``: nothing sent reaches the vehicle and its state is not heard; the
  simulated firmware's watchdogs act on the missing setpoints.

In-process the state estimate is the ground truth, so mocap faults change what the
monitor sees, not how the vehicle flies (``sim.sitl`` has the onboard estimator).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future
from typing import TypeVar

import numpy as np

from flight.events import EventLog
from flight.faults import IN_PROCESS_FAULTS, POLICY_STALL_S, Fault, FaultError
from flight.interfaces import Camera, LinkError, Policy, Telemetry
from flight.types import Frame, FullStateSetpoint, Observation, Pose, VehicleState, Waypoint
from planning.polynomial import PiecewisePolynomial
from sim.backends import SimPoseSource, SimVehicle

T = TypeVar("T")


class InjectedFaults:
    """The faults of one flight on the flight clock; each start and end is an event."""

    def __init__(self, faults: Sequence[Fault], now_s: Callable[[], float], events: EventLog):
        for fault in faults:
            if fault.kind not in IN_PROCESS_FAULTS:
                raise FaultError(
                    f"--fault {fault.kind}: not in the in-process sim "
                    f"(allowed: {', '.join(IN_PROCESS_FAULTS)}; sim.sitl has the others)"
                )
        self._faults = list(faults)
        self._now_s = now_s
        self._events = events
        self._on: set[int] = set()

    def active(self, kind: str) -> Fault | None:
        """The fault of ``kind`` that is on now, if any."""
        now_s = self._now_s()
        return next((f for f in self._faults if f.kind == kind and f.active(now_s)), None)

    def check(self, now_s: float, state: VehicleState) -> None:
        """A loop check: report the faults that began or ended (it never ends the flight)."""
        for index, fault in enumerate(self._faults):
            on = fault.active(now_s)
            if on and index not in self._on:
                self._on.add(index)
                values = ", ".join(f"{k}={v}" for k, v in fault.values.items())
                self._events.event(now_s, "fault", f"{fault.kind} {values}".strip(), "error")
            elif not on and index in self._on:
                self._on.discard(index)
                self._events.event(now_s, "fault-cleared", fault.kind)
        return None


class FaultyPoseSource:
    """Mocap with ``mocap-dropout`` and ``mocap-jump``."""

    def __init__(self, source: SimPoseSource, faults: InjectedFaults) -> None:
        self._source = source
        self._faults = faults
        self._last: Pose | None = None

    def latest(self) -> Pose | None:
        """The pose mocap reports now."""
        if self._faults.active("mocap-dropout") is not None:
            return self._last
        pose = self._source.latest()
        jump = self._faults.active("mocap-jump")
        if jump is not None:
            offset = [jump.number("dx"), jump.number("dy"), jump.number("dz")]
            pose = Pose(pose.stamp_s, pose.position_m + offset, pose.quat_xyzw)
        self._last = pose
        return pose


class FaultyCamera:
    """The camera with ``camera-freeze``."""

    def __init__(self, camera: Camera, faults: InjectedFaults) -> None:
        self._camera = camera
        self._faults = faults
        self._frozen: Frame | None = None

    def latest(self) -> Frame | None:
        """The frame now: rendered, or the frozen one."""
        if self._faults.active("camera-freeze") is None:
            self._frozen = None
            return self._camera.latest()
        if self._frozen is None:
            self._frozen = self._camera.latest()
        return self._frozen

    def age_s(self, now_s: float) -> float:
        """Seconds since the last fresh frame: renders are fresh when asked for, and a
        frozen camera's last fresh frame is from when the fault began."""
        freeze = self._faults.active("camera-freeze")
        return 0.0 if freeze is None else now_s - freeze.at_s


class FaultyPolicy:
    """The policy with ``policy-nan``."""

    def __init__(self, policy: Policy, faults: InjectedFaults) -> None:
        self._policy = policy
        self._faults = faults
        self.name = policy.name
        self.needs_image = policy.needs_image

    def propose(self, observation: Observation) -> Waypoint:
        """The policy's waypoint, unless a fault is on."""
        waypoint = self._policy.propose(observation)
        if self._faults.active("policy-nan") is not None:
            return Waypoint(np.full(3, np.nan), float("nan"))
        return waypoint


class LateDecider(Executor):
    """The loop's decider in simulated time: each decision is taken when asked for and
    handed over at once, or ``POLICY_STALL_S`` later while ``policy-timeout`` is on (the
    loop sees it pending until then, and gives it up at its decision timeout)."""

    def __init__(self, faults: InjectedFaults, now_s: Callable[[], float]) -> None:
        self._faults = faults
        self._now_s = now_s

    def submit(self, fn: Callable[..., T], /, *args: object, **kwargs: object) -> Future[T]:
        """Run ``fn`` now; its result is ready at once, or late under the fault."""
        late = self._faults.active("policy-timeout") is not None
        future: Future[T] = _ReadyAt(self._now_s, self._now_s() + (POLICY_STALL_S if late else 0.0))
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as error:  # the decision's failure is the loop's to handle
            future.set_exception(error)
        return future


class _ReadyAt(Future[T]):
    """A finished future that reports itself done only from ``ready_s`` on the clock."""

    def __init__(self, now_s: Callable[[], float], ready_s: float) -> None:
        super().__init__()
        self._now_s = now_s
        self._ready_s = ready_s

    def done(self) -> bool:
        """Finished, and its time has come."""
        return super().done() and self._now_s() >= self._ready_s


class FaultyVehicle:
    """The vehicle with ``link-loss`` and ``battery-low``."""

    def __init__(self, vehicle: SimVehicle, faults: InjectedFaults) -> None:
        self._vehicle = vehicle
        self._faults = faults
        self._heard: VehicleState = vehicle.state()

    def _link_up(self) -> bool:
        return self._faults.active("link-loss") is None

    def link_age_s(self, now_s: float) -> float:
        """Seconds since the vehicle was last heard."""
        loss = self._faults.active("link-loss")
        return 0.0 if loss is None else now_s - loss.at_s

    def arm(self) -> None:
        """Arm, if the link is up."""
        if self._link_up():
            self._vehicle.arm()

    def takeoff(self, height_m: float, duration_s: float) -> None:
        """Take off, if the link is up."""
        if self._link_up():
            self._vehicle.takeoff(height_m, duration_s)

    def land(self, duration_s: float) -> None:
        """Land, if the link is up."""
        if self._link_up():
            self._vehicle.land(duration_s)

    def send_setpoint(self, setpoint: FullStateSetpoint) -> None:
        """Send a setpoint, if the link is up."""
        if self._link_up():
            self._vehicle.send_setpoint(setpoint)

    def fly_plan(self, plan: PiecewisePolynomial) -> None:
        """Start a plan on the high-level commander.

        Raises:
            LinkError: the link is down (as an upload that gets no answer times out).
        """
        if not self._link_up():
            raise LinkError("link-loss: the plan's upload got no answer")
        self._vehicle.fly_plan(plan)

    def stop(self) -> None:
        """Stop the motors, if the link is up."""
        if self._link_up():
            self._vehicle.stop()

    def emergency_stop(self) -> None:
        """Cut the motors, if the link is up."""
        if self._link_up():
            self._vehicle.emergency_stop()

    def state(self) -> VehicleState:
        """The state last heard."""
        if self._link_up():
            self._heard = self._vehicle.state()
        return self._heard

    def telemetry(self) -> Telemetry:
        """The telemetry, the battery lowered by ``battery-low``."""
        telemetry = self._vehicle.telemetry()
        sag = self._faults.active("battery-low")
        if sag is None:
            return telemetry
        return Telemetry(
            telemetry.battery_v - sag.number("volts"),
            telemetry.armed,
            telemetry.flying,
            telemetry.tumbled,
            telemetry.locked,
            telemetry.link_quality,
        )


class SimProbes:
    """The monitor's probes on the faulty seams."""

    def __init__(
        self, pose: FaultyPoseSource, camera: FaultyCamera, vehicle: FaultyVehicle
    ) -> None:
        self._pose = pose
        self._camera = camera
        self._vehicle = vehicle

    def mocap_pose(self) -> Pose | None:
        """The mocap pose."""
        return self._pose.latest()

    def camera_age_s(self, now_s: float) -> float:
        """Seconds since a fresh frame."""
        return self._camera.age_s(now_s)

    def battery_v(self) -> float:
        """The battery voltage."""
        return self._vehicle.telemetry().battery_v

    def link_age_s(self, now_s: float) -> float:
        """Seconds since the vehicle was heard."""
        return self._vehicle.link_age_s(now_s)

    def distrust_mocap(self) -> None:
        """Nothing feeds mocap to the in-process vehicle (its estimate is the truth)."""
