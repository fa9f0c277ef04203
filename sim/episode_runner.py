"""One simulated episode through the navigation loop, and its outcome record."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

from flight.events import EventLog
from flight.faults import Fault
from flight.interfaces import Policy
from flight.loop import EpisodeCheck, FlightResult, NavigationLoop
from flight.sim_profile import SimProfile
from sim.fault_injection import (
    FaultyCamera,
    FaultyPolicy,
    FaultyPoseSource,
    FaultyVehicle,
    InjectedFaults,
    LateDecider,
    SimProbes,
)
from sim.scene import Scene
from sim.truth_log import start_flight_log
from sim.world import SimWorld

SUCCESS_RADIUS_M = 0.3  # the paper's success criterion


@dataclass(frozen=True)
class EpisodeOutcome:
    """The outcome of one simulated flight, as ``sim.fly --json`` writes it.

    Attributes:
        success: reached within ``SUCCESS_RADIUS_M`` of the goal without collision.
        outcome: ``reached``, ``collided``, ``timeout``, ``landed`` (by a failsafe) or
            ``holding`` (a failsafe held it when the time ran out).
        collided: the vehicle touched a scene body (not the floor's touch of a landing).
        final_distance_m: distance to the goal when the outcome was decided.
        time_s: simulated flight time.
        path_length_m: distance flown.
        min_clearance_m: closest approach to a wall or box; None without obstacles.
        replans: decisions taken by the policy.
        policy: policy name.
        scene: scene name.
        wall_time_s: host time the flight took.
        inside_fence: the whole flight, landing included, stayed inside the scene's fence.
        truth_end_m: where the vehicle truly was when the flight ended (``final_distance_m``
            is from what the loop last heard, which a lost link leaves behind).
        events: every event (phases, geofence, faults, failsafe actions) as
            ``{t_s, kind, detail}``, ``t_s`` from the start of the simulation.
    """

    success: bool
    outcome: str
    collided: bool
    final_distance_m: float
    time_s: float
    path_length_m: float
    min_clearance_m: float | None
    replans: int
    policy: str
    scene: str
    wall_time_s: float
    inside_fence: bool
    truth_end_m: list[float]
    events: list[dict[str, object]]

    def to_dict(self) -> dict[str, object]:
        """The outcome as a JSON-ready dict."""
        return asdict(self)


def with_time_limit(profile: SimProfile, geodesic_m: float) -> SimProfile:
    """``profile`` with the episode's time limit: its ``timeout_s`` or three times the
    geodesic length at the maximum speed, whichever is longer."""
    navigation = profile.navigation
    limit_s = max(navigation.timeout_s, 3.0 * geodesic_m / navigation.limits.max_speed_mps)
    return dataclasses.replace(
        profile, navigation=dataclasses.replace(navigation, timeout_s=limit_s)
    )


def run_episode(
    profile: SimProfile,
    scene: Scene,
    start_m: Sequence[float],
    goal_m: Sequence[float],
    policy: Policy,
    start_yaw_rad: float = 0.0,
    gui: bool = False,
    log: FlightLogRequest | None = None,
    real_time: bool = False,
    faults: Sequence[Fault] = (),
) -> tuple[EpisodeOutcome, FlightResult]:
    """Fly ``policy`` from ``start_m`` (hovering) to ``goal_m`` in ``scene``, inside the
    scene's geofence, with the profile's failsafes watching.

    With ``log`` the flight is recorded to an MCAP file (``flightlog``); with
    ``real_time`` (or ``gui``) the simulation keeps pace with the wall clock; ``faults``
    are injected on the way (``sim.fault_injection``).

    Raises:
        GeofenceError: the start or the goal lies outside the scene's fence.
        FaultError: a fault the in-process sim does not inject.
    """
    wall_start_s = time.perf_counter()
    fence = scene.flight_fence(profile.geofence_margin_m)
    with SimWorld(profile, scene, start_m, start_yaw_rad, gui=gui, real_time=real_time) as world:
        recorder, outcome_extra = None, {}
        if log is not None:
            outcome_extra = log.outcome_extra
            metadata = {
                "scene": scene.name,
                "start_m": list(start_m),
                "goal_m": list(goal_m),
                "start_yaw_rad": start_yaw_rad,
            }
            recorder, record_truth = start_flight_log(
                log.path, world, profile.camera, {**metadata, **log.metadata}
            )
        try:
            events = EventLog(0.0, recorder)
            injected = InjectedFaults(faults, world.clock.now_s, events)
            vehicle = FaultyVehicle(world.vehicle, injected)
            camera = FaultyCamera(world.camera, injected)
            probes = SimProbes(FaultyPoseSource(world.pose_source, injected), camera, vehicle)
            checks: list[EpisodeCheck] = [world.check, injected.check]
            if recorder is not None:
                checks.append(record_truth)
            loop = NavigationLoop(
                vehicle,
                camera,
                world.clock,
                FaultyPolicy(policy, injected),
                profile.navigation,
                checks,
                recorder,
                fence=fence,
                failsafe=profile.failsafe,
                probes=probes,
                events=events,
                plan_sink=vehicle.fly_plan if profile.trajectory == "upload" else None,
                decider=LateDecider(injected, world.clock.now_s) if faults else None,
            )
            result = loop.fly_to(goal_m)
            outcome = _outcome(result, world, policy, scene, wall_start_s)
            if recorder is not None:
                recorder.outcome(world.clock.now_s(), {**outcome.to_dict(), **outcome_extra})
        finally:
            if recorder is not None:
                recorder.close()
    return outcome, result


@dataclass(frozen=True)
class FlightLogRequest:
    """Where to record a simulated flight, and what to note in its log.

    Attributes:
        path: the MCAP file.
        metadata: strings for the log's ``flight`` metadata (config, model hash, seed).
        outcome_extra: keys added to the outcome record (as ``sim.fly --json`` adds them).
    """

    path: Path
    metadata: dict[str, str] = field(default_factory=dict)
    outcome_extra: dict[str, object] = field(default_factory=dict)


def _outcome(
    result: FlightResult,
    world: SimWorld,
    policy: Policy,
    scene: Scene,
    wall_start_s: float,
) -> EpisodeOutcome:
    collided, min_clearance_m = world.collided, world.min_clearance_m
    return EpisodeOutcome(
        success=(
            result.outcome == "reached"
            and not collided
            and result.final_distance_m <= SUCCESS_RADIUS_M
        ),
        outcome=result.outcome,
        collided=collided,
        final_distance_m=round(result.final_distance_m, 4),
        time_s=round(result.time_s, 3),
        path_length_m=round(result.path_length_m, 4),
        min_clearance_m=None if min_clearance_m is None else round(min_clearance_m, 4),
        replans=result.replans,
        policy=policy.name,
        scene=scene.name,
        wall_time_s=round(time.perf_counter() - wall_start_s, 3),
        inside_fence=bool(result.inside_fence),
        truth_end_m=[round(float(v), 4) for v in world.physics.state().position_m],
        events=[event.to_dict() for event in result.events],
    )
