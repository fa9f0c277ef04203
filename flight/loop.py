"""The navigation loop: observe -> policy -> view-cone clip -> min-snap plan -> setpoints.

The same loop flies the real Crazyflie, the SITL stand-ins and the in-process sim;
they differ only in the Vehicle, Camera, Clock and Policy handed to it.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field
from enum import Enum
from typing import Literal, Protocol

import numpy as np

from flight.events import EventLog, FlightEvent
from flight.failsafe import FailsafeConfig, FlightMonitor, HealthProbes, Verdict
from flight.frames import heading_to_world, quat_to_yaw, world_to_heading
from flight.geofence import PATH_SAMPLES, Geofence, GeofenceError
from flight.interfaces import Camera, Clock, LinkError, Policy, Vehicle
from flight.pacing import Pacer, TimingReport
from flight.types import FlatState, FullStateSetpoint, Observation, VehicleState, Waypoint
from planning.flatness import setpoint_from_flat
from planning.minsnap import (
    EndCondition,
    MotionLimits,
    plan_segment,
    plan_within_limits,
    segment_duration_s,
)
from planning.polynomial import Piece, PiecewisePolynomial
from planning.view_cone import ViewCone, clip_waypoint

Outcome = Literal["reached", "collided", "timeout", "landed", "holding"]
"""``landed``: a failsafe (or a check, such as Ctrl+C) landed the vehicle; ``holding``: a
failsafe held it hovering when the time ran out."""

TIMING_WINDOW_S = 1.0  # the observer gets the loop's timing this often (flight clock)
LANDING_SETTLE_S = 0.5  # wait after a landing's planned end before stopping the motors
FAILSAFE_DEFAULTS = FailsafeConfig()
MIN_LANDING_S = 1.0
LOST_LINK_HOLD_S = 3.0
"""With a plan sink every plan ends in a landing tail: a hold this long at its last point,
then a descent to the floor at the landing speed. The firmware never lands by itself, so
the tail is what the vehicle flies when no newer plan reaches it (a lost link, a dead
laptop); with the link up every tail is replaced before it starts (a decision comes each
replan period, a hold is handed over again, and a failsafe lands sooner)."""
TOUCHDOWN_HEIGHT_M = 0.1
TOUCHDOWN_SPEED_MPS = 0.05
"""A landing is down once the body is this low (its centre above the floor at z = 0) and no
longer sinking faster than this."""

# A check run every tick; it returns an outcome that ends the flight, or None.
EpisodeCheck = Callable[[float, VehicleState], Outcome | None]


@dataclass(frozen=True)
class NavigationConfig:
    """Settings of the navigation loop.

    Attributes:
        setpoint_rate_hz: rate of the full-state setpoint stream.
        replan_period_s: the horizon H: a new observation and waypoint every H seconds.
        goal_tolerance_m: arrival radius; success is judged when the vehicle enters it.
        timeout_s: flight time after which the episode ends as a timeout.
        after_arrival: what the vehicle does once it has arrived: hover or land.
        hover_after_s: how long to hold the goal after arrival when hovering.
        landing_speed_mps: mean descent speed of a landing (after arrival, or by a
            failsafe); slow enough that meeting a table top on the way down is a touchdown.
        limits: speed, acceleration and yaw-rate limits for the planned segments.
        view_cone: the camera frustum waypoints are clipped into.
        segment_end: how each segment ends at its waypoint: ``rest`` (the firmware's
            go_to: every plan is a safe stop if no new decision comes) or ``free``
            (natural end conditions; faster, but it overshoots when the waypoint lies
            behind the current motion).
    """

    limits: MotionLimits
    view_cone: ViewCone
    setpoint_rate_hz: float = 100.0
    replan_period_s: float = 1.0
    goal_tolerance_m: float = 0.3
    timeout_s: float = 30.0
    after_arrival: Literal["hover", "land"] = "hover"
    hover_after_s: float = 1.0
    landing_speed_mps: float = 0.2
    segment_end: Literal["rest", "free"] = "rest"

    @property
    def end_condition(self) -> EndCondition:
        """The :class:`EndCondition` of ``segment_end``."""
        return EndCondition(self.segment_end)

    def __post_init__(self) -> None:
        for name in (
            "setpoint_rate_hz",
            "replan_period_s",
            "goal_tolerance_m",
            "timeout_s",
            "landing_speed_mps",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")


@dataclass(frozen=True)
class _Proposal:
    """A policy's answer on its way to becoming a :class:`Decision`."""

    stamp_s: float
    proposed: Waypoint
    clipped: Waypoint
    turn_in_place: bool
    target_world: np.ndarray
    latency_ms: float


@dataclass(frozen=True)
class Decision:
    """One replanning step: what the policy proposed and what was planned.

    Attributes:
        stamp_s: flight-clock time of the decision.
        policy: the policy's name.
        proposed: its waypoint (heading frame).
        clipped: the waypoint after the view-cone clip.
        turn_in_place: the clip made it a turn in place.
        target_world: the planned-to target ``[x, y, z, yaw]``, world frame.
        plan: the planned segment.
        policy_latency_ms: host time the policy took.
    """

    stamp_s: float
    policy: str
    proposed: Waypoint
    clipped: Waypoint
    turn_in_place: bool
    target_world: np.ndarray
    plan: PiecewisePolynomial
    policy_latency_ms: float


class FlightObserver(Protocol):
    """Sees the flight as it happens (the flight recorder is one); must not block."""

    def tick(self, now_s: float, state: VehicleState, setpoint: FullStateSetpoint | None) -> None:
        """One tick: the state read and the setpoint sent (None on the tick that ends the
        flight, when none is)."""

    def decision(self, observation: Observation, decision: Decision) -> None:
        """One decision and the observation it was taken on."""

    def timing(self, now_s: float, report: TimingReport, window_s: float) -> None:
        """The loop's timing over the last ``window_s``."""

    def event(self, now_s: float, kind: str, detail: str, level: str = "info") -> None:
        """A phase, fault or failsafe."""


@dataclass(frozen=True)
class FlightResult:
    """How a flight ended.

    Attributes:
        outcome: ``reached``, ``collided``, ``timeout``, ``landed`` or ``holding``.
        time_s: flight-clock time from the start of navigation to the outcome.
        final_distance_m: distance to the goal when the outcome was decided.
        path_length_m: distance flown (state estimate) until the outcome.
        decisions: every replanning step.
        timing: timing of the setpoint loop.
        track: (N, 4) array of ``[t_s, x_m, y_m, z_m]`` per setpoint tick, landing included.
        events: every event of the flight (phases, geofence, faults, failsafe actions).
        inside_fence: whether the whole track stayed inside the fence (None without one).
    """

    outcome: Outcome
    time_s: float
    final_distance_m: float
    path_length_m: float
    decisions: list[Decision]
    timing: TimingReport
    track: np.ndarray = field(repr=False)
    events: list[FlightEvent] = field(default_factory=list)
    inside_fence: bool | None = None

    @property
    def replans(self) -> int:
        """Number of replanning steps."""
        return len(self.decisions)


class Phase(Enum):
    """What the loop is doing between its outcomes."""

    NAVIGATING = "navigating"
    """Flying the policy's decisions."""
    HOLDING = "holding"
    """Braked on the monitor's hold, until it sees nothing wrong (or lands)."""


@dataclass
class _Flight:
    """One :meth:`NavigationLoop.fly_to` in progress: its phase, plan and decisions."""

    goal: np.ndarray
    start_s: float
    pacer: Pacer
    events: EventLog
    monitor: FlightMonitor
    decision_timeout_s: float
    state: VehicleState
    plan: PiecewisePolynomial
    plan_start_s: float
    next_replan_s: float
    asked_s: float
    next_timing_s: float
    phase: Phase = Phase.NAVIGATING
    pending: Future[tuple[Observation, _Proposal]] | None = None
    decisions: list[Decision] = field(default_factory=list)
    track: list[list[float]] = field(default_factory=list)
    outcome: Outcome | None = None


class NavigationLoop:
    """Flies to a goal through the policy, the view cone, min-snap planning and setpoints."""

    def __init__(
        self,
        vehicle: Vehicle,
        camera: Camera,
        clock: Clock,
        policy: Policy,
        config: NavigationConfig,
        checks: Sequence[EpisodeCheck] = (),
        observer: FlightObserver | None = None,
        decider: Executor | None = None,
        plan_sink: Callable[[PiecewisePolynomial], None] | None = None,
        fence: Geofence | None = None,
        failsafe: FailsafeConfig = FAILSAFE_DEFAULTS,
        probes: HealthProbes | None = None,
        events: EventLog | None = None,
    ) -> None:
        """``decider`` runs the slow half of each decision (observe, ask the policy) off
        the loop, so that setpoints keep flowing while the policy thinks (real-time
        flights). Without it each decision is taken within its tick (simulated time).
        With ``plan_sink`` each new plan goes to it from the time it is handed over (the
        Crazyflie's high-level commander flies it) and no setpoints are streamed. With a
        ``fence`` every waypoint is moved inside it (by its margin) and a segment that
        would leave it anywhere is refused before any of its setpoints is sent: the
        vehicle brakes and holds, as after a failed decision. The in-flight monitor takes
        the ``failsafe`` actions on what ``probes`` report (without them it watches only
        the fence and the policy). Events go to ``events`` (default: a log of their own,
        passed on to the observer)."""
        self._failsafe = failsafe
        self._probes = probes
        self._events = events
        self._active_events = events or EventLog(0.0, observer)
        self._observer = observer
        self._decider = decider
        self._plan_sink = plan_sink
        self._fence = fence
        self._vehicle = vehicle
        self._camera = camera
        self._clock = clock
        self._policy = policy
        self._config = config
        self._checks = tuple(checks)

    def fly_to(self, goal_m: Sequence[float]) -> FlightResult:
        """Fly from the current hover to ``goal_m`` (world frame) and return the outcome.

        Each tick (:meth:`_tick`) judges the flight, takes the monitor's transitions
        between navigating and holding, asks for and adopts decisions, and streams the
        plan's setpoint, until an outcome ends it (:meth:`_finish`).

        Raises:
            GeofenceError: the start or the goal lies outside the fence; nothing was sent.
        """
        goal = np.asarray(goal_m, dtype=float)
        state = self._vehicle.state()
        fence = self._fence
        if fence is not None:
            for name, point in (("start", state.position_m), ("goal", goal)):
                if not fence.contains(point):
                    raise GeofenceError(
                        f"the {name} {np.round(point, 3).tolist()} is outside {fence.describe()}"
                    )
        start_s = self._clock.now_s()
        events = self._events or EventLog(start_s, self._observer)
        self._active_events = events
        flight = _Flight(
            goal=goal,
            start_s=start_s,
            pacer=Pacer(self._clock, self._config.setpoint_rate_hz),
            events=events,
            monitor=FlightMonitor(self._failsafe, events, self._probes, fence),
            decision_timeout_s=self._failsafe.perception.after_s,
            state=state,
            plan=_hold(state),
            plan_start_s=start_s,
            next_replan_s=start_s,
            asked_s=start_s,
            next_timing_s=start_s + TIMING_WINDOW_S,
        )
        events.event(start_s, "navigate", f"to the goal {np.round(goal, 3).tolist()}")
        while flight.outcome is None:
            now_s = flight.pacer.next_tick()
            with flight.pacer.stage("tick"):
                self._tick(flight, now_s)
            if self._observer is not None and now_s >= flight.next_timing_s:
                self._observer.timing(now_s, flight.pacer.window_report(), TIMING_WINDOW_S)
                flight.next_timing_s += TIMING_WINDOW_S
        return self._finish(flight)

    def _tick(self, flight: _Flight, now_s: float) -> None:
        """One tick of the flight: judge, transition, decide, stream."""
        state = flight.state = self._vehicle.state()
        flight.track.append([now_s, *state.position_m])
        verdict = self._judge(flight, now_s, state)
        if flight.outcome is not None:
            if self._observer is not None:
                self._observer.tick(now_s, state, None)
            return
        current, current_plan = flight.plan.sample(now_s - flight.plan_start_s), flight.plan
        self._transition(flight, now_s, verdict, current)
        self._decide(flight, now_s, state, current, verdict)
        if flight.plan is not current_plan:  # a new plan starts now
            current = flight.plan.sample(0.0)
        setpoint = setpoint_from_flat(current)
        if self._plan_sink is None:
            with flight.pacer.stage("setpoint"):
                self._vehicle.send_setpoint(setpoint)
        if self._observer is not None:
            self._observer.tick(now_s, state, setpoint)

    def _judge(self, flight: _Flight, now_s: float, state: VehicleState) -> Verdict:
        """The episode's outcome so far (a failsafe landing is one) and the monitor's verdict."""
        outcome = self._episode_outcome(now_s, flight.start_s, state, flight.goal)
        verdict = flight.monitor.check(now_s, state)
        if outcome is None and self._landed_alone(flight, now_s):
            outcome = "landed"
            detail = "the link is lost and the last plan's landing tail has ended"
            flight.events.event(now_s, "landed-alone", detail, "warning")
        elif outcome is None and verdict.action == "land":
            outcome = "landed"
            flight.events.event(now_s, "failsafe", f"land: {verdict.reason}", "warning")
        elif outcome == "timeout" and flight.phase is Phase.HOLDING:
            outcome = "holding"
        flight.outcome = outcome
        return verdict

    def _landed_alone(self, flight: _Flight, now_s: float) -> bool:
        """Whether the vehicle has landed by itself: it flies plans (with landing tails),
        the link is lost, and the last plan it got has ended (with the link up a plan
        never ends: decisions and holds replace it)."""
        if self._plan_sink is None or self._probes is None:
            return False
        lost = self._probes.link_age_s(now_s) > self._failsafe.link_lost.after_s
        return lost and now_s >= flight.plan_start_s + flight.plan.duration_s

    def _transition(
        self, flight: _Flight, now_s: float, verdict: Verdict, current: FlatState
    ) -> None:
        """Navigating -> holding (brake where the plan is) on a hold verdict; back once the
        monitor sees nothing wrong (a decision is asked for at once)."""
        if verdict.action == "hold" and flight.phase is Phase.NAVIGATING:
            flight.phase = Phase.HOLDING
            self._fly(flight, self._brake(current))
            flight.events.event(now_s, "failsafe", f"hold: {verdict.reason}", "warning")
        elif verdict.action is None and flight.phase is Phase.HOLDING:
            flight.phase, flight.next_replan_s = Phase.NAVIGATING, now_s
            flight.events.event(now_s, "failsafe", "resume navigation")

    def _decide(
        self,
        flight: _Flight,
        now_s: float,
        state: VehicleState,
        current: FlatState,
        verdict: Verdict,
    ) -> None:
        """Ask for a decision when one is due (not while a hold keeps the policy out), adopt
        it when it is ready, or give it up after the decision timeout."""
        may_ask = not (flight.phase is Phase.HOLDING and verdict.hold_policy)
        if flight.pending is None and now_s >= flight.next_replan_s and may_ask:
            flight.pending, flight.asked_s = self._ask(now_s, state, current, flight.goal), now_s
        elif not may_ask and self._plan_sink is not None and now_s >= flight.next_replan_s:
            # The hold again, so that its landing tail does not start while the link is up.
            self._fly(flight, self._brake(current))
            flight.next_replan_s = now_s + self._config.replan_period_s
        if flight.pending is not None and flight.pending.done():
            self._take(flight, flight.pending, now_s, current)
        elif flight.pending is not None and now_s - flight.asked_s > flight.decision_timeout_s:
            flight.pending.cancel()
            flight.pending, flight.next_replan_s = None, now_s
            detail = f"no waypoint after {flight.decision_timeout_s} s"
            flight.events.event(now_s, "decision-timeout", detail, "warning")
            flight.monitor.perception(now_s, True, detail)

    def _take(
        self,
        flight: _Flight,
        pending: Future[tuple[Observation, _Proposal]],
        now_s: float,
        current: FlatState,
    ) -> None:
        """Adopt a ready decision's plan (navigating again), or brake and hold if it failed."""
        with flight.pacer.stage("decide"):
            adopted = self._adopt(pending, current, flight.goal, now_s, flight.monitor)
        flight.pending = None
        flight.next_replan_s = (flight.asked_s if adopted else now_s) + self._config.replan_period_s
        if adopted is None:
            self._fly(flight, self._brake(current))
            return
        observation, decision = adopted
        flight.decisions.append(decision)
        self._fly(flight, decision.plan)
        flight.phase = Phase.NAVIGATING
        if self._observer is not None:
            self._observer.decision(observation, decision)

    def _finish(self, flight: _Flight) -> FlightResult:
        """The outcome's event and its ending (hover or land at the goal, land on a
        failsafe), and the flight's result."""
        track, outcome, events = flight.track, flight.outcome, flight.events
        assert outcome is not None
        positions = np.asarray(track)[:, 1:]
        end_s = track[-1][0]
        time_s = end_s - flight.start_s
        final_distance_m = float(np.linalg.norm(positions[-1] - flight.goal))
        path_length_m = float(np.linalg.norm(np.diff(positions, axis=0), axis=1).sum())
        level = "info" if outcome == "reached" else "warning"
        detail = f"{outcome} after {time_s:.2f} s, {final_distance_m:.3f} m away"
        events.event(end_s, outcome, detail, level)
        moving = flight.plan.sample(end_s - flight.plan_start_s)
        if outcome == "reached":
            self._after_arrival(flight.goal, quat_to_yaw(flight.state.quat_xyzw), track, moving)
        elif outcome == "landed" and not self._landed_alone(flight, end_s):
            self._stop_moving(moving, track)
            self.land(track)
        fence, flown = self._fence, np.asarray(track)
        return FlightResult(
            outcome=outcome,
            time_s=time_s,
            final_distance_m=final_distance_m,
            path_length_m=path_length_m,
            decisions=flight.decisions,
            timing=flight.pacer.report(),
            track=flown,
            events=list(events.events),
            inside_fence=None if fence is None else fence.contains_path(flown[:, 1:]),
        )

    def _hand_over(self, plan: PiecewisePolynomial) -> tuple[PiecewisePolynomial, float] | None:
        """Give a new plan, with its landing tail (:data:`LOST_LINK_HOLD_S`), to the plan
        sink, if the vehicle flies plans itself; the plan flown and when it starts: once
        the sink returns, as the firmware times an uploaded plan from its start packet,
        not from before the upload. None if it did not reach the vehicle (an event)."""
        if self._plan_sink is not None:
            plan = with_landing_tail(plan, self._config.landing_speed_mps)
            try:
                self._plan_sink(plan)
            except LinkError as error:
                detail = f"{error}: the vehicle flies on the plan it has"
                self._event(self._clock.now_s(), "plan-lost", detail, "error")
                return None
        return plan, self._clock.now_s()

    def _fly(self, flight: _Flight, plan: PiecewisePolynomial) -> None:
        """Make ``plan`` the flight's (unless it did not reach the vehicle)."""
        handed = self._hand_over(plan)
        if handed is not None:
            flight.plan, flight.plan_start_s = handed

    def _event(self, now_s: float, kind: str, detail: str, level: str = "info") -> None:
        self._active_events.event(now_s, kind, detail, level)

    def _ask(
        self, now_s: float, state: VehicleState, start: FlatState, goal: np.ndarray
    ) -> Future[tuple[Observation, _Proposal]]:
        """Start a decision: on the worker if there is one, else done before returning."""
        if self._decider is not None:
            return self._decider.submit(self._propose, now_s, state, start, goal)
        future: Future[tuple[Observation, _Proposal]] = Future()
        try:
            future.set_result(self._propose(now_s, state, start, goal))
        except Exception as error:  # the policy's failure is the flight's to handle
            future.set_exception(error)
        return future

    def _adopt(
        self,
        pending: Future[tuple[Observation, _Proposal]],
        start: FlatState,
        goal: np.ndarray,
        now_s: float,
        monitor: FlightMonitor,
    ) -> tuple[Observation, Decision] | None:
        """The finished decision planned from ``start``, or None if the policy failed or the
        fence refused it (the vehicle then brakes and holds)."""
        try:
            observation, proposal = pending.result()
        except Exception as error:
            detail = f"{type(error).__name__}: {error}"
            self._event(now_s, "decision-failed", detail, "warning")
            monitor.perception(now_s, True, detail)
            return None
        monitor.perception(now_s, False)
        fence = self._fence
        if fence is not None:
            wanted = proposal.target_world[:3]
            inside = fence.clip(start.position_m, wanted)
            if inside is None or not np.allclose(inside, wanted):
                where = "refused" if inside is None else "moved inside"
                self._event(now_s, "geofence", f"waypoint {np.round(wanted, 2).tolist()} {where}")
            if inside is None:
                return None
            proposal = dataclasses.replace(
                proposal, target_world=np.append(inside, proposal.target_world[3])
            )
        decision = self._decision(proposal, start, goal)
        if fence is not None and not fence.contains_path(decision.plan.sample_path(PATH_SAMPLES)):
            self._event(now_s, "geofence", "the segment would leave the fence: refused", "warning")
            return None
        return observation, decision

    def _episode_outcome(
        self, now_s: float, start_s: float, state: VehicleState, goal: np.ndarray
    ) -> Outcome | None:
        for check in self._checks:
            outcome = check(now_s, state)
            if outcome is not None:
                return outcome
        if np.linalg.norm(state.position_m - goal) <= self._config.goal_tolerance_m:
            return "reached"
        if now_s - start_s >= self._config.timeout_s:
            return "timeout"
        return None

    def _propose(
        self, now_s: float, state: VehicleState, start: FlatState, goal: np.ndarray
    ) -> tuple[Observation, _Proposal]:
        """Observe and ask the policy: the slow half of a decision (on the worker, if any)."""
        yaw_rad = quat_to_yaw(state.quat_xyzw)
        frame = self._camera.latest() if self._policy.needs_image else None
        observation = Observation(
            stamp_s=now_s,
            image=frame,
            goal_heading_m=world_to_heading(goal - state.position_m, yaw_rad),
            velocity_heading_mps=world_to_heading(state.velocity_mps, yaw_rad),
            yaw_rate_radps=float(state.body_rates_radps[2]),
            state=state,
            goal_world_m=goal,
            plan_start=start,
        )
        policy_start_s = time.perf_counter()
        proposed = self._policy.propose(observation)
        latency_ms = (time.perf_counter() - policy_start_s) * 1e3
        if not np.isfinite(proposed.as_array()).all():
            raise ValueError(f"the policy proposed a non-finite waypoint {proposed.as_array()}")
        clip = clip_waypoint(proposed, self._config.view_cone)
        target = np.append(
            state.position_m + heading_to_world(clip.waypoint.position_m, yaw_rad),
            yaw_rad + clip.waypoint.yaw_rad,
        )
        return observation, _Proposal(
            now_s, proposed, clip.waypoint, clip.turn_in_place, target, latency_ms
        )

    def _decision(self, proposal: _Proposal, start: FlatState, goal: np.ndarray) -> Decision:
        """Plan the segment to a proposal's target from ``start``: the fast half."""
        target = proposal.target_world
        near_goal = np.linalg.norm(target[:3] - goal) <= self._config.goal_tolerance_m
        end = EndCondition.REST if near_goal else self._config.end_condition
        durations, coeffs = plan_within_limits(start, target[None], self._config.limits, end)
        return Decision(
            stamp_s=proposal.stamp_s,
            policy=self._policy.name,
            proposed=proposal.proposed,
            clipped=proposal.clipped,
            turn_in_place=proposal.turn_in_place,
            target_world=target,
            plan=PiecewisePolynomial((Piece(float(durations[0]), coeffs[0]),)),
            policy_latency_ms=proposal.latency_ms,
        )

    def _after_arrival(
        self, goal: np.ndarray, yaw_rad: float, track: list[list[float]], moving: FlatState
    ) -> None:
        config = self._config
        self._event(self._clock.now_s(), config.after_arrival, "after arrival")
        if config.after_arrival == "land":
            if self._plan_sink is not None:  # the commander's plan would carry it on
                self._stop_moving(moving, track)
            self.land(track)
            return
        hold = FullStateSetpoint.hover(goal, yaw_rad)
        if self._plan_sink is not None:  # the commander's plan to the goal, held at its end
            self._hand_over(self._to_rest(moving, np.append(goal, yaw_rad)))
        pacer = Pacer(self._clock, config.setpoint_rate_hz)
        end_s = self._clock.now_s() + config.hover_after_s
        while (now_s := pacer.next_tick()) < end_s:
            if self._plan_sink is None:
                self._vehicle.send_setpoint(hold)
            self._track_tick(now_s, track, hold)

    def _brake(self, start: FlatState) -> PiecewisePolynomial:
        """Come to rest as soon as the limits allow and hold there (a failed decision)."""
        limits = self._config.limits
        speed_mps = float(np.linalg.norm(start.velocity_mps))
        stop = start.position_m + start.velocity_mps * speed_mps / limits.max_accel_mps2
        return self._to_rest(start, np.append(stop, start.yaw_rad))

    def _to_rest(self, start: FlatState, target: np.ndarray) -> PiecewisePolynomial:
        """The quickest segment within the limits from ``start`` to rest at ``target``."""
        limits = self._config.limits
        duration_s = segment_duration_s(start, target, limits, EndCondition.REST)
        return plan_segment(start, target, duration_s, EndCondition.REST)

    def _stop_moving(self, start: FlatState, track: list[list[float]]) -> None:
        """Brake to rest from ``start`` on the plan: every landing starts at rest (the
        high-level commander's landing from a moving start overshoots)."""
        brake = self._brake(start)
        handed = self._hand_over(brake)
        if handed is None:
            return  # the vehicle did not get it: nothing to wait for
        begin_s = handed[1]
        pacer = Pacer(self._clock, self._config.setpoint_rate_hz)
        while (now_s := pacer.next_tick()) < begin_s + brake.duration_s:  # not its tail
            setpoint = setpoint_from_flat(brake.sample(now_s - begin_s))
            if self._plan_sink is None:
                self._vehicle.send_setpoint(setpoint)
            self._track_tick(now_s, track, setpoint)

    def land(self, track: list[list[float]] | None = None) -> None:
        """Land where the vehicle is and stop the motors once down; the states on the way
        are appended to ``track`` and shown to the observer."""
        height_m = float(self._vehicle.state().position_m[2])
        duration_s = max(MIN_LANDING_S, height_m / self._config.landing_speed_mps)
        self._vehicle.land(duration_s)
        self._event(self._clock.now_s(), "landing", f"from {height_m:.2f} m in {duration_s:.1f} s")
        pacer = Pacer(self._clock, self._config.setpoint_rate_hz)
        end_s = self._clock.now_s() + duration_s + LANDING_SETTLE_S
        down = False
        while (now_s := pacer.next_tick()) < end_s:
            state = self._track_tick(now_s, [] if track is None else track, None)
            resting = abs(float(state.velocity_mps[2])) < TOUCHDOWN_SPEED_MPS
            if not down and state.position_m[2] < TOUCHDOWN_HEIGHT_M and resting:
                down = True
                self._event(now_s, "touchdown", f"at {np.round(state.position_m, 2).tolist()}")
        self._vehicle.stop()
        self._event(self._clock.now_s(), "motors-off", "landed" if down else "not seen down")

    def _track_tick(
        self, now_s: float, track: list[list[float]], setpoint: FullStateSetpoint | None
    ) -> VehicleState:
        """Record the state now in ``track`` and show it to the observer; the state."""
        state = self._vehicle.state()
        track.append([now_s, *state.position_m])
        if self._observer is not None:
            self._observer.tick(now_s, state, setpoint)
        return state


def _hold(state: VehicleState) -> PiecewisePolynomial:
    """A zero-motion plan at the vehicle's current position and heading."""
    rest = FlatState.at_rest(state.position_m, quat_to_yaw(state.quat_xyzw))
    target = np.append(rest.position_m, rest.yaw_rad)
    return plan_segment(rest, target, 1.0, EndCondition.REST)


def with_landing_tail(plan: PiecewisePolynomial, landing_speed_mps: float) -> PiecewisePolynomial:
    """``plan`` followed by a hold of :data:`LOST_LINK_HOLD_S` at its end (coming to rest
    there) and a descent from there to the floor (z = 0) at ``landing_speed_mps``."""
    end = plan.sample(plan.duration_s)
    target = np.append(end.position_m, end.yaw_rad)
    hold = plan_segment(end, target, LOST_LINK_HOLD_S, EndCondition.REST)
    rest = FlatState.at_rest(end.position_m, end.yaw_rad)
    height_m = max(float(end.position_m[2]), 0.0)
    floor = np.array([end.position_m[0], end.position_m[1], 0.0, end.yaw_rad])
    duration_s = max(MIN_LANDING_S, height_m / landing_speed_mps)
    descent = plan_segment(rest, floor, duration_s, EndCondition.REST)
    return PiecewisePolynomial((*plan.pieces, *hold.pieces, *descent.pieces))
