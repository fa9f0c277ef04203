"""The firmware commander's setpoint semantics: streaming, watchdog level-hold, lock, stop."""

from __future__ import annotations

import math
from enum import Enum

import numpy as np

from flight.frames import quat_to_yaw
from flight.types import FlatState, FullStateSetpoint, VehicleState
from planning.flatness import setpoint_from_flat
from planning.minsnap import EndCondition, plan_segment
from planning.polynomial import PiecewisePolynomial
from sim.stabilizer.setpoint import Mode, Setpoint, from_full_state, level_out

COMMANDER_WDT_TIMEOUT_STABILIZE_S = 0.5
"""Firmware ``COMMANDER_WDT_TIMEOUT_STABILIZE``: setpoint age at which it levels and holds z."""
COMMANDER_WDT_TIMEOUT_SHUTDOWN_S = 2.0
"""Firmware ``COMMANDER_WDT_TIMEOUT_SHUTDOWN``: setpoint age at which the motors stop, locked."""


FLOOR_TOLERANCE_M = 1e-3
"""A plan that ends this close to z = 0 ends on the floor."""


class CommanderMode(Enum):
    """What the commander hands the controller."""

    IDLE = "idle"
    """No setpoint since start, reboot or stop: motors off."""
    STREAMING = "streaming"
    """The latest streamed setpoint is younger than the stabilize timeout."""
    LEVEL_HOLD = "level_hold"
    """Watchdog: level attitude, the last setpoint's altitude, horizontal velocity to zero."""
    LOCKED = "locked"
    """Watchdog or emergency stop: motors off, every setpoint ignored until a reboot."""
    HIGH_LEVEL = "high_level"
    """Following a plan of the high-level commander (take-off, go_to, land)."""


class Commander:
    """Which setpoint the controller tracks, with the firmware's watchdog.

    Streaming a full-state setpoint puts the commander in STREAMING. When the latest one
    is older than 0.5 s it switches to LEVEL_HOLD, older than 2 s to LOCKED (motors
    stop; as the firmware's supervisor, only a reboot, :meth:`reset_lock`, unlocks it).
    The watchdog runs only while a setpoint is being followed: after :meth:`stop`, or
    before the first setpoint, the commander idles with the motors off and never locks.
    Time is whatever clock the caller passes; the watchdog is evaluated on every call.

    The high-level commander (:meth:`takeoff`, :meth:`go_to`, :meth:`land`) plans a
    7th-order segment ending at rest, as the firmware's go_to does, from the plan it is
    flying or else from the vehicle at rest; it has no watchdog (it runs onboard). As in
    the firmware, a streamed setpoint preempts it, and after streaming it ignores
    commands until :meth:`notify_setpoint_stop`, which holds the last setpoint.

    In LEVEL_HOLD the controller gets the firmware supervisor's level-out setpoint
    (:func:`sim.stabilizer.setpoint.level_out`): no horizontal control (the vehicle
    drifts with its velocity), roll and pitch level, yaw rate zero, the last z.

    Differs from the firmware: locking does not depend on the vehicle flying. When a
    landing ends the motors stop (on the real vehicle the ground station sends the stop).
    """

    def __init__(self) -> None:
        self._mode = CommanderMode.IDLE
        self._setpoint: FullStateSetpoint | Setpoint | None = None
        self._setpoint_stamp_s = 0.0
        self._level_setpoint: Setpoint | None = None
        self._plan: PiecewisePolynomial | None = None
        self._plan_start_s = 0.0
        self._stop_at_plan_end = False

    @property
    def mode(self) -> CommanderMode:
        """The mode as of the last call that passed a time."""
        return self._mode

    @property
    def locked(self) -> bool:
        """Whether the commander ignores setpoints until :meth:`reset_lock`."""
        return self._mode is CommanderMode.LOCKED

    def set_setpoint(self, setpoint: FullStateSetpoint | Setpoint, now_s: float) -> bool:
        """Stream a setpoint (as ``send_full_state_setpoint`` and the other streamed kinds).

        Args:
            setpoint: the setpoint to track from now on: a full-state setpoint, or one in
                the firmware's form (a position, velocity or hover packet's decoding).
            now_s: the time it arrives (s).

        Returns:
            Whether it was accepted (False while locked).
        """
        self._run_watchdog(now_s)
        if self.locked:
            return False
        self._mode = CommanderMode.STREAMING
        self._setpoint = setpoint
        self._setpoint_stamp_s = now_s
        return True

    def stop(self, now_s: float) -> None:
        """Stop the motors (as ``send_stop_setpoint``); a later setpoint starts them again.

        Args:
            now_s: the time of the request (s).
        """
        self._run_watchdog(now_s)
        if not self.locked:
            self._mode = CommanderMode.IDLE
            self._setpoint = None

    def emergency_stop(self, now_s: float) -> None:
        """Stop the motors and lock (as the supervisor's ``send_emergency_stop``).

        Args:
            now_s: the time of the request (s).
        """
        self._run_watchdog(now_s)
        self._lock()

    def notify_setpoint_stop(self, now_s: float, state: VehicleState) -> None:
        """End streaming (as ``send_notify_setpoint_stop``): the high-level commander takes
        over, holding the last setpoint's position (where ``state`` is, after velocity
        setpoints, which have none).

        Args:
            now_s: the time of the request (s).
            state: the vehicle's state estimate.
        """
        self._run_watchdog(now_s)
        if self._mode in (CommanderMode.STREAMING, CommanderMode.LEVEL_HOLD) and self._setpoint:
            hold = _held(self._setpoint, state)
            self._mode = CommanderMode.IDLE
            self._follow(hold, np.append(hold.position_m, hold.yaw_rad), 1.0, now_s, False)

    def takeoff(
        self, height_m: float, duration_s: float, now_s: float, state: VehicleState
    ) -> bool:
        """Climb to the absolute height ``height_m`` over ``duration_s``, keeping x, y and yaw.

        Returns:
            Whether the command was accepted (not while locked or streaming).
        """
        start = self.high_level_start(now_s, state)
        target = np.append(start.position_m[:2], [height_m, start.yaw_rad])
        return self._follow(start, target, duration_s, now_s, stop_at_end=False)

    def go_to(
        self, target: np.ndarray, duration_s: float, now_s: float, state: VehicleState
    ) -> bool:
        """Fly to ``[x, y, z, yaw]`` (world frame, m and rad), arriving at rest.

        Returns:
            Whether the command was accepted (not while locked or streaming).
        """
        start = self.high_level_start(now_s, state)
        return self._follow(start, np.asarray(target, dtype=float), duration_s, now_s, False)

    def land(self, height_m: float, duration_s: float, now_s: float, state: VehicleState) -> bool:
        """Descend to the absolute height ``height_m`` and stop the motors there.

        Returns:
            Whether the command was accepted (not while locked or streaming).
        """
        start = self.high_level_start(now_s, state)
        target = np.append(start.position_m[:2], [height_m, start.yaw_rad])
        return self._follow(start, target, duration_s, now_s, stop_at_end=True)

    def reset_lock(self) -> None:
        """Unlock, as a reboot does: the commander idles until the next setpoint."""
        self._mode = CommanderMode.IDLE
        self._setpoint = None

    def active_setpoint(self, now_s: float) -> FullStateSetpoint | Setpoint | None:
        """The setpoint the controller should track now (the level hold's in the firmware's
        form), or None for motors off."""
        self._run_watchdog(now_s)
        if self._mode is CommanderMode.STREAMING:
            return self._setpoint
        if self._mode is CommanderMode.LEVEL_HOLD and self._setpoint is not None:
            return self._level_hold(self._setpoint)
        if self._mode is CommanderMode.HIGH_LEVEL and self._plan is not None:
            elapsed_s = now_s - self._plan_start_s
            if self._stop_at_plan_end and elapsed_s >= self._plan.duration_s:
                self.stop(now_s)
                return None
            return setpoint_from_flat(self._plan.sample(elapsed_s))
        return None

    def plan_finished(self, now_s: float) -> bool:
        """Whether the high-level commander has reached the end of its plan."""
        if self._mode is not CommanderMode.HIGH_LEVEL or self._plan is None:
            return False
        return now_s - self._plan_start_s >= self._plan.duration_s

    def descending_to_floor(self, now_s: float) -> bool:
        """Whether the high-level commander flies the last piece of a plan that ends on the
        floor (z = 0), or holds its end: a landing tail (``flight.loop.with_landing_tail``)."""
        plan = self._plan
        if self._mode is not CommanderMode.HIGH_LEVEL or plan is None:
            return False
        descent_s = plan.duration_s - plan.pieces[-1].duration_s
        on_floor = plan.evaluate(plan.duration_s)[2] <= FLOOR_TOLERANCE_M
        return on_floor and now_s - self._plan_start_s >= descent_s

    def high_level_start(self, now_s: float, state: VehicleState) -> FlatState:
        """Where a new high-level plan starts: on the plan being flown, or at rest at ``state``."""
        if self._mode is CommanderMode.HIGH_LEVEL and self._plan is not None:
            return self._plan.sample(now_s - self._plan_start_s)
        return FlatState.at_rest(state.position_m, quat_to_yaw(state.quat_xyzw))

    def _follow(
        self,
        start: FlatState,
        target: np.ndarray,
        duration_s: float,
        now_s: float,
        stop_at_end: bool,
    ) -> bool:
        return self.fly_plan(
            plan_segment(start, target, duration_s, EndCondition.REST), now_s, stop_at_end
        )

    def fly_plan(self, plan: PiecewisePolynomial, now_s: float, stop_at_end: bool = False) -> bool:
        """Follow ``plan`` from now (as the high-level commander's ``start_trajectory``).

        Returns:
            Whether it was accepted (not while locked or streaming).
        """
        self._run_watchdog(now_s)
        if self._mode in (CommanderMode.LOCKED, CommanderMode.STREAMING, CommanderMode.LEVEL_HOLD):
            return False
        self._plan = plan
        self._plan_start_s = now_s
        self._stop_at_plan_end = stop_at_end
        self._mode = CommanderMode.HIGH_LEVEL
        self._setpoint = None
        return True

    def _run_watchdog(self, now_s: float) -> None:
        if self._mode not in (CommanderMode.STREAMING, CommanderMode.LEVEL_HOLD):
            return
        age_s = now_s - self._setpoint_stamp_s
        if age_s > COMMANDER_WDT_TIMEOUT_SHUTDOWN_S:
            self._lock()
        elif age_s > COMMANDER_WDT_TIMEOUT_STABILIZE_S and self._setpoint is not None:
            if self._mode is CommanderMode.STREAMING:
                self._level_setpoint = None
            self._mode = CommanderMode.LEVEL_HOLD

    def _lock(self) -> None:
        self._mode = CommanderMode.LOCKED
        self._setpoint = None

    def _level_hold(self, last: FullStateSetpoint | Setpoint) -> Setpoint:
        if self._level_setpoint is None:
            firmware = last if isinstance(last, Setpoint) else from_full_state(last)
            self._level_setpoint = level_out(firmware)
        return self._level_setpoint


def _held(last: FullStateSetpoint | Setpoint, state: VehicleState) -> FlatState:
    """Where the high-level commander holds after streaming ends."""
    if isinstance(last, FullStateSetpoint):
        return FlatState.at_rest(last.position_m, quat_to_yaw(last.quat_xyzw))
    position = np.array(state.position_m, dtype=float)
    yaw_rad = quat_to_yaw(state.quat_xyzw)
    if last.mode_x == Mode.ABS:
        position[:2] = last.position_m[:2]
    if last.mode_z == Mode.ABS:
        position[2] = last.position_m[2]
    if last.mode_yaw == Mode.ABS:
        yaw_rad = math.radians(last.attitude_deg[2])
    return FlatState.at_rest(position, yaw_rad)
