"""Frozen value types shared by the whole stack.

Conventions, everywhere in the project:
- SI units, with the unit in the field name (``_m``, ``_mps``, ``_rad``, ``_s``).
- World frame: right-handed, Z up, gravity along -Z.
- Quaternions are ``(x, y, z, w)`` arrays; conversions live in :mod:`flight.frames`.
- Vectors are float64 numpy arrays of shape (3,).
- The *heading frame* is centred on the vehicle, X along its yaw heading, Z up (roll
  and pitch removed). Policies see the goal and velocity in this frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FloatArray = np.ndarray


def _vec(values: object, size: int = 3) -> FloatArray:
    array = np.asarray(values, dtype=float).reshape(size)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class Pose:
    """A stamped rigid-body pose in the world frame."""

    stamp_s: float
    position_m: FloatArray
    quat_xyzw: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_m", _vec(self.position_m))
        object.__setattr__(self, "quat_xyzw", _vec(self.quat_xyzw, 4))


@dataclass(frozen=True)
class VehicleState:
    """The vehicle's state estimate.

    Attributes:
        stamp_s: time of the estimate on the flight clock.
        position_m: position in the world frame.
        velocity_mps: velocity in the world frame.
        quat_xyzw: attitude, body to world.
        body_rates_radps: angular velocity in the body frame.
    """

    stamp_s: float
    position_m: FloatArray
    velocity_mps: FloatArray
    quat_xyzw: FloatArray
    body_rates_radps: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_m", _vec(self.position_m))
        object.__setattr__(self, "velocity_mps", _vec(self.velocity_mps))
        object.__setattr__(self, "quat_xyzw", _vec(self.quat_xyzw, 4))
        object.__setattr__(self, "body_rates_radps", _vec(self.body_rates_radps))


@dataclass(frozen=True)
class FullStateSetpoint:
    """A full-state setpoint as the Crazyflie's full-state commander takes it.

    Attributes:
        position_m: desired position, world frame.
        velocity_mps: desired velocity, world frame.
        acceleration_mps2: desired acceleration, world frame (gravity excluded).
        quat_xyzw: desired attitude, body to world.
        body_rates_radps: desired angular velocity, body frame (roll, pitch, yaw rate).
    """

    position_m: FloatArray
    velocity_mps: FloatArray
    acceleration_mps2: FloatArray
    quat_xyzw: FloatArray
    body_rates_radps: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_m", _vec(self.position_m))
        object.__setattr__(self, "velocity_mps", _vec(self.velocity_mps))
        object.__setattr__(self, "acceleration_mps2", _vec(self.acceleration_mps2))
        object.__setattr__(self, "quat_xyzw", _vec(self.quat_xyzw, 4))
        object.__setattr__(self, "body_rates_radps", _vec(self.body_rates_radps))

    @staticmethod
    def hover(position_m: object, yaw_rad: float = 0.0) -> FullStateSetpoint:
        """A setpoint that holds ``position_m`` at rest with heading ``yaw_rad``."""
        half = 0.5 * yaw_rad
        return FullStateSetpoint(
            position_m=np.asarray(position_m, dtype=float),
            velocity_mps=np.zeros(3),
            acceleration_mps2=np.zeros(3),
            quat_xyzw=np.array([0.0, 0.0, np.sin(half), np.cos(half)]),
            body_rates_radps=np.zeros(3),
        )


@dataclass(frozen=True)
class FlatState:
    """A point of a trajectory in flat outputs (position and yaw with derivatives).

    This is the start state of a min-snap segment and the sample the flatness map
    turns into a :class:`FullStateSetpoint`. All vectors are world frame.
    """

    position_m: FloatArray
    velocity_mps: FloatArray
    acceleration_mps2: FloatArray
    jerk_mps3: FloatArray
    yaw_rad: float = 0.0
    yaw_rate_radps: float = 0.0
    snap_mps4: FloatArray = field(default_factory=lambda: np.zeros(3))
    yaw_accel_radps2: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_m", _vec(self.position_m))
        object.__setattr__(self, "velocity_mps", _vec(self.velocity_mps))
        object.__setattr__(self, "acceleration_mps2", _vec(self.acceleration_mps2))
        object.__setattr__(self, "jerk_mps3", _vec(self.jerk_mps3))
        object.__setattr__(self, "snap_mps4", _vec(self.snap_mps4))

    @staticmethod
    def at_rest(position_m: object, yaw_rad: float = 0.0) -> FlatState:
        """A flat state at rest at ``position_m`` with heading ``yaw_rad``."""
        zero = np.zeros(3)
        return FlatState(np.asarray(position_m, dtype=float), zero, zero, zero, yaw_rad, 0.0)


@dataclass(frozen=True)
class Frame:
    """A stamped camera image.

    Attributes:
        stamp_s: capture time on the flight clock.
        rgb: uint8 array of shape (height, width, 3).
    """

    stamp_s: float
    rgb: np.ndarray


@dataclass(frozen=True)
class Observation:
    """What a policy sees at one decision step (heading frame, see module docstring).

    Attributes:
        stamp_s: time of the decision.
        image: the camera frame, or None when the policy needs no image.
        goal_heading_m: goal position relative to the vehicle, heading frame.
        velocity_heading_mps: vehicle velocity, heading frame.
        yaw_rate_radps: vehicle yaw rate.
        state: the full state estimate, world frame (for privileged policies).
        goal_world_m: the goal in the world frame (for privileged policies).
        plan_start: the setpoint state the next segment will be planned from.
    """

    stamp_s: float
    image: Frame | None
    goal_heading_m: FloatArray
    velocity_heading_mps: FloatArray
    yaw_rate_radps: float
    state: VehicleState
    goal_world_m: FloatArray
    plan_start: FlatState


@dataclass(frozen=True)
class Waypoint:
    """A waypoint proposed by a policy, relative to the vehicle in its heading frame.

    Attributes:
        position_m: (x forward, y left, z up) offset from the vehicle.
        yaw_rad: heading change relative to the current heading.
    """

    position_m: FloatArray
    yaw_rad: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_m", _vec(self.position_m))

    def as_array(self) -> FloatArray:
        """The waypoint as ``[x, y, z, yaw]``."""
        return np.append(self.position_m, self.yaw_rad)
