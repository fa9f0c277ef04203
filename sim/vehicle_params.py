"""Physical parameters and controller gains of a simulated vehicle (``configs/vehicles/*.yaml``).

Motor layout, as in the Crazyflie firmware (``power_distribution_quadrotor.c``) and
gym-pybullet-drones' CF2X: body x forward, y left, z up; seen from above

    M4 (front left, CW)    M1 (front right, CCW)
                       x
                   y <-+
    M3 (back left, CCW)    M2 (back right, CW)

Motor i sits at ``(x_i, y_i) = d * (+1, -1), (-1, -1), (-1, +1), (+1, +1)`` for M1..M4 with
``d = arm_length / sqrt(2)``. A counter-clockwise propeller pushes the body clockwise, so
the yaw reaction torque of motor i is ``s_i * torque_per_thrust * f_i`` with
``s = (-1, +1, -1, +1)``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

from flight.config import load_config

GRAVITY_MPS2 = 9.81
"""Magnitude of gravity used by the simulation and its controller (m/s^2)."""

VEHICLES_DIR = Path(__file__).resolve().parent.parent / "configs" / "vehicles"

Vector3 = tuple[float, float, float]

ROLL_SIGNS = (-1.0, -1.0, 1.0, 1.0)
"""Sign of each motor's contribution to the roll torque (its body y coordinate)."""
PITCH_SIGNS = (-1.0, 1.0, 1.0, -1.0)
"""Sign of each motor's contribution to the pitch torque (minus its body x coordinate)."""
YAW_SIGNS = (-1.0, 1.0, -1.0, 1.0)
"""Sign of each motor's yaw reaction torque (-1 counter-clockwise, +1 clockwise propeller)."""


def _require_positive(owner: str, **values: float | Vector3) -> None:
    for name, value in values.items():
        items = value if isinstance(value, tuple) else (value,)
        if any(item <= 0.0 for item in items):
            raise ValueError(f"{owner}.{name} must be positive, got {value}")


@dataclass(frozen=True)
class ControllerGains:
    """Gains of :class:`sim.controller.GeometricController`, per axis (x, y, z) in SI units.

    The position gains act on the mass-normalised thrust (an acceleration), the attitude
    gains on the angular acceleration (the controller multiplies them by the inertia).

    Attributes:
        position_kp_per_s2: position error -> acceleration (1/s^2).
        position_kd_per_s: velocity error -> acceleration (1/s).
        position_ki_per_s3: integrated position error -> acceleration (1/s^3).
        position_integral_limit_m_s: bound of the integrated position error (m s).
        position_integral_band_m: the position error integrates only while its magnitude
            is below this (m), so large errors (steps) do not wind the integral up.
        attitude_kr_per_s2: rotation error -> angular acceleration (1/s^2).
        attitude_kw_per_s: body-rate error -> angular acceleration (1/s).
        compensated_motor_time_constant_s: the motor time constant the controller's
            motor-lag compensation makes the motors appear to have (s); equal to the
            vehicle's ``motor_time_constant_s`` it compensates nothing.
    """

    position_kp_per_s2: Vector3
    position_kd_per_s: Vector3
    position_ki_per_s3: Vector3
    position_integral_limit_m_s: Vector3
    position_integral_band_m: float
    attitude_kr_per_s2: Vector3
    attitude_kw_per_s: Vector3
    compensated_motor_time_constant_s: float

    def __post_init__(self) -> None:
        _require_positive(
            "gains",
            position_kp_per_s2=self.position_kp_per_s2,
            position_kd_per_s=self.position_kd_per_s,
            position_integral_limit_m_s=self.position_integral_limit_m_s,
            position_integral_band_m=self.position_integral_band_m,
            attitude_kr_per_s2=self.attitude_kr_per_s2,
            attitude_kw_per_s=self.attitude_kw_per_s,
            compensated_motor_time_constant_s=self.compensated_motor_time_constant_s,
        )
        if any(ki < 0.0 for ki in self.position_ki_per_s3):
            raise ValueError(
                f"gains.position_ki_per_s3 must be >= 0, got {self.position_ki_per_s3}"
            )


@dataclass(frozen=True)
class VehicleParams:
    """A quadrotor in the Crazyflie X configuration (see :mod:`sim.controller` for the layout).

    Attributes:
        mass_kg: take-off mass.
        arm_length_m: distance from the centre of mass to each motor axis; each motor
            sits at (+-arm/sqrt(2), +-arm/sqrt(2)) in the body frame.
        inertia_kgm2: principal moments of inertia about body x, y, z (kg m^2).
        max_thrust_per_motor_n: the most thrust one motor gives (N).
        motor_time_constant_s: first-order time constant of a motor's thrust (s).
        torque_per_thrust_m: yaw reaction torque per newton of thrust (N m / N = m),
            the ratio km/kf of the torque and thrust coefficients.
        drag_coeffs_n_per_mps: linear drag in the body frame, ``F_body = d * v_body``
            per axis (N/(m/s)); negative, so drag opposes the velocity.
        body_radius_m: radius of the cylindrical collision shape (propellers included).
        body_height_m: height of the collision cylinder, centred on the centre of mass.
        gains: controller gains.
    """

    mass_kg: float
    arm_length_m: float
    inertia_kgm2: Vector3
    max_thrust_per_motor_n: float
    motor_time_constant_s: float
    torque_per_thrust_m: float
    drag_coeffs_n_per_mps: Vector3
    body_radius_m: float
    body_height_m: float
    gains: ControllerGains

    def __post_init__(self) -> None:
        _require_positive(
            "vehicle",
            mass_kg=self.mass_kg,
            arm_length_m=self.arm_length_m,
            inertia_kgm2=self.inertia_kgm2,
            max_thrust_per_motor_n=self.max_thrust_per_motor_n,
            motor_time_constant_s=self.motor_time_constant_s,
            torque_per_thrust_m=self.torque_per_thrust_m,
            body_radius_m=self.body_radius_m,
            body_height_m=self.body_height_m,
        )
        if any(d > 0.0 for d in self.drag_coeffs_n_per_mps):
            raise ValueError(
                f"vehicle.drag_coeffs_n_per_mps must be <= 0 (drag opposes velocity), "
                f"got {self.drag_coeffs_n_per_mps}"
            )
        if 4.0 * self.max_thrust_per_motor_n <= self.mass_kg * GRAVITY_MPS2:
            raise ValueError(
                f"vehicle cannot hover: 4 * max_thrust_per_motor_n = "
                f"{4.0 * self.max_thrust_per_motor_n:.4f} N <= weight "
                f"{self.mass_kg * GRAVITY_MPS2:.4f} N"
            )

    @property
    def hover_thrust_per_motor_n(self) -> float:
        """Thrust of each motor that balances the weight (N)."""
        return 0.25 * self.mass_kg * GRAVITY_MPS2


def load_vehicle(name_or_path: str) -> VehicleParams:
    """Load a vehicle file.

    Args:
        name_or_path: a bare name such as ``"cf21"`` for ``configs/vehicles/cf21.yaml``
            in this repository, or the path of a YAML file.

    Raises:
        flight.config.ConfigError: the file is missing or invalid.
    """
    path = Path(name_or_path)
    if path.suffix == "" and len(path.parts) == 1:
        path = VEHICLES_DIR / f"{name_or_path}.yaml"
    try:
        stat = path.stat()
    except OSError:
        return load_config(path, VehicleParams)  # names the missing file
    return _load_vehicle_file(path, stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=8)
def _load_vehicle_file(path: Path, mtime_ns: int, size_bytes: int) -> VehicleParams:
    """A vehicle file parsed once per version of it (each flight's set-up asks for it)."""
    return load_config(path, VehicleParams)
