"""``python -m sim.sitl``: a simulated Crazyflie, OptiTrack and AI-deck on loopback.

The PyBullet world runs in real time and serves, where the flight profile (``--config``,
default ``configs/sitl.yaml``) says the hardware is:

  radio    udp://127.0.0.1:19850 (radio.uri): the Crazyflie, for unmodified cflib
  mocap    127.0.0.1:1510 (mocap.host, mocap.port_command), frames to port 1511: NatNet
           3.0 for libmotioncapture's optitrack backend, rigid body mocap.rigid_body
  camera   tcp://127.0.0.1:5000 (camera.source): the AI-deck's CPX image stream
  bus      tcp://127.0.0.1:19870 (--bus-port): the stand-ins' truth and faults (ZeroMQ)
  control  tcp://127.0.0.1:19871 (--control-port): requests, see sim.sitl.bus
  frames   tcp://127.0.0.1:19872 (--frames-port): each mocap frame's send time, matched
           against the extpose packets that forward it (``link-stats``)

The OptiTrack and AI-deck stand-ins run in their own processes. The vehicle starts on
the floor at --start, disarmed, motors off. It prints one "sim.sitl ready" line when
every port is open, and stops cleanly on Ctrl+C, SIGTERM or a shutdown request.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import zmq

from flight.cli import ArgumentParser
from flight.config import ConfigError
from flight.faults import Fault, FaultError, FaultSchedule, describe_faults, parse_fault
from flight.hardware_profile import SITL_PROFILE, FlightProfile, load_flight_profile
from flight.sim_profile import DEFAULT_PROFILE, load_sim_profile
from sim.scene_files import load_scene
from sim.sitl.aideck import CameraSettings
from sim.sitl.bus import ControlClient
from sim.sitl.natnet import MocapSettings
from sim.sitl.processes import run_camera, run_mocap
from sim.sitl.simulator import Endpoints, SitlWorld

JOIN_TIMEOUT_S = 5.0
GIL_SWITCH_INTERVAL_S = 0.0005


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = ArgumentParser(
        prog="python -m sim.sitl",
        description=__doc__,
        epilog="faults (--fault, repeatable; also at run time through the control socket):\n"
        + describe_faults(),
    )
    parser.add_argument("--config", type=Path, default=SITL_PROFILE, help="flight profile YAML")
    parser.add_argument("--scene", default="lab", help="scene name or YAML path")
    parser.add_argument(
        "--start",
        nargs=2,
        type=float,
        default=(0.0, 0.0),
        metavar=("X", "Y"),
        help="where the vehicle stands on the floor, world frame, metres",
    )
    parser.add_argument("--yaw", type=float, default=0.0, help="start heading, degrees")
    parser.add_argument("--seed", type=int, default=0, help="seed of the noise and the drift")
    parser.add_argument("--profile", type=Path, default=DEFAULT_PROFILE, help="vehicle and physics")
    parser.add_argument(
        "--bus-port", type=int, default=19870, help="TCP port of the state bus (ZeroMQ)"
    )
    parser.add_argument(
        "--control-port", type=int, default=19871, help="TCP port of the control socket (ZeroMQ)"
    )
    parser.add_argument(
        "--frames-port", type=int, default=19872, help="mocap send times, for the link figures"
    )
    parser.add_argument(
        "--auto-arm", action="store_true", help="arm by itself (firmware without required arming)"
    )
    parser.add_argument("--mocap-rate-hz", type=float, default=120.0, help="mocap frame rate")
    parser.add_argument(
        "--mocap-noise-mm", type=float, default=0.3, help="mocap position noise (std, mm)"
    )
    parser.add_argument(
        "--mocap-latency-ms", type=float, default=4.0, help="mocap frame latency (ms)"
    )
    parser.add_argument(
        "--mocap-dropout-percent", type=float, default=0.0, help="mocap frames lost (%%)"
    )
    parser.add_argument(
        "--mocap-up-axis", choices=("z", "y"), default="z", help="the mocap's up axis (Motive: y)"
    )
    parser.add_argument("--camera-rate-hz", type=float, default=10.0, help="AI-deck frame rate")
    parser.add_argument(
        "--camera-format", choices=("jpeg", "raw"), default="jpeg", help="AI-deck frame encoding"
    )
    parser.add_argument(
        "--camera-model",
        choices=("aideck", "render"),
        default="aideck",
        help="the images: the AI-deck's own frames from its image model with the profile's "
        "lens and sensor (sim.aideck_sensor), or the pinhole render with noise (colour JPEG or "
        "Bayer raw)",
    )
    parser.add_argument(
        "--jpeg-quality",
        type=int,
        help="AI-deck JPEG quality, 1-100 (default 80; aideck: 50, the deck's encoder's)",
    )
    parser.add_argument(
        "--camera-noise",
        type=float,
        help="noise, grey levels (std; default 2; aideck: its read noise at unit gain, 1)",
    )
    parser.add_argument(
        "--reboot-on-disconnect",
        action="store_true",
        help="power-cycle the simulated Crazyflie whenever its link closes with the motors off "
        "(so every rehearsal starts unlocked)",
    )
    parser.add_argument(
        "--power-cycle",
        action="store_true",
        help="power-cycle the Crazyflie of the sim.sitl already running (on --control-port) "
        "and exit",
    )
    parser.add_argument(
        "--flow-deck",
        action="store_true",
        help="attach a Flow deck v2 (height from its ranger, a drifting x and y from its flow): "
        "the positioning deck the PC client's command-based flight asks for",
    )
    parser.add_argument("--no-mocap", action="store_true", help="serve no OptiTrack stand-in")
    parser.add_argument("--no-camera", action="store_true", help="serve no AI-deck stand-in")
    parser.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="SPEC",
        help="inject a fault, KIND[:key=value,...] (flight.faults; repeatable); its at counts "
        "from the first setpoint or plan after the take-off",
    )
    return parser.parse_args(argv)


def _check_numbers(args: argparse.Namespace) -> None:
    positive = {
        "--mocap-rate-hz": args.mocap_rate_hz,
        "--camera-rate-hz": args.camera_rate_hz,
    }
    for flag, value in positive.items():
        if not 0.0 < value <= 1000.0:
            raise ValueError(f"{flag} must be in (0, 1000], got {value}")
    for flag, value in {
        "--mocap-noise-mm": args.mocap_noise_mm,
        "--mocap-latency-ms": args.mocap_latency_ms,
        "--camera-noise": args.camera_noise,
    }.items():
        if value is not None and not 0.0 <= value <= 1000.0:
            raise ValueError(f"{flag} must be in [0, 1000], got {value}")
    if not 0.0 <= args.mocap_dropout_percent <= 100.0:
        raise ValueError(
            f"--mocap-dropout-percent must be in [0, 100], got {args.mocap_dropout_percent}"
        )
    if args.jpeg_quality is not None and not 1 <= args.jpeg_quality <= 100:
        raise ValueError(f"--jpeg-quality must be in [1, 100], got {args.jpeg_quality}")
    ports = {
        "--bus-port": args.bus_port,
        "--control-port": args.control_port,
        "--frames-port": args.frames_port,
    }
    for flag, port in ports.items():
        if not 0 < port < 65536:
            raise ValueError(f"{flag} must be a port number, got {port}")


def _stand_ins(
    args: argparse.Namespace, profile: FlightProfile, bus: str, faults: list[Fault]
) -> list[tuple[str, Callable[..., None], tuple[Any, ...]]]:
    stand_ins: list[tuple[str, Callable[..., None], tuple[Any, ...]]] = []
    if not args.no_mocap:
        mocap = MocapSettings(
            host=profile.mocap.host,
            port_command=profile.mocap.port_command,
            rigid_body=profile.mocap.rigid_body,
            rate_hz=args.mocap_rate_hz,
            noise_m=args.mocap_noise_mm / 1000.0,
            noise_rad=args.mocap_noise_mm / 1000.0 / 0.15,  # markers 0.15 m apart
            latency_s=args.mocap_latency_ms / 1000.0,
            dropout_percent=args.mocap_dropout_percent,
            up_axis=args.mocap_up_axis,
            seed=args.seed,
            frames_endpoint=f"tcp://127.0.0.1:{args.frames_port}",
        )
        stand_ins.append(
            ("mocap", run_mocap, (mocap, bus, [f for f in faults if f.target == "mocap"]))
        )
    if not args.no_camera:
        host, port = profile.camera.tcp_address
        deck = args.camera_model == "aideck"
        camera = CameraSettings(
            host,
            port,
            profile.camera,
            args.camera_rate_hz,
            args.camera_format,
            args.jpeg_quality or (50 if deck else 80),
            args.camera_noise if args.camera_noise is not None else (1.0 if deck else 2.0),
            args.seed,
            args.camera_model,
        )
        camera_faults = [f for f in faults if f.target == "camera"]
        stand_ins.append(("camera", run_camera, (camera, str(args.scene), bus, camera_faults)))
    return stand_ins


def _power_cycle(control: str) -> int:
    """Ask a running sim.sitl to power-cycle its Crazyflie; exit 1 if none answers."""
    try:
        ControlClient(control, timeout_s=2.0).request("reboot")
    except TimeoutError:
        print(
            f"error: no sim.sitl answered on {control} (is one running, with this --control-port?)",
            file=sys.stderr,
        )
        return 1
    print(f"the simulated Crazyflie on {control} was power-cycled")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Serve until stopped; exit 2 on bad input, 1 if a stand-in fails to start."""
    args = parse_args(argv)
    if args.power_cycle:
        return _power_cycle(f"tcp://127.0.0.1:{args.control_port}")
    try:
        _check_numbers(args)
        profile = load_flight_profile(args.config)
        host, radio_port = profile.radio.udp_address
        sim_profile = load_sim_profile(args.profile)
        scene = load_scene(args.scene)
        faults = [parse_fault(spec) for spec in args.fault]
        for fault in faults:
            if fault.target == "policy":
                raise FaultError(
                    f"--fault {fault.kind}: the perception worker injects it "
                    "(python -m flight.perception_worker --fault ...)"
                )
    except (ConfigError, FaultError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    bus = f"tcp://127.0.0.1:{args.bus_port}"
    endpoints = Endpoints(
        host,
        radio_port,
        bus,
        f"tcp://127.0.0.1:{args.control_port}",
        f"tcp://127.0.0.1:{args.frames_port}",
    )
    shutdown = threading.Event()
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)  # the radio answers without waiting for physics
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: shutdown.set())
    try:
        world = SitlWorld(
            sim_profile,
            scene,
            (args.start[0], args.start[1]),
            args.yaw * 3.141592653589793 / 180.0,
            endpoints,
            FaultSchedule([f for f in faults if f.target in ("radio", "vehicle")]),
            args.seed,
            require_arming=not args.auto_arm,
            flow_deck=args.flow_deck,
            reboot_on_disconnect=args.reboot_on_disconnect,
        )
    except (OSError, ValueError, zmq.ZMQError) as error:
        print(f"error: could not start the simulated Crazyflie: {error}", file=sys.stderr)
        return 1
    context = multiprocessing.get_context("spawn")
    stop = context.Event()
    children = []
    try:
        for name, target, target_args in _stand_ins(args, profile, bus, faults):
            ready = context.Event()
            child = context.Process(
                target=target, args=(*target_args, stop, ready, os.getpid()), name=name, daemon=True
            )
            child.start()
            children.append((name, child, ready))
        for name, child, ready in children:
            while not ready.wait(0.2):
                if child.exitcode is not None or shutdown.is_set():
                    print(f"error: the {name} stand-in did not start", file=sys.stderr)
                    return 1
        world.start()
        print(
            f"sim.sitl ready: radio {profile.radio.uri}, "
            + (
                ""
                if args.no_mocap
                else f"mocap {profile.mocap.host}:{profile.mocap.port_command} "
                f"(rigid body {profile.mocap.rigid_body}), "
            )
            + ("" if args.no_camera else f"camera {profile.camera.source} ({args.camera_format}), ")
            + f"control {endpoints.control}, scene {scene.name}",
            flush=True,
        )
        world.serve_control(shutdown)
        if world.failure is not None:
            print(f"error: the simulation stopped:\n{world.failure}", file=sys.stderr)
            return 1
    finally:
        stop.set()
        for _, child, _ in children:
            child.join(JOIN_TIMEOUT_S)
            if child.is_alive():
                child.terminate()
                child.join(JOIN_TIMEOUT_S)
        world.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
