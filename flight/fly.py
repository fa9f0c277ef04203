"""``python -m flight.fly --goal X Y Z``: fly a real Crazyflie to a goal on its camera.

The profile (``--config``, default ``configs/flight.yaml``) names the radio, the
OptiTrack server and rigid body, the camera, the geofence and the perception worker.
In order: the perception worker starts (its own process, or a remote one) and answers;
the camera streams; mocap sees the rigid body Z-up; the Crazyflie connects, gets the
Kalman estimator and the controller, and every mocap pose is forwarded to it; its
estimator is reset and converges. Then the checks before take-off run (a table; any
failure refuses to arm; ``--dry-run`` stops there). It arms, takes off, flies the
navigation loop (setpoints at 100 Hz while the network thinks on its worker) and lands
once at the goal. Ctrl+C lands where it is; a second Ctrl+C stops the motors. ``--log``
records the flight (the checks, mocap poses, telemetry, the loop) for ``tools.replay``.

Exit code: 0 on success, 1 on a failed flight or a failed check, 2 on bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import gc
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from flight.camera import (
    AiDeckCamera,
    CameraError,
    NetworkCamera,
    NetworkView,
    VideoCaptureCamera,
)
from flight.camera_config import CameraConfig
from flight.cli import ArgumentParser, write_json
from flight.config import ConfigError
from flight.crazyflie import CrazyflieError, CrazyflieVehicle, keep_cflib_logs
from flight.direct_policy import DirectPolicy
from flight.events import EventLog
from flight.hardware_profile import FlightProfile, load_flight_profile
from flight.health import HardwareProbes
from flight.interfaces import Policy
from flight.loop import FlightResult, NavigationLoop, Outcome
from flight.mocap import MocapError, MocapPoseSource
from flight.pacing import WallClock
from flight.perception_worker import PerceptionError, RemotePolicy, WorkerProcess
from flight.preflight import CheckResult, PreflightInputs, format_table, run_checks
from flight.realtime import LOOP_PRIORITY, realtime
from flight.sim_profile import SimProfile, load_sim_profile
from flight.types import VehicleState
from flightlog.provenance import flight_metadata, git_revision
from flightlog.recorder import FlightRecorder

DEFAULT_CONFIG = Path(__file__).resolve().parent.parent / "configs" / "flight.yaml"
REPO_ROOT = DEFAULT_CONFIG.parent.parent
POLICIES = ("learned", "direct")
FIRST_FRAME_TIMEOUT_S = 4.0
FIRST_POSE_TIMEOUT_S = 4.0
GIL_SWITCH_INTERVAL_S = 0.0005
FLIGHT_NICENESS = -10
"""The flight's priority where the OS allows it (root, or CAP_SYS_NICE): every thread
started after it (cflib's, mocap's) inherits it, so the stream keeps its pace beside other
work on the laptop."""
NOT_REALTIME = (
    "the loop runs under the ordinary scheduler (SCHED_FIFO needs root, CAP_SYS_NICE or an "
    "rtprio limit): the stream may stutter beside other work"
)
TELEMETRY_LOG_PERIOD_S = 0.1
PROGRESS_PERIOD_S = 1.0
PHASES = frozenset(
    [
        "armed",
        "takeoff",
        "navigate",
        "reached",
        "timeout",
        "holding",
        "collided",
        "landed",
        "failsafe",
        "land",
        "landing",
        "touchdown",
        "motors-off",
    ]
)
"""The events a flight prints as they happen."""


class StartError(RuntimeError):
    """A step before take-off failed; nothing was armed.

    Attributes:
        check: the check the step belongs to (``perception``, ``camera``, ``mocap``,
            ``link``, ``estimator``).
    """

    def __init__(self, check: str, detail: str) -> None:
        super().__init__(f"{check}: {detail}")
        self.check = check
        self.detail = detail


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = ArgumentParser(
        prog="python -m flight.fly",
        description=__doc__,
    )
    parser.add_argument(
        "--goal",
        nargs=3,
        type=float,
        required=True,
        metavar=("X", "Y", "Z"),
        help="where to fly, in the mocap (world) frame, metres",
    )
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="flight profile YAML")
    parser.add_argument("--uri", help="Crazyflie URI (overrides radio.uri)")
    parser.add_argument("--model", type=Path, help="model file (overrides perception.model)")
    parser.add_argument(
        "--policy", default="learned", choices=POLICIES, help="who proposes the waypoints"
    )
    parser.add_argument("--dry-run", action="store_true", help="connect and check, do not arm")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the outcome as JSON")
    parser.add_argument("--log", type=Path, metavar="PATH", help="record the flight (MCAP)")
    parser.add_argument(
        "--debug", action="store_true", help="print cflib's own log on the terminal too"
    )
    return parser.parse_args(argv)


class HardwareFlight:
    """The parts of one flight, started in order and stopped in reverse."""

    def __init__(self, profile: FlightProfile, policy_name: str, model: Path | None) -> None:
        self.profile = profile
        self.clock = WallClock()
        self.stack = ExitStack()
        self.navigation_started_s = math.inf
        self.recorder: FlightRecorder | None = None
        self.events = EventLog(self.clock.now_s(), echo=PHASES)
        self._next_telemetry_s = -math.inf
        try:
            with _stage("perception"):
                self.policy: Policy = self._start_policy(policy_name, model)
            with _stage("camera"):
                self.source = self._start_camera()
            with _stage("mocap"):
                self.mocap = MocapPoseSource(profile.mocap, self.clock.now_s)
                self.mocap.start()
                self.stack.callback(self.mocap.stop)
                self.mocap.wait_for_pose(FIRST_POSE_TIMEOUT_S)
            with _stage("link"):
                self.vehicle = CrazyflieVehicle(profile.radio, profile.vehicle, self.clock.now_s)
                self.stack.callback(self.vehicle.close)
                self.vehicle.connect()
                self.mocap.add_listener(self.vehicle.forward_pose)
            with _stage("estimator"):
                self.vehicle.reset_estimator()
        except BaseException:
            self.stack.close()
            raise

    def _start_policy(self, name: str, model: Path | None) -> Policy:
        if name == "direct":
            return DirectPolicy()
        endpoint = self.profile.perception.endpoint
        if endpoint == "spawn":
            worker = WorkerProcess(model)
            self.stack.callback(worker.stop)
            endpoint = worker.endpoint
        keys = self.profile.perception.keys
        remote = RemotePolicy(
            endpoint, self.profile.perception.timeout_s, None if keys is None else Path(keys)
        )
        self.stack.callback(remote.close)
        remote.ping()
        return remote

    def _start_camera(self) -> AiDeckCamera | VideoCaptureCamera:
        camera = self.profile.camera
        source: AiDeckCamera | VideoCaptureCamera
        if camera.is_aideck:
            source = AiDeckCamera(camera, self.clock.now_s)
        else:
            source = VideoCaptureCamera(camera.source, self.clock.now_s)
        source.start()
        self.stack.callback(source.stop)
        deadline = time.monotonic() + FIRST_FRAME_TIMEOUT_S
        while source.latest() is None:
            if time.monotonic() > deadline:
                why = getattr(source, "error", None)
                raise StartError(
                    "camera",
                    f"no frame from {camera.source} in {FIRST_FRAME_TIMEOUT_S} s"
                    + (f" ({why})" if why else ""),
                )
            time.sleep(0.02)
        return source

    def record(self, path: Path, metadata: dict[str, str], camera: CameraConfig) -> FlightRecorder:
        """Start the flight log: mocap poses as they arrive, telemetry at 10 Hz (through
        :meth:`record_telemetry`), and the loop's ticks, decisions and events."""
        now_s = self.clock.now_s()
        recorder = FlightRecorder(path, {"git_revision": git_revision(), **metadata}, now_s)
        self.stack.callback(recorder.close)
        recorder.camera(now_s, camera)
        self.events.sink = recorder
        self.mocap.add_listener(
            lambda pose: recorder.pose("/mocap/pose", pose.stamp_s, pose.position_m, pose.quat_xyzw)
        )
        self.recorder = recorder
        return recorder

    def record_telemetry(self, now_s: float, state: VehicleState) -> Outcome | None:
        """A loop check that records the telemetry every 0.1 s."""
        if self.recorder is not None and now_s >= self._next_telemetry_s:
            self._next_telemetry_s = now_s + TELEMETRY_LOG_PERIOD_S
            vehicle = self.vehicle
            battery_v = vehicle.telemetry().battery_v
            self.recorder.telemetry(
                now_s, battery_v, vehicle.supervisor_info, vehicle.link_quality * 100
            )
        return None

    def _progress(self, goal: tuple[float, float, float]) -> Callable[[float, VehicleState], None]:
        """A loop check that prints the distance to the goal every second."""
        next_s = -math.inf

        def report(now_s: float, state: VehicleState) -> None:
            nonlocal next_s
            if now_s >= next_s:
                next_s = now_s + PROGRESS_PERIOD_S
                distance_m = float(np.linalg.norm(state.position_m - np.asarray(goal)))
                print(f"{now_s - self.events.origin_s:7.2f} s  {distance_m:.2f} m to the goal")

        return report

    def preflight(self, goal: tuple[float, float, float] | None) -> list[CheckResult]:
        """Run the checks (recorded in the flight log, if any)."""
        frame = self.source.latest()
        ping = self.policy.ping if isinstance(self.policy, RemotePolicy) else None
        inputs = PreflightInputs(
            telemetry=self.vehicle.telemetry(),
            telemetry_age_s=self.vehicle.telemetry_age_s,
            estimate=self.vehicle.state(),
            mocap_pose=self.mocap.latest(),
            mocap_rate_hz=self.mocap.rate_hz,
            mocap_age_s=self.mocap.age_s,
            frame=frame,
            frame_age_s=math.inf if frame is None else self.clock.now_s() - frame.stamp_s,
            frame_repeats=self.source.repeats,
            perception=None
            if ping is None
            else lambda: f"answers, model {ping()['model_sha256'][:12]}",
            goal_m=goal,
        )
        results = run_checks(self.profile, inputs)
        for result in results:
            now_s = self.clock.now_s()
            verdict, level = ("pass", "info") if result.passed else ("FAIL", "error")
            self.events.event(
                now_s, "preflight", f"{result.name}: {verdict}: {result.detail}", level
            )
            if self.recorder is not None:
                self.recorder.check(now_s, result.name, result.passed, result.detail)
        return results

    def fly(self, goal: tuple[float, float, float], training: SimProfile) -> FlightResult:
        """Arm, take off, navigate (landing at the goal, on a failsafe, at the time limit or
        on Ctrl+C)."""
        setup = self.profile.vehicle
        gc.collect()  # start-up garbage, collected before the motors run,
        gc.freeze()  # is never scanned again: a full collection stalled the stream 70 ms
        self.vehicle.arm()
        self.events.event(self.clock.now_s(), "armed", self.profile.radio.uri)
        start = self.vehicle.state().position_m
        height_m = float(start[2]) + setup.takeoff_height_m
        self.vehicle.takeoff(height_m, setup.takeoff_duration_s)
        self.events.event(
            self.clock.now_s(), "takeoff", f"to {height_m:.2f} m in {setup.takeoff_duration_s} s"
        )
        self.clock.sleep_until_s(self.clock.now_s() + setup.takeoff_duration_s + 0.5)
        interrupts = _Interrupts(self.vehicle, self.events, self.clock)
        camera = NetworkCamera(self.source, NetworkView(self.profile.camera, training.camera))
        with ThreadPoolExecutor(1, thread_name_prefix="decide") as decider:
            loop = NavigationLoop(
                self.vehicle,
                camera,
                self.clock,
                self.policy,
                dataclasses.replace(training.navigation, after_arrival="land"),
                checks=[interrupts.check, self.record_telemetry, self._progress(goal)],
                observer=self.recorder,
                decider=decider,
                plan_sink=self.vehicle.fly_plan if setup.trajectory == "upload" else None,
                fence=self.profile.geofence,
                failsafe=self.profile.failsafe,
                probes=HardwareProbes(self.mocap, self.source, self.vehicle),
                events=self.events,
            )
            switch_interval_s = sys.getswitchinterval()
            sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)  # the loop thread waits less
            try:
                with interrupts, realtime(LOOP_PRIORITY) as granted:
                    if not granted:
                        self.events.event(self.clock.now_s(), "priority", NOT_REALTIME, "warning")
                    self.navigation_started_s = self.clock.now_s()
                    result = loop.fly_to(goal)
                    if result.outcome in ("timeout", "holding"):
                        self.events.event(self.clock.now_s(), "land", "at the end of the flight")
                        loop.land()
                    return result
            finally:
                sys.setswitchinterval(switch_interval_s)


_WHAT_TO_CHECK = {
    "perception": "is perception.endpoint a running worker (python -m flight.perception_worker) "
    "and perception.model a model file?",
    "camera": "is the AI-deck on and streaming, is this computer on its Wi-Fi, and is "
    "camera.source its address?",
    "estimator": "do the mocap poses reach the Crazyflie (mocap.rigid_body tracked, Z up)?",
}
"""What to check when a start-up step fails, by step (the link's and mocap's errors say it)."""


@contextlib.contextmanager
def _stage(check: str) -> Iterator[None]:
    """Report a failure of the enclosed start-up step as the failure of ``check``, in one
    line with what to check."""
    try:
        yield
    except (StartError, CrazyflieError, MocapError, PerceptionError, CameraError, OSError) as error:
        detail = error.detail if isinstance(error, StartError) else str(error)
        hint = _WHAT_TO_CHECK.get(check)
        raise StartError(check, f"{detail}; {hint}" if hint else detail) from None


class _Interrupts:
    """Ctrl+C: the first asks the loop to land, the second stops the motors."""

    def __init__(self, vehicle: CrazyflieVehicle, events: EventLog, clock: WallClock) -> None:
        self._vehicle = vehicle
        self._events = events
        self._clock = clock
        self.count = 0

    def check(self, now_s: float, state: VehicleState) -> Outcome | None:
        return "landed" if self.count else None

    def _handle(self, *_: object) -> None:
        self.count += 1
        print("\nCtrl+C: landing" if self.count == 1 else "\nCtrl+C again: motors off", flush=True)
        if self.count > 1:
            self._vehicle.emergency_stop()
        action = "land" if self.count == 1 else "emergency stop"
        self._events.event(self._clock.now_s(), "ctrl-c", action, "warning")

    def __enter__(self) -> _Interrupts:
        self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *_: object) -> None:
        signal.signal(signal.SIGINT, self._previous)


def link_figures(flight: HardwareFlight, start_s: float) -> dict[str, float | None]:
    """Setpoint stream and mocap forwarding figures of the flight, host side (the
    setpoint figures are None when the high-level commander flew uploaded plans)."""
    stamps = np.array([t for t in flight.vehicle.setpoint_stamps_s if t >= start_s])
    delays = flight.vehicle.extpose_delays_ms
    figures: dict[str, float | None] = {
        "setpoint_rate_hz": None,
        "setpoint_gap_p99_ms": None,
        "setpoint_gap_max_ms": None,
        "mocap_rate_hz": round(flight.mocap.rate_hz, 3),
        "mocap_to_extpose_p99_ms": round(float(np.percentile(delays, 99)), 3) if delays else None,
    }
    if len(stamps) > 1:
        gaps_ms = np.diff(stamps) * 1000.0
        figures["setpoint_rate_hz"] = round((len(stamps) - 1) / (stamps[-1] - stamps[0]), 3)
        figures["setpoint_gap_p99_ms"] = round(float(np.percentile(gaps_ms, 99)), 3)
        figures["setpoint_gap_max_ms"] = round(float(gaps_ms.max()), 3)
    return figures


def _raise_priority() -> None:
    """Run at :data:`FLIGHT_NICENESS` if allowed; say so in one line if not."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, FLIGHT_NICENESS)
    except PermissionError:
        print(
            f"priority: normal (nice {FLIGHT_NICENESS} needs root or CAP_SYS_NICE; the "
            "stream may stutter beside other work)",
            flush=True,
        )


def main(argv: list[str] | None = None) -> int:
    """Fly; exit 0 on success, 1 on a failed flight or check, 2 on bad input."""
    args = parse_args(argv)
    goal = (float(args.goal[0]), float(args.goal[1]), float(args.goal[2]))
    if not all(math.isfinite(v) for v in goal):
        print("error: --goal must be three finite numbers", file=sys.stderr)
        return 2
    try:
        profile, training, model = _checked_inputs(args, goal)
    except (ConfigError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    keep_cflib_logs(args.debug)
    _raise_priority()
    started_wall_s = time.monotonic()
    try:
        flight = HardwareFlight(profile, args.policy, model)
    except StartError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    print(
        f"connected: Crazyflie {profile.radio.uri}, mocap {profile.mocap.host} "
        f"({profile.mocap.rigid_body}), camera {profile.camera.source}",
        flush=True,
    )
    with flight.stack:
        if args.log:
            metadata = flight_metadata(args.config, args.policy, model)
            flight.record(args.log, metadata, training.camera)
        results = flight.preflight(goal)
        passed = all(result.passed for result in results)
        print(format_table(results), flush=True)
        print("preflight: " + ("all passed" if passed else "FAILED, not arming"), flush=True)
        if not passed or args.dry_run:
            return 0 if passed else 1
        result = flight.fly(goal, training)
        record = _outcome_record(flight, result, args.policy, started_wall_s)
        if flight.recorder is not None:
            flight.recorder.outcome(flight.clock.now_s(), record)
    print(
        f"{'SUCCESS' if record['success'] else 'FAILURE'}: {result.outcome} in "
        f"{result.time_s:.2f} s, final distance {result.final_distance_m:.3f} m, "
        f"{result.replans} decisions, setpoints {record['setpoint_rate_hz']} Hz "
        f"(gap p99 {record['setpoint_gap_p99_ms']} ms)"
    )
    if args.json:
        write_json(args.json, record)
    return 0 if record["success"] else 1


def _checked_inputs(
    args: argparse.Namespace, goal: tuple[float, float, float]
) -> tuple[FlightProfile, SimProfile, Path | None]:
    """The flight profile, the profile the network was trained with, and the model file.

    Raises:
        ConfigError: a profile is invalid, the model file is missing, or the goal lies
            outside the geofence.
    """
    profile = load_flight_profile(args.config).with_uri(args.uri)
    training = load_sim_profile(REPO_ROOT / profile.training_profile)
    model = profile.model_path(args.model)
    if model is not None and not model.is_file():
        raise ConfigError(f"--model {model}: no such file")
    if not profile.geofence.contains(list(goal)):
        raise ConfigError(
            f"--goal {list(goal)} is outside the geofence, {profile.geofence.describe()} "
            f"({args.config})"
        )
    return profile, training, model


def _outcome_record(
    flight: HardwareFlight, result: FlightResult, policy: str, started_wall_s: float
) -> dict[str, object]:
    """The flight's outcome, with the keys of a simulated one (``sim.fly --json``)."""
    return {
        "success": result.outcome == "reached",
        "outcome": result.outcome,
        "collided": False,
        "final_distance_m": round(result.final_distance_m, 4),
        "time_s": round(result.time_s, 3),
        "path_length_m": round(result.path_length_m, 4),
        "min_clearance_m": None,
        "replans": result.replans,
        "policy": policy,
        "scene": None,
        "wall_time_s": round(time.monotonic() - started_wall_s, 3),
        "seed": None,
        **link_figures(flight, flight.navigation_started_s),
        "inside_fence": result.inside_fence,
        "events": flight.events.to_list(),
    }


if __name__ == "__main__":
    sys.exit(main())
