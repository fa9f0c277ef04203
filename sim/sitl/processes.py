"""The entry points of the stand-ins' own processes (importable, as ``spawn`` needs)."""

from __future__ import annotations

import os
import signal
from collections.abc import Callable
from multiprocessing.synchronize import Event

from flight.faults import Fault, FaultSchedule
from sim.scene_files import load_scene
from sim.sitl.aideck import AiDeckStreamer, CameraSettings
from sim.sitl.natnet import MocapSettings, NatNetServer


def _serve_until_stopped(
    serve: Callable[[Callable[[], bool]], None], stop: Event, ready: Event, parent: int
) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops us
    ready.set()
    serve(lambda: stop.is_set() or os.getppid() != parent)


def run_mocap(
    settings: MocapSettings, bus: str, faults: list[Fault], stop: Event, ready: Event, parent: int
) -> None:
    """The OptiTrack stand-in's process."""
    server = NatNetServer(settings, bus, FaultSchedule(faults))
    _serve_until_stopped(server.serve, stop, ready, parent)


def run_camera(
    settings: CameraSettings,
    scene: str,
    bus: str,
    faults: list[Fault],
    stop: Event,
    ready: Event,
    parent: int,
) -> None:
    """The AI-deck stand-in's process."""
    streamer = AiDeckStreamer(settings, load_scene(scene), bus, FaultSchedule(faults))
    _serve_until_stopped(streamer.serve, stop, ready, parent)
