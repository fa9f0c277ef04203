"""The in-flight monitor: a failsafe action for each loss, as the profile's ``failsafe:`` sets it.

Each case has an ``action``, taken once its condition has lasted ``after_s``:
``warn`` (an event only), ``hold`` (brake and hover where it is; with ``land_after_s``, land
if the condition lasts that much longer; the flight resumes if it clears) or ``land``
(land where it is; the flight ends ``landed``). The cases:

- ``geofence``: the position in ``lookahead_s`` at the present velocity lies outside the fence.
- ``mocap_lost``: no new pose for ``after_s``, or a pose that jumped ``jump_m`` farther
  than the velocity explains (latched: mocap is not trusted again in this flight). On
  hardware the landing then runs on the onboard estimate.
- ``camera_stalled``: no fresh frame for ``after_s`` (a frozen camera repeats its frame).
- ``perception``: the policy failed, gave a non-finite waypoint or took longer than ``after_s``.
- ``battery_low``: the battery below ``below_v`` for ``after_s``.
- ``link_lost``: nothing heard from the vehicle for ``after_s``. Nothing sent arrives, so
  the firmware's watchdogs (and the emergency-stop watchdog, if armed) are in charge; the
  action is taken when the link is back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np

from flight.events import EventLog
from flight.geofence import Geofence
from flight.types import Pose, VehicleState

Action = Literal["warn", "hold", "land"]
SEVERITY: dict[str, int] = {"warn": 0, "hold": 1, "land": 2}


@dataclass(frozen=True)
class Failsafe:
    """One case: its ``action`` once the condition has lasted ``after_s``; a ``hold`` lands
    after ``land_after_s`` more (None: it holds until the flight ends)."""

    action: Action
    after_s: float = 0.0
    land_after_s: float | None = None

    def __post_init__(self) -> None:
        if self.after_s < 0.0 or (self.land_after_s is not None and self.land_after_s < 0.0):
            raise ValueError(f"after_s and land_after_s must not be negative, got {self}")
        if self.land_after_s is not None and self.action != "hold":
            raise ValueError(f"land_after_s goes with action 'hold', not {self.action!r}")


@dataclass(frozen=True)
class GeofenceFailsafe(Failsafe):
    """``lookahead_s``: how far ahead the position is predicted at the present velocity."""

    lookahead_s: float = 0.5


@dataclass(frozen=True)
class MocapFailsafe(Failsafe):
    """``jump_m``: a pose this much farther from the last than the velocity explains."""

    jump_m: float = 0.25


@dataclass(frozen=True)
class BatteryFailsafe(Failsafe):
    """``below_v``: the battery voltage that counts as low."""

    below_v: float = 3.2


@dataclass(frozen=True)
class FailsafeConfig:
    """The action for each case (the profile's ``failsafe:``)."""

    geofence: GeofenceFailsafe = field(default_factory=lambda: GeofenceFailsafe("land"))
    mocap_lost: MocapFailsafe = field(default_factory=lambda: MocapFailsafe("land", 0.3))
    camera_stalled: Failsafe = field(default_factory=lambda: Failsafe("hold", 0.5, 2.0))
    perception: Failsafe = field(default_factory=lambda: Failsafe("hold", 1.0, 3.0))
    battery_low: BatteryFailsafe = field(default_factory=lambda: BatteryFailsafe("land", 1.0))
    link_lost: Failsafe = field(default_factory=lambda: Failsafe("land", 0.3))


class HealthProbes(Protocol):
    """What the monitor reads besides the state estimate; every call must be cheap."""

    def mocap_pose(self) -> Pose | None:
        """The newest mocap pose of the vehicle (None before the first)."""
        ...

    def camera_age_s(self, now_s: float) -> float:
        """Seconds since the camera last gave a fresh (changed) frame."""
        ...

    def battery_v(self) -> float:
        """The battery voltage."""
        ...

    def link_age_s(self, now_s: float) -> float:
        """Seconds since the vehicle was last heard."""
        ...

    def distrust_mocap(self) -> None:
        """Stop feeding mocap to the vehicle's estimator (after a mocap failsafe)."""
        ...


@dataclass(frozen=True)
class Verdict:
    """What the loop must do now: ``land``, ``hold`` or go on (None), and why."""

    action: Literal["hold", "land"] | None = None
    reason: str = ""
    hold_policy: bool = False
    """Whether the policy must not be asked (its inputs are bad) while holding."""


@dataclass
class _Case:
    name: str
    failsafe: Failsafe
    since_s: float | None = None
    acted_s: float | None = None
    detail: str = ""

    @property
    def kind(self) -> str:
        """Its event kind (``camera_stalled`` -> ``camera-stalled``)."""
        return self.name.replace("_", "-")


class FlightMonitor:
    """Watches one flight and says when to hold or land; every condition, action and
    recovery is an event."""

    def __init__(
        self,
        config: FailsafeConfig,
        events: EventLog,
        probes: HealthProbes | None = None,
        fence: Geofence | None = None,
    ) -> None:
        """Without ``probes`` only the geofence and perception cases are watched."""
        self._config = config
        self._probes = probes
        self._events = events
        self._fence = fence
        self._cases = {
            name: _Case(name, getattr(config, name))
            for name in (
                "geofence",
                "mocap_lost",
                "camera_stalled",
                "perception",
                "battery_low",
                "link_lost",
            )
        }
        self._last_pose: Pose | None = None
        self._mocap_jumped = False
        self._link_pending = False

    def perception(self, now_s: float, failing: bool, detail: str = "") -> None:
        """The loop's report on its latest decision."""
        self._update(self._cases["perception"], now_s, failing, detail)

    def check(self, now_s: float, state: VehicleState) -> Verdict:
        """Evaluate every case at ``now_s`` and return the strongest action due."""
        probes, config = self._probes, self._config
        if self._fence is not None:
            ahead = state.position_m + state.velocity_mps * config.geofence.lookahead_s
            breach = not self._fence.contains_path(np.stack([state.position_m, ahead]))
            detail = (
                f"predicted at {np.round(ahead, 2).tolist()}, outside {self._fence.describe()}"
                if breach
                else ""
            )
            self._update(self._cases["geofence"], now_s, breach, detail)
        if probes is None:
            return self._verdict(now_s, None)
        lost, detail, since_s = self._mocap_status(now_s, state, probes)
        self._update(self._cases["mocap_lost"], now_s, lost, detail, since_s)
        camera_age_s = probes.camera_age_s(now_s)
        self._update(
            self._cases["camera_stalled"],
            now_s,
            camera_age_s > config.camera_stalled.after_s,
            f"no fresh frame for {camera_age_s:.2f} s",
            started_s=now_s - camera_age_s,
        )
        battery_v = probes.battery_v()
        self._update(
            self._cases["battery_low"],
            now_s,
            battery_v < config.battery_low.below_v,
            f"{battery_v:.2f} V, below {config.battery_low.below_v:.2f} V",
        )
        return self._verdict(now_s, self._link_verdict(now_s, probes))

    def _mocap_status(
        self, now_s: float, state: VehicleState, probes: HealthProbes
    ) -> tuple[bool, str, float | None]:
        """Whether mocap is lost, why, and since when (None: now)."""
        pose = probes.mocap_pose()
        last, self._last_pose = self._last_pose, pose
        if pose is None:
            return True, "no pose of the rigid body", None
        # The jump is judged against the vehicle's velocity, which a lost link leaves stale.
        heard = probes.link_age_s(now_s) <= self._config.link_lost.after_s
        if heard and last is not None and pose.stamp_s > last.stamp_s and not self._mocap_jumped:
            expected = last.position_m + state.velocity_mps * (pose.stamp_s - last.stamp_s)
            jump_m = float(np.linalg.norm(pose.position_m - expected))
            if jump_m > self._config.mocap_lost.jump_m:
                self._mocap_jumped = True
                self._events.event(now_s, "mocap-jump", f"the pose jumped {jump_m:.2f} m", "error")
        if self._mocap_jumped:
            return True, "the pose jumped: mocap is not trusted", None
        age_s = now_s - pose.stamp_s
        stale = age_s > self._config.mocap_lost.after_s
        return stale, f"no new pose for {age_s:.2f} s", pose.stamp_s

    def _link_verdict(self, now_s: float, probes: HealthProbes) -> str | None:
        """The link case acts when the link is back (nothing sent arrives before)."""
        case = self._cases["link_lost"]
        age_s = probes.link_age_s(now_s)
        lost = age_s > case.failsafe.after_s
        if lost and case.since_s is None:
            case.since_s = now_s - age_s
            detail = f"nothing heard for {age_s:.2f} s: the firmware's watchdogs are in charge"
            self._events.event(now_s, "link-lost", detail, "error")
            self._link_pending = True
        elif not lost and case.since_s is not None:
            lasted_s = now_s - case.since_s
            self._events.event(now_s, f"{case.kind}-cleared", f"lost for {lasted_s:.2f} s")
            case.since_s = None
        if self._link_pending and case.since_s is None:
            return "link lost"
        return None

    def _update(
        self,
        case: _Case,
        now_s: float,
        active: bool,
        detail: str,
        started_s: float | None = None,
    ) -> None:
        if active and case.since_s is None:
            case.since_s = now_s if started_s is None else started_s
        elif not active and case.since_s is not None:
            if case.acted_s is not None:
                lasted_s = now_s - case.since_s
                self._events.event(now_s, f"{case.kind}-cleared", f"after {lasted_s:.2f} s")
            case.since_s = case.acted_s = None
        case.detail = detail

    def _verdict(self, now_s: float, link_reason: str | None) -> Verdict:
        due: list[tuple[int, str, str]] = []  # (severity, action, reason)
        link_action = self._config.link_lost.action
        if link_reason is not None and link_action != "warn":
            due.append((SEVERITY[link_action], link_action, link_reason))
        for case in self._cases.values():
            # The loop reports perception only once a decision failed or ran late.
            delay_s = 0.0 if case.name == "perception" else case.failsafe.after_s
            if case.name == "link_lost" or case.since_s is None or now_s - case.since_s < delay_s:
                continue
            action: str = case.failsafe.action
            if case.acted_s is None:
                case.acted_s = now_s
                self._events.event(now_s, case.kind, f"{case.detail}: {action}", "warning")
                if case.name == "mocap_lost" and action != "warn" and self._probes is not None:
                    self._probes.distrust_mocap()
            land_after_s = case.failsafe.land_after_s
            held_s = now_s - case.acted_s
            if action == "hold" and land_after_s is not None and held_s >= land_after_s:
                action = "land"
            if action != "warn":
                due.append((SEVERITY[action], action, f"{case.name.replace('_', ' ')}"))
        if not due:
            return Verdict()
        _, strongest, reason = max(due)
        hold_policy = any(
            self._cases[name].acted_s is not None for name in ("camera_stalled", "mocap_lost")
        )
        return Verdict("land" if strongest == "land" else "hold", reason, hold_policy)
