"""The narrow seams between the flight loop and the world: one Protocol per seam.

Each seam has a real implementation (Crazyflie over cflib, OptiTrack, cameras,
wall clock) and simulated ones (PyBullet in-process; protocol-level stand-ins).
The loop knows only these Protocols.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from flight.types import Frame, FullStateSetpoint, Observation, Pose, VehicleState, Waypoint


class LinkError(RuntimeError):
    """A command did not reach the vehicle in time (its link is down or too poor); the
    vehicle goes on with what it had."""


@runtime_checkable
class Clock(Protocol):
    """Flight time. On hardware the wall clock; in the in-process sim, sleeping steps physics."""

    def now_s(self) -> float:
        """Seconds since an arbitrary epoch, monotonic."""
        ...

    def sleep_until_s(self, deadline_s: float) -> None:
        """Return once ``now_s() >= deadline_s`` (immediately if already past)."""
        ...


@dataclass(frozen=True)
class Telemetry:
    """Vehicle health as the Crazyflie reports it.

    Attributes:
        battery_v: battery voltage.
        armed: the supervisor's armed flag.
        flying: the supervisor's flying flag.
        tumbled: the supervisor detected a tumble.
        locked: the supervisor is locked (setpoint watchdog or e-stop; needs a reboot).
        link_quality: fraction of radio packets acknowledged, 0..1 (1.0 in the sim).
    """

    battery_v: float
    armed: bool
    flying: bool
    tumbled: bool
    locked: bool
    link_quality: float


@runtime_checkable
class Vehicle(Protocol):
    """A Crazyflie: commands in, state estimate and telemetry out."""

    def arm(self) -> None:
        """Arm the motors (the supervisor's arming request)."""
        ...

    def takeoff(self, height_m: float, duration_s: float) -> None:
        """Start a high-level take-off to the absolute height ``height_m`` (world z)."""
        ...

    def land(self, duration_s: float) -> None:
        """Start a high-level landing to the floor, ending with the motors stopped."""
        ...

    def send_setpoint(self, setpoint: FullStateSetpoint) -> None:
        """Stream one full-state setpoint (the caller keeps the 100 Hz rate)."""
        ...

    def stop(self) -> None:
        """Stop the motors (a stop setpoint)."""
        ...

    def emergency_stop(self) -> None:
        """Cut the motors at once and lock the supervisor."""
        ...

    def state(self) -> VehicleState:
        """The latest state estimate."""
        ...

    def telemetry(self) -> Telemetry:
        """The latest telemetry."""
        ...


@runtime_checkable
class PoseSource(Protocol):
    """The motion-capture pose of the vehicle's rigid body."""

    def latest(self) -> Pose | None:
        """The newest pose, or None when the body is not tracked."""
        ...


@runtime_checkable
class Camera(Protocol):
    """The onboard camera."""

    def latest(self) -> Frame | None:
        """The newest frame, or None when no frame has arrived."""
        ...


@runtime_checkable
class Policy(Protocol):
    """Turns an observation into the next waypoint (heading frame, see flight.types)."""

    name: str
    needs_image: bool

    def propose(self, observation: Observation) -> Waypoint:
        """The next waypoint for ``observation``."""
        ...
