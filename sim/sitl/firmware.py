"""The onboard side of the simulated Crazyflie: supervisor, estimator, commanders, battery.

:class:`SimFirmware` sits between the radio (``sim.sitl.radio``, which decodes packets
into its methods) and the physics: every physics step asks it for the setpoint and the
state estimate the controller works on. The commander semantics (streaming priority,
the 500 ms and 2 s setpoint watchdogs, the high-level planner) are
:class:`sim.commander.Commander`'s; this adds what the firmware's supervisor does:

- arming (``require_arming``: the Crazyflie 2.1 Brushless and firmware built with
  ``CONFIG_MOTORS_REQUIRE_ARMING``; otherwise the vehicle arms itself);
- the emergency stop, and its watchdog (once pinged, a ping every 1 s or it stops);
- tumble detection (tilted beyond about 57 degrees for 0.5 s: crashed, motors off, until
  a crash-recovery request while upright);
- ``supervisor.info`` and the ``sys`` log bits.

All methods take the simulated time; the caller holds the lock shared with the physics.
"""

from __future__ import annotations

import math
import struct

import numpy as np

from flight.frames import (
    quat_to_matrix,
    quat_to_roll_pitch_yaw,
    quat_to_yaw,
    tilt_rad,
    wrap_angle,
)
from flight.types import FlatState, FullStateSetpoint, VehicleState
from planning.polynomial import N_COEFFS, Piece, PiecewisePolynomial
from sim.backends import TUMBLE_TILT_RAD
from sim.commander import CommanderMode
from sim.physics import Physics
from sim.sitl.battery import Battery
from sim.sitl.estimator import ExternalPoseEstimator
from sim.sitl.flow_deck import FlowDeck
from sim.sitl.toc import CONTROLLER_DEFAULTS, PARAM_DEFAULTS
from sim.stabilizer.pid_controller import PidController
from sim.stabilizer.setpoint import Setpoint
from sim.stabilizer.stabilizer import UnsimulatedControllerError

ESTOP_WATCHDOG_S = 1.0
"""Firmware ``DEFAULT_EMERGENCY_STOP_WATCHDOG_TIMEOUT``."""
IS_FLYING_HYSTERESIS_S = 2.0
TUMBLE_S = 0.5
ESTIMATOR_KALMAN = 2
TRAJECTORY_MEMORY_BYTES = 4096
POLY4D_FORMAT = "<33f"
POLY4D_BYTES = struct.calcsize(POLY4D_FORMAT)
MEMORY_ERROR = 5  # EIO
SUPERVISOR_BITS = (
    "can_be_armed",
    "is_armed",
    "auto_armed",
    "can_fly",
    "is_flying",
    "is_tumbled",
    "is_locked",
    "is_crashed",
    "hl_control_active",
    "hl_traj_finished",
    "hl_control_disabled",
)
"""``supervisor.info`` bits, bit 0 first (``supervisor.c``)."""
CONTROLLER_PARAMS = frozenset(CONTROLLER_DEFAULTS)
"""Parameters the stabilizer takes (``stabilizer.controller``, ``ctrlMel.*``, ``pid_rate.*``...)."""


class SimFirmware:
    """What the firmware does with the packets it receives, and what it logs."""

    def __init__(
        self,
        physics: Physics,
        rng: np.random.Generator,
        require_arming: bool = True,
        flow_deck: bool = False,
    ) -> None:
        """With ``flow_deck`` a Flow deck v2 is attached (``deck.bcFlow2`` is 1): its height
        and flow correct the estimate (:mod:`sim.sitl.flow_deck`), and the estimator's
        auto-select picks the Kalman filter, as the firmware does for that deck."""
        self.physics = physics
        physics.onboard = self
        self.commander = physics.commander
        self.flow_deck = FlowDeck(rng) if flow_deck else None
        self.params: dict[str, float | int] = self._boot_params()
        self.estimator = ExternalPoseEstimator(rng)
        self.battery = Battery()
        self.require_arming = require_arming
        self.armed = not require_arming
        self.crashed = False
        self.console: list[str] = []
        """Lines for the console port, taken by the radio."""
        self.trajectory_memory = bytearray(TRAJECTORY_MEMORY_BYTES)
        self.ext_pose: tuple[np.ndarray, np.ndarray | None] | None = None
        self.target: FullStateSetpoint | Setpoint | None = None
        self._trajectories: dict[int, tuple[int, int]] = {}
        self.navigation_started_s: float | None = None
        """When the navigation began: the first setpoint or plan after a take-off."""
        self._taken_off = False
        self._estop_deadline_s: float | None = None
        self._last_motors_s = -math.inf
        self._tilted_since_s: float | None = None
        self._truth = physics.state()
        self._estimate = self._truth
        self._acceleration_mps2 = np.zeros(3)
        self._last_step_s = physics.time_s
        self._reset_estimator()

    # The physics hook.

    def control_input(
        self, now_s: float, truth: VehicleState
    ) -> tuple[FullStateSetpoint | Setpoint | None, VehicleState]:
        """One stabilizer step: estimator, battery, supervisor, then the commander."""
        dt_s = now_s - self._last_step_s
        self._last_step_s = now_s
        if dt_s > 0.0:
            self._acceleration_mps2 = (truth.velocity_mps - self._truth.velocity_mps) / dt_s
        self._truth = truth
        if self.is_flying(now_s):  # dead reckoning drifts in flight (on the ground it rests)
            self.estimator.predict(dt_s)
        measured = None if self.flow_deck is None else self.flow_deck.measure(truth)
        if measured is not None and self._kalman():
            self.estimator.correct_position(truth, *measured)
        self.battery.step(dt_s, float(np.sum(self.physics.vehicle.motor_thrusts_n)))
        self.physics.battery_v = self.battery.voltage_v
        if self.params["kalman.resetEstimation"]:
            self._reset_estimator()
            self.params["kalman.resetEstimation"] = 0
        self._supervise(now_s, truth)
        self._estimate = self.estimator.estimate(truth)
        setpoint = self.commander.active_setpoint(now_s)
        if not self.can_fly:
            setpoint = None
        if setpoint is not None:
            self._last_motors_s = now_s
        self.target = setpoint
        return setpoint, self._estimate

    # Supervisor.

    @property
    def locked(self) -> bool:
        """Motors stopped until a reboot (watchdog timeout or emergency stop)."""
        return self.commander.locked

    @property
    def tumbled(self) -> bool:
        """Tilted beyond the tumble angle now."""
        return tilt_rad(self._truth.quat_xyzw) > TUMBLE_TILT_RAD

    @property
    def can_be_armed(self) -> bool:
        return not (self.locked or self.crashed or self.tumbled)

    @property
    def can_fly(self) -> bool:
        return self.armed and not (self.locked or self.crashed)

    def is_flying(self, now_s: float) -> bool:
        """Motors driven within the last 2 s (the firmware's hysteresis)."""
        return now_s - self._last_motors_s < IS_FLYING_HYSTERESIS_S

    def arm(self, do_arm: bool, now_s: float) -> tuple[bool, bool]:
        """An arming (or disarming) request; (success, armed)."""
        if do_arm and not self.can_be_armed:
            return False, self.armed
        if not do_arm:
            self.commander.stop(now_s)
        self.armed = do_arm or not self.require_arming
        return True, self.armed

    def recover(self, now_s: float) -> tuple[bool, bool]:
        """A crash-recovery request; (success, recovered)."""
        if not self.crashed or self.tumbled:
            return not self.crashed, not self.crashed
        self.crashed = False
        self.armed = not self.require_arming
        self.commander.stop(now_s)
        self.console.append("SUP: crash recovery")
        return True, True

    def emergency_stop(self, now_s: float) -> None:
        """Stop the motors and lock."""
        if not self.locked:
            self.console.append("SUP: emergency stop, locked")
        self.commander.emergency_stop(now_s)

    def emergency_stop_watchdog(self, now_s: float) -> None:
        """A ping of the emergency-stop watchdog."""
        self._estop_deadline_s = now_s + ESTOP_WATCHDOG_S

    def supervisor_info(self, now_s: float) -> int:
        """The ``supervisor.info`` bit field."""
        flags = (
            self.can_be_armed,
            self.armed,
            not self.require_arming,
            self.can_fly,
            self.is_flying(now_s),
            self.tumbled,
            self.locked,
            self.crashed,
            self.commander.mode is CommanderMode.HIGH_LEVEL,
            self.commander.plan_finished(now_s),
            False,
        )
        return sum(1 << bit for bit, flag in enumerate(flags) if flag)

    def set_param(self, name: str, value: float | int, now_s: float) -> None:
        """A parameter write from the link; a controller parameter changes the stabilizer.

        Selecting a controller the simulation does not have stops the motors (locked),
        rather than fly another one than the vehicle was told to.
        """
        if name in CONTROLLER_PARAMS:
            try:
                self.physics.stabilizer.set_parameter(name, value)
            except UnsimulatedControllerError as error:
                self.console.append(f"SITL: {error}; stopped")
                self.emergency_stop(now_s)
                return
        self.params[name] = value

    def reboot(self) -> None:
        """As a power cycle: unlocked, disarmed, parameters, stabilizer and estimator reset."""
        self.commander.reset_lock()
        self.params = self._boot_params()
        self.physics.stabilizer = self.physics.boot_stabilizer()  # firmware defaults
        self.armed = not self.require_arming
        self.crashed = False
        self._estop_deadline_s = None
        self._trajectories.clear()
        self.navigation_started_s, self._taken_off = None, False
        self._reset_estimator()

    def _boot_params(self) -> dict[str, float | int]:
        """The parameters at power-on: the defaults, with the attached decks' flags."""
        return {**PARAM_DEFAULTS, "deck.bcFlow2": int(self.flow_deck is not None)}

    def _kalman(self) -> bool:
        """Whether the Kalman filter estimates: chosen, or auto-selected for a flow deck."""
        chosen = self.params["stabilizer.estimator"]
        return chosen == ESTIMATOR_KALMAN or (chosen == 0 and self.flow_deck is not None)

    def _supervise(self, now_s: float, truth: VehicleState) -> None:
        if self._estop_deadline_s is not None and now_s > self._estop_deadline_s:
            self._estop_deadline_s = None
            self.console.append("SUP: emergency stop watchdog timeout")
            self.emergency_stop(now_s)
        if self.params["stabilizer.stop"]:
            self.emergency_stop(now_s)
        if tilt_rad(truth.quat_xyzw) <= TUMBLE_TILT_RAD or not self.params["supervisor.tmblChckEn"]:
            self._tilted_since_s = None
        elif self._tilted_since_s is None:
            self._tilted_since_s = now_s
        elif now_s - self._tilted_since_s > TUMBLE_S and self.is_flying(now_s) and not self.crashed:
            self.crashed = True
            self.commander.stop(now_s)
            self.console.append("SUP: tumbled, crashed")

    # Estimator.

    def external_pose(self, position_m: np.ndarray, quat_xyzw: np.ndarray | None) -> None:
        """A forwarded mocap position (``extpos``) or pose (``extpose``).

        Only the Kalman estimator (``stabilizer.estimator`` 2, or auto with a flow deck)
        fuses it, as onboard.
        """
        self.ext_pose = (position_m, quat_xyzw)
        if not self._kalman():
            return
        std_m = float(self.params["locSrv.extPosStdDev"])
        self.estimator.correct_position(self._truth, position_m, std_m)
        if quat_xyzw is not None:
            std_rad = 2.0 * float(self.params["locSrv.extQuatStdDev"])
            self.estimator.correct_yaw(self._truth, quat_to_yaw(quat_xyzw), std_rad)

    def _reset_estimator(self) -> None:
        initial = np.array([float(self.params[f"kalman.initial{axis}"]) for axis in "XYZ"])
        self.estimator.reset(self._truth, initial, float(self.params["kalman.initialYaw"]))

    # Streaming setpoints.

    def stream(self, setpoint: FullStateSetpoint | Setpoint, now_s: float) -> None:
        """A streamed setpoint: full state, or a position, velocity or hover packet in the
        firmware's form (:mod:`sim.stabilizer.setpoint`)."""
        if self.can_fly:
            self.commander.set_setpoint(setpoint, now_s)
            self._navigating(now_s)

    def stop(self, now_s: float) -> None:
        """The stop setpoint: motors off."""
        self.commander.stop(now_s)

    def notify_setpoint_stop(self, now_s: float) -> None:
        """Streaming ends; the high-level commander takes over."""
        self.commander.notify_setpoint_stop(now_s, self._estimate)

    # High-level commander.

    def go_to(self, target: np.ndarray, relative: bool, duration_s: float, now_s: float) -> None:
        """Fly to ``[x, y, z, yaw]`` (relative: from where the plan is now)."""
        self._go_to(target, relative, duration_s, now_s)
        self._navigating(now_s)

    def _go_to(self, target: np.ndarray, relative: bool, duration_s: float, now_s: float) -> None:
        if not self.can_fly:
            return
        start = self.commander.high_level_start(now_s, self._estimate)
        goal = np.array(target, dtype=float)
        if relative:
            goal += np.append(start.position_m, start.yaw_rad)
        self.commander.go_to(
            goal, self._duration_s(start.position_m, goal, duration_s), now_s, self._estimate
        )

    def takeoff(
        self, height_m: float, yaw_rad: float | None, duration_s: float, now_s: float
    ) -> None:
        """Climb to ``height_m`` (absolute) keeping x and y; ``yaw_rad`` None keeps the yaw."""
        start = self.commander.high_level_start(now_s, self._estimate)
        yaw = start.yaw_rad if yaw_rad is None else yaw_rad
        self._go_to(np.array([*start.position_m[:2], height_m, yaw]), False, duration_s, now_s)
        self._taken_off = self._taken_off or self.can_fly

    def land(self, height_m: float, yaw_rad: float | None, duration_s: float, now_s: float) -> None:
        """Descend to ``height_m`` and stop the motors there."""
        if not self.can_fly:
            return
        start = self.commander.high_level_start(now_s, self._estimate)
        goal = np.array([*start.position_m[:2], height_m, start.yaw_rad])
        duration_s = self._duration_s(start.position_m, goal, duration_s, "hlCommander.vland")
        self.commander.land(height_m, duration_s, now_s, self._estimate)

    def high_level_stop(self, now_s: float) -> None:
        """The high-level stop: motors off."""
        if self.commander.mode is CommanderMode.HIGH_LEVEL:
            self.commander.stop(now_s)

    def define_trajectory(self, trajectory_id: int, kind: int, offset: int, pieces: int) -> None:
        """Name ``pieces`` Poly4D pieces at byte ``offset`` of the trajectory memory."""
        if kind != 0:
            self.console.append("HL: only poly4d trajectories are simulated")
            return
        if offset + pieces * POLY4D_BYTES > TRAJECTORY_MEMORY_BYTES or pieces < 1:
            self.console.append(f"HL: trajectory {trajectory_id} does not fit the memory")
            return
        self._trajectories[trajectory_id] = (offset, pieces)

    def start_trajectory(
        self,
        trajectory_id: int,
        time_scale: float,
        relative: bool,
        relative_yaw: bool,
        reverse: bool,
        now_s: float,
    ) -> None:
        """Fly a defined trajectory, stretched in time by ``time_scale``."""
        if not self.can_fly or trajectory_id not in self._trajectories or time_scale <= 0.0:
            return
        offset, count = self._trajectories[trajectory_id]
        rows = [
            struct.unpack_from(POLY4D_FORMAT, self.trajectory_memory, offset + i * POLY4D_BYTES)
            for i in range(count)
        ]
        try:
            pieces = [Piece(row[32] * time_scale, _scaled(row, time_scale)) for row in rows]
        except ValueError as error:
            self.console.append(f"HL: trajectory {trajectory_id}: {error}"[:30])
            return
        if reverse:
            pieces = [Piece(piece.duration_s, _reversed(piece)) for piece in reversed(pieces)]
        plan = PiecewisePolynomial(tuple(pieces))
        if relative:
            start = self.commander.high_level_start(now_s, self._estimate)
            plan = relative_plan(plan, start, relative_yaw and not reverse)
        self.commander.fly_plan(plan, now_s)
        self._navigating(now_s)

    def _navigating(self, now_s: float) -> None:
        """A setpoint or plan arrived: the navigation starts, if this is the first since
        a take-off."""
        if self._taken_off and self.navigation_started_s is None:
            self.navigation_started_s = now_s

    def write_memory(self, address: int, data: bytes) -> int:
        """Write the trajectory memory; the status (0: done)."""
        if address + len(data) > TRAJECTORY_MEMORY_BYTES:
            return MEMORY_ERROR
        self.trajectory_memory[address : address + len(data)] = data
        return 0

    def read_memory(self, address: int, length: int) -> tuple[int, bytes]:
        """Read the trajectory memory; (status, data)."""
        if address + length > TRAJECTORY_MEMORY_BYTES:
            return MEMORY_ERROR, b""
        return 0, bytes(self.trajectory_memory[address : address + length])

    def _duration_s(
        self,
        start_m: np.ndarray,
        goal: np.ndarray,
        duration_s: float,
        speed: str = "hlCommander.vtoff",
    ) -> float:
        if duration_s > 0.0:
            return duration_s
        distance_m = float(np.linalg.norm(goal[:3] - start_m))
        return max(distance_m / max(float(self.params[speed]), 1e-3), 0.1)

    # Logging.

    def log_values(self, now_s: float) -> dict[str, float]:
        """Every log variable's value now, by ``group.name``."""
        estimate = self._estimate
        roll, pitch, yaw = np.degrees(quat_to_roll_pitch_yaw(estimate.quat_xyzw))
        pwm = self.physics.motor_pwm
        values: dict[str, float] = {}
        for axis, position, velocity, accel in zip(
            "xyz", estimate.position_m, estimate.velocity_mps, self._acceleration_mps2, strict=True
        ):
            values[f"stateEstimate.{axis}"] = position
            values[f"stateEstimate.v{axis}"] = velocity
            values[f"stateEstimate.a{axis}"] = accel / 9.81
            values[f"stateEstimateZ.{axis}"] = round(position * 1000.0)
        for axis, rate in zip(("Roll", "Pitch", "Yaw"), estimate.body_rates_radps, strict=True):
            values[f"stateEstimateZ.rate{axis}"] = round(rate * 1000.0)  # mrad/s
        quat = estimate.quat_xyzw
        values.update(
            {
                "stateEstimate.roll": roll,
                "stateEstimate.pitch": -pitch,  # the firmware's legacy sign
                "stateEstimate.yaw": yaw,
                **{f"stateEstimate.q{axis}": q for axis, q in zip("xyzw", quat, strict=True)},
                **{
                    f"kalman.varP{axis.upper()}": var
                    for axis, var in zip("xyz", self.estimator.variance_m2, strict=True)
                },
                "pm.vbat": self.battery.voltage_v,
                "pm.vbatMV": round(self.battery.voltage_v * 1000.0),
                "pm.batteryLevel": self.battery.level_percent,
                "pm.state": self._power_state(),
                "supervisor.info": self.supervisor_info(now_s),
                "sys.canfly": int(self.can_fly),
                "sys.isFlying": int(self.is_flying(now_s)),
                "sys.isTumbled": int(self.tumbled),
                "stabilizer.roll": roll,
                "stabilizer.pitch": -pitch,
                "stabilizer.yaw": yaw,
                "stabilizer.thrust": self.physics.stabilizer.control.thrust,
                **{f"motor.m{i + 1}": value for i, value in enumerate(pwm)},
                "radio.rssi": 40,
                "radio.isConnected": 1,
            }
        )
        values.update(_pid_log_values(self.physics.stabilizer.pid))
        # The IMU as the sensors task logs it: body rates (deg/s), specific force (g).
        rotation = quat_to_matrix(quat)
        specific_g = rotation.T @ (self._acceleration_mps2 / 9.81 + np.array([0.0, 0.0, 1.0]))
        for axis, rate, force in zip(
            "xyz", np.degrees(estimate.body_rates_radps), specific_g, strict=True
        ):
            values[f"gyro.{axis}"] = float(rate)
            values[f"acc.{axis}"] = float(force)
        target = self.target
        if target is not None:
            for axis, position, velocity in zip(
                "xyz", target.position_m, target.velocity_mps, strict=True
            ):
                values[f"ctrltarget.{axis}"] = position
                values[f"ctrltarget.v{axis}"] = velocity
            values["ctrltarget.yaw"] = math.degrees(quat_to_yaw(np.asarray(target.quat_xyzw)))
        if self.ext_pose is not None:
            position, ext_quat = self.ext_pose
            for axis, value in zip("xyz", position, strict=True):
                values[f"locSrv.{axis}"] = value
            if ext_quat is not None:
                for axis, value in zip("xyzw", ext_quat, strict=True):
                    values[f"locSrv.q{axis}"] = value
        return values

    def _power_state(self) -> int:
        volts = self.battery.voltage_v
        if volts < float(self.params["pm.criticalLowVoltage"]):
            return 4  # shutdown
        if volts < float(self.params["pm.lowVoltage"]):
            return 3  # low power
        return 0  # on battery


def _scaled(row: tuple[float, ...], time_scale: float) -> np.ndarray:
    """Poly4D coefficients (x, y, z, yaw rows) of p(t / time_scale)."""
    coeffs = np.array(row[:32], dtype=float).reshape(4, N_COEFFS)
    return coeffs / time_scale ** np.arange(N_COEFFS)


def _reversed(piece: Piece) -> np.ndarray:
    """Coefficients of p(T - t) for a piece p of duration T."""
    rows = []
    for row in piece.coeffs:
        composed = np.polynomial.Polynomial(row)(np.polynomial.Polynomial([piece.duration_s, -1.0]))
        rows.append(np.pad(composed.coef, (0, N_COEFFS - len(composed.coef))))
    return np.array(rows)


def relative_plan(
    plan: PiecewisePolynomial, start: FlatState, relative_yaw: bool
) -> PiecewisePolynomial:
    """A trajectory started with ``relative`` as the firmware's planner moves it
    (``plan_start_trajectory``, ``traj_eval_transform``): shifted by the start minus the
    trajectory's own first point ``p0``, and with ``relative_yaw`` first turned about the
    trajectory's origin (not about ``p0``) by the shortest angle from its first yaw to the
    start's, its yaw raised by that angle: ``p(t) -> R p(t) + start - p0``. The firmware
    turns position, velocity and acceleration but not jerk; turning the polynomial turns
    every derivative. A reversed trajectory is never turned (the caller passes False)."""
    first = plan.evaluate(0.0)
    turn_rad = float(wrap_angle(start.yaw_rad - wrap_angle(first[3]))) if relative_yaw else 0.0
    cos, sin = math.cos(turn_rad), math.sin(turn_rad)
    shift = np.append(start.position_m - first[:3], turn_rad)
    pieces = []
    for piece in plan.pieces:
        x, y = piece.coeffs[0], piece.coeffs[1]
        coeffs = np.array(piece.coeffs)
        coeffs[0] = cos * x - sin * y
        coeffs[1] = sin * x + cos * y
        coeffs[:, 0] += shift
        pieces.append(Piece(piece.duration_s, coeffs))
    return PiecewisePolynomial(tuple(pieces))


def _pid_log_values(pid: PidController) -> dict[str, float]:
    """The PID controller's ``controller`` and ``posCtl`` log variables: its desired
    attitude and rates (deg, deg/s) and its body-yaw-aligned position and velocity targets,
    as the firmware logs them (they hold still while another controller flies)."""
    angles = ("roll", "pitch", "yaw")
    values = {f"controller.{axis}": pid.attitude[axis].desired for axis in angles}
    values |= {f"controller.{axis}Rate": pid.rate[axis].desired for axis in angles}
    values |= {f"posCtl.target{axis.upper()}": pid.position[axis].desired for axis in "xyz"}
    values |= {f"posCtl.targetV{axis.upper()}": pid.velocity[f"v{axis}"].desired for axis in "xyz"}
    return values
