"""The simulated-flight profile (``configs/sim.yaml``): vehicle, physics, camera, loop."""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, get_args

from flight.camera_config import CameraConfig
from flight.config import load_config
from flight.failsafe import FailsafeConfig
from flight.loop import NavigationConfig
from planning.expert_config import ExpertConfig

CameraModel = Literal[
    "ideal",
    "aideck-mono",
    "aideck-color",
    "aideck-mono-full",
    "aideck-color-full",
    "aideck-mono-half",
    "aideck-color-half",
]
CAMERA_MODELS: tuple[CameraModel, ...] = get_args(CameraModel)

DEFAULT_PROFILE = Path(__file__).resolve().parent.parent / "configs" / "sim.yaml"


@dataclass(frozen=True)
class SimProfile:
    """Settings of a simulated flight.

    Attributes:
        vehicle: vehicle name (``configs/vehicles/NAME.yaml``) or path.
        physics_hz: physics rate; it must divide the firmware's 1 kHz stabilizer loop.
        controller: the onboard controller the in-process simulation flies (the SITL
            flies the one its link selects, as the vehicle does).
        camera: the onboard camera.
        navigation: the navigation loop; its view cone must fit inside the camera's view.
        direct_max_step_m: how far ahead the ``direct`` policy places its waypoint.
        expert: the privileged expert's settings.
        failsafe: the in-flight monitor's action for each case (``flight.failsafe``).
        geofence_margin_m: a scene without a ``geofence`` of its own is fenced this far
            inside its walls, floor and ceiling, and waypoints stay this much further in.
        camera_model: what the camera's images are made as: ``ideal`` (the pinhole render
            itself) or the AI-deck's frame seen through the network's view as
            ``flight.fly`` sees a real one (``sim.aideck_sensor``): ``aideck-mono`` or
            ``aideck-color`` (the sensor), as the stock streamer's 324 x 244 window, or
            with ``-full`` (the whole 324 x 324 array) or ``-half`` (the whole array
            binned to 162 x 162).
        trajectory: how each plan reaches the vehicle: ``stream`` (full-state setpoints at
            the loop's rate; the shipped data and reports were made so) or ``upload`` (to
            the high-level commander, which flies it onboard: ``flight.fly``'s default,
            the safest end to a lost link, ``docs/link-loss.md``).
    """

    vehicle: str
    camera: CameraConfig
    navigation: NavigationConfig
    physics_hz: float = 500.0
    controller: Literal["pid", "mellinger"] = "mellinger"
    direct_max_step_m: float = 1.0
    expert: ExpertConfig = field(default_factory=ExpertConfig)
    failsafe: FailsafeConfig = field(default_factory=FailsafeConfig)
    geofence_margin_m: float = 0.1
    trajectory: Literal["stream", "upload"] = "stream"
    camera_model: CameraModel = "ideal"

    def __post_init__(self) -> None:
        cone = self.navigation.view_cone
        if cone.horizontal_fov_deg > self.camera.horizontal_fov_deg + 1e-9:
            raise ValueError(
                f"navigation.view_cone.horizontal_fov_deg ({cone.horizontal_fov_deg}) must not "
                f"exceed camera.horizontal_fov_deg ({self.camera.horizontal_fov_deg})"
            )
        if cone.vertical_fov_deg > self.camera.vertical_fov_deg + 1e-9:
            raise ValueError(
                f"navigation.view_cone.vertical_fov_deg ({cone.vertical_fov_deg}) must not "
                f"exceed the camera's vertical field of view ({self.camera.vertical_fov_deg:.1f})"
            )
        if abs(cone.camera_pitch_deg - self.camera.pitch_deg) > 1e-9:
            raise ValueError(
                "navigation.view_cone.camera_pitch_deg must equal camera.pitch_deg "
                f"({cone.camera_pitch_deg} != {self.camera.pitch_deg})"
            )
        if self.physics_hz < 100.0 or (1000.0 / self.physics_hz) % 1.0:
            raise ValueError(
                f"physics_hz must be at least 100 and divide the firmware's 1000 Hz loop "
                f"(100, 125, 200, 250, 500 or 1000), got {self.physics_hz}"
            )


def load_sim_profile(path: str | Path = DEFAULT_PROFILE) -> SimProfile:
    """Load and validate a simulated-flight profile.

    Raises:
        ConfigError: the file is invalid; the message names the file and key.
    """
    return load_config(path, SimProfile)


def add_camera_argument(parser: argparse.ArgumentParser, several: bool = False) -> None:
    """``--camera MODEL`` (``several``: ``--camera MODEL [MODEL ...]``): the camera model
    to fly with instead of the profile's."""
    parser.add_argument(
        "--camera",
        choices=CAMERA_MODELS,
        nargs="+" if several else None,
        help="the camera's image model (default: the profile's camera_model): the ideal "
        "pinhole, or the AI-deck's monochrome or colour frame as flight.fly receives it"
        + (" (several: each flight draws one)" if several else ""),
    )


def with_camera(profile: SimProfile, camera_model: CameraModel | None) -> SimProfile:
    """``profile`` with its camera model replaced by ``camera_model`` (None: kept)."""
    if camera_model is None:
        return profile
    return dataclasses.replace(profile, camera_model=camera_model)
