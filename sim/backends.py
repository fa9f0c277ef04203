"""In-process implementations of the flight stack's seams, backed by the PyBullet physics."""

from __future__ import annotations

import time
from collections.abc import Callable

from flight.frames import tilt_rad
from flight.interfaces import Telemetry
from flight.types import FullStateSetpoint, Pose, VehicleState
from planning.polynomial import PiecewisePolynomial
from sim.commander import Commander
from sim.physics import Physics

TUMBLE_TILT_RAD = 1.0  # the supervisor's tumble detection: tilted beyond ~60 degrees
NOMINAL_BATTERY_V = 4.0


class LockstepClock:
    """Flight time is physics time: sleeping steps the simulation.

    ``on_step`` runs after every physics step (collision detection). With ``real_time``
    the clock also waits on the host clock so the flight plays at real speed (for the
    GUI); otherwise it runs as fast as the host allows.
    """

    def __init__(
        self,
        physics: Physics,
        on_step: Callable[[], None] | None = None,
        real_time: bool = False,
    ) -> None:
        self._physics = physics
        self._on_step = on_step
        self._half_step_s = 0.5 / physics.physics_hz
        self._wall_offset_s = time.monotonic() - physics.time_s if real_time else None

    def now_s(self) -> float:
        """Simulated seconds since the world was created."""
        return self._physics.time_s

    def sleep_until_s(self, deadline_s: float) -> None:
        """Step physics until the deadline (to the nearest physics step)."""
        while self._physics.time_s < deadline_s - self._half_step_s:
            self._physics.step()
            if self._on_step is not None:
                self._on_step()
        if self._wall_offset_s is not None:
            lead_s = self._wall_offset_s + self._physics.time_s - time.monotonic()
            if lead_s > 0:
                time.sleep(lead_s)


class SimVehicle:
    """A Crazyflie in the in-process physics.

    Differs from hardware: the state estimate is the ground truth (no Kalman filter,
    no mocap noise or latency); commands arrive instantly with no radio loss; the
    battery holds a nominal voltage; arming is a flag that gates the setpoints; ``flying``
    is whether the motors run now (the firmware keeps the flag 2 s longer).
    """

    def __init__(self, physics: Physics, armed: bool = False) -> None:
        self._physics = physics
        self._armed = armed
        self._landing = False

    def arm(self) -> None:
        """Arm the motors."""
        self._armed = True

    def takeoff(self, height_m: float, duration_s: float) -> None:
        """Start a high-level take-off to the absolute height ``height_m``."""
        self._high_level().takeoff(height_m, duration_s, self._physics.time_s, self.state())

    @property
    def landing(self) -> bool:
        """Whether the vehicle is landing (a touchdown is then no collision): a commanded
        landing, or the descent that ends a plan on the floor (its landing tail)."""
        return self._landing or self._physics.commander.descending_to_floor(self._physics.time_s)

    def land(self, duration_s: float) -> None:
        """Start a high-level landing to the floor (z = 0); the motors stop on arrival."""
        self._landing = True
        self._high_level().land(0.0, duration_s, self._physics.time_s, self.state())

    def send_setpoint(self, setpoint: FullStateSetpoint) -> None:
        """Hand a full-state setpoint to the simulated commander (ignored while disarmed)."""
        if self._armed:
            self._physics.commander.set_setpoint(setpoint, self._physics.time_s)

    def fly_plan(self, plan: PiecewisePolynomial) -> None:
        """Start ``plan`` now on the high-level commander (streaming, if any, ends first),
        as :meth:`flight.crazyflie.CrazyflieVehicle.fly_plan` uploads and starts it."""
        if self._armed:
            self._high_level().fly_plan(plan, self._physics.time_s)

    def stop(self) -> None:
        """Stop the motors."""
        self._physics.commander.stop(self._physics.time_s)

    def emergency_stop(self) -> None:
        """Stop the motors and lock the commander."""
        self._physics.commander.emergency_stop(self._physics.time_s)
        self._armed = False

    def _high_level(self) -> Commander:
        """The commander, switched from streaming to high-level commands as cflib requires."""
        commander = self._physics.commander
        commander.notify_setpoint_stop(self._physics.time_s, self._physics.state())
        return commander

    def state(self) -> VehicleState:
        """Ground truth, standing in for the onboard estimate."""
        return self._physics.state()

    def telemetry(self) -> Telemetry:
        """Supervisor flags derived from the simulated state."""
        state = self._physics.state()
        return Telemetry(
            battery_v=NOMINAL_BATTERY_V,
            armed=self._armed,
            flying=self._physics.motors_running,
            tumbled=tilt_rad(state.quat_xyzw) > TUMBLE_TILT_RAD,
            locked=self._physics.commander.locked,
            link_quality=1.0,
        )


class SimPoseSource:
    """Motion capture from the physics' ground truth (no noise, latency or dropouts yet)."""

    def __init__(self, physics: Physics) -> None:
        self._physics = physics

    def latest(self) -> Pose:
        """The vehicle's true pose now."""
        state = self._physics.state()
        return Pose(state.stamp_s, state.position_m, state.quat_xyzw)
