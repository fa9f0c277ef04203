"""The hardware flight profile (``configs/flight.yaml``, ``configs/sitl.yaml``).

Where the Crazyflie, the mocap system, the camera and the perception worker are found,
how the vehicle is set up, the geofence, and the limits of the checks before take-off.
Navigation and the network's view come from the simulation profile the network was
trained with (``training_profile``), so that the real camera's image is turned into the
image the network knows.

``configs/sitl.yaml`` points the same keys at the stand-ins ``python -m sim.sitl`` serves
on loopback, which reads them too, so the two sides always agree.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal
from urllib.parse import urlparse

from flight.camera_config import CameraConfig
from flight.config import load_config
from flight.failsafe import FailsafeConfig
from flight.geofence import Geofence
from flight.worker_keys import is_loopback

SITL_PROFILE = Path(__file__).resolve().parent.parent / "configs" / "sitl.yaml"


@dataclass(frozen=True)
class RadioConfig:
    """The Crazyflie link.

    Attributes:
        uri: cflib URI: ``radio://0/80/2M/E7E7E7E7E7``, ``usb://0`` or ``udp://HOST:PORT``.
        connect_timeout_s: one connection attempt's limit (cflib itself waits forever).
        connect_attempts: attempts before giving up.
    """

    uri: str
    connect_timeout_s: float = 4.0
    connect_attempts: int = 1

    def __post_init__(self) -> None:
        if urlparse(self.uri).scheme not in ("radio", "usb", "udp", "tcp"):
            raise ValueError(f"uri must be radio://, usb://, udp:// or tcp://, got {self.uri!r}")
        if self.connect_timeout_s <= 0 or self.connect_attempts < 1:
            raise ValueError("connect_timeout_s must be positive and connect_attempts >= 1")

    @property
    def udp_address(self) -> tuple[str, int]:
        """Host and port of a ``udp://`` URI.

        Raises:
            ValueError: not a ``udp://HOST:PORT`` URI.
        """
        return _host_port(self.uri, "udp", "radio.uri")


@dataclass(frozen=True)
class MocapConfig:
    """The motion-capture system (through libmotioncapture).

    Attributes:
        system: the libmotioncapture backend.
        host: the server's IPv4 address (libmotioncapture does not resolve names).
        port_command: the NatNet command port.
        rigid_body: the Crazyflie's rigid-body name.
    """

    system: Literal["optitrack"]
    host: str
    rigid_body: str
    port_command: int = 1510

    def __post_init__(self) -> None:
        parts = self.host.split(".")
        if len(parts) != 4 or not all(part.isdigit() and int(part) < 256 for part in parts):
            raise ValueError(f"host must be an IPv4 address such as 127.0.0.1, got {self.host!r}")
        if not 0 < self.port_command < 65536:
            raise ValueError(f"port_command must be a port number, got {self.port_command}")


SensorKind = Literal["mono", "color"]
"""The AI-deck's two camera modules: monochrome, or with a Bayer colour filter."""


@dataclass(frozen=True)
class CameraStreamConfig(CameraConfig):
    """The onboard camera: where its stream comes from, and its pinhole model and mount.

    Attributes:
        source: ``tcp://HOST:PORT`` for the AI-deck's CPX stream (its access point
            serves ``tcp://192.168.4.1:5000``), or a video device index (``0``), file or
            stream URL for ``cv2.VideoCapture`` (a UVC or analog receiver).
        horizontal_fov_deg: the pinhole's field of view at the image centre,
            ``2 atan(width / 2 fx)`` of a calibration; with barrel distortion the lens
            sees more at the edges.
        distortion: OpenCV distortion coefficients (k1, k2, p1, p2[, k3...]) of the lens.
        sensor: the AI-deck's image sensor, which says how its raw and greyscale-JPEG
            frames decode: ``mono`` (HM01B0-MNA, the AI-deck 1.1's) or ``color``
            (HM01B0-ANA, a Bayer mosaic with red at (0, 0)).
        max_frame_age_s: a frame older than this is stale (camera stalled).
    """

    width_px: int = 324
    height_px: int = 324
    source: str = "tcp://192.168.4.1:5000"
    distortion: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    sensor: SensorKind = "color"
    max_frame_age_s: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.distortion) not in (4, 5, 8):
            raise ValueError(
                f"distortion must hold 4, 5 or 8 OpenCV coefficients, got {self.distortion}"
            )

    @property
    def is_aideck(self) -> bool:
        """Whether the source is an AI-deck CPX stream."""
        return self.source.startswith("tcp://")

    @property
    def tcp_address(self) -> tuple[str, int]:
        """Host and port of a ``tcp://`` source.

        Raises:
            ValueError: not a ``tcp://HOST:PORT`` source.
        """
        return _host_port(self.source, "tcp", "camera.source")


@dataclass(frozen=True)
class VehicleSetup:
    """How the Crazyflie is set up and flown.

    Attributes:
        controller: the onboard controller (``stabilizer.controller``).
        firmware_params: firmware parameters written after the controller at every
            connect, by ``group.name`` (such as ``ctrlMel.mass``); the link refuses a
            name the vehicle's parameter table does not have.
        trajectory: ``upload`` (each plan, with its landing tail, sent to the high-level
            commander as Poly4D pieces: a lost link ends in the vehicle landing by itself)
            or ``stream`` (full-state setpoints at the loop's rate, the emergency-stop
            watchdog armed: a lost link stops the motors within a second).
        takeoff_height_m: height of the take-off before navigation starts.
        takeoff_duration_s: its duration.
        estimator_converged_m2: the Kalman position variances must all stay below this
            (their spread over 10 samples too) for the estimator to count as converged.
        estimator_timeout_s: how long to wait for that after the reset.
    """

    controller: Literal["pid", "mellinger", "indi", "brescianini"] = "mellinger"
    firmware_params: dict[str, float] = field(default_factory=dict)
    trajectory: Literal["stream", "upload"] = "upload"
    takeoff_height_m: float = 1.0
    takeoff_duration_s: float = 2.5
    estimator_converged_m2: float = 1e-3
    estimator_timeout_s: float = 10.0

    def __post_init__(self) -> None:
        if not 0.2 <= self.takeoff_height_m <= 3.0:
            raise ValueError(f"takeoff_height_m must be in [0.2, 3], got {self.takeoff_height_m}")
        if self.takeoff_duration_s <= 0 or self.estimator_timeout_s <= 0:
            raise ValueError("takeoff_duration_s and estimator_timeout_s must be positive")
        for name in self.firmware_params:
            group, _, key = name.partition(".")
            if not group or not key or "." in key:
                raise ValueError(f"firmware_params: {name!r} is not a group.name parameter")


@dataclass(frozen=True)
class PerceptionWorkerConfig:
    """Where the network runs: a process of its own behind ZeroMQ.

    Attributes:
        endpoint: ``spawn`` (start one on this machine) or ``tcp://HOST:PORT`` of a
            running ``python -m flight.perception_worker``.
        timeout_s: one request's limit.
        model: the model file (default: the shipped one).
        keys: the folder of CURVE keys (``python -m flight.perception_worker --make-keys``)
            of a worker on another machine; needed for any endpoint beyond loopback.
    """

    endpoint: str = "spawn"
    timeout_s: float = 0.5
    model: str | None = None
    keys: str | None = None

    def __post_init__(self) -> None:
        if self.endpoint != "spawn" and not self.endpoint.startswith("tcp://"):
            raise ValueError(f"endpoint must be spawn or tcp://HOST:PORT, got {self.endpoint!r}")
        if self.endpoint != "spawn" and not is_loopback(self.endpoint) and self.keys is None:
            raise ValueError(
                f"endpoint {self.endpoint} is beyond this machine: name the worker's key folder "
                "in keys (made by python -m flight.perception_worker --make-keys DIR)"
            )
        if self.timeout_s <= 0:
            raise ValueError(f"timeout_s must be positive, got {self.timeout_s}")


@dataclass(frozen=True)
class PreflightLimits:
    """Limits of the checks before take-off.

    Attributes:
        battery_min_v: the resting battery voltage must be above this.
        mocap_min_rate_hz: the rigid body's frames must arrive at least this often.
        estimate_agreement_m: the onboard estimate must agree with mocap within this.
        max_tilt_deg: the vehicle must stand level within this.
        min_link_quality: the share of radio packets acknowledged must be at least this.
    """

    battery_min_v: float = 3.8
    mocap_min_rate_hz: float = 90.0
    estimate_agreement_m: float = 0.05
    max_tilt_deg: float = 10.0
    min_link_quality: float = 0.9


@dataclass(frozen=True)
class FlightProfile:
    """Settings of a flight on hardware (or on the ``sim.sitl`` stand-ins)."""

    radio: RadioConfig
    mocap: MocapConfig
    camera: CameraStreamConfig
    geofence: Geofence
    vehicle: VehicleSetup = field(default_factory=VehicleSetup)
    perception: PerceptionWorkerConfig = field(default_factory=PerceptionWorkerConfig)
    preflight: PreflightLimits = field(default_factory=PreflightLimits)
    failsafe: FailsafeConfig = field(default_factory=FailsafeConfig)
    training_profile: str = "configs/sim.yaml"
    """The simulation profile the network was trained with: navigation and its view."""

    def with_uri(self, uri: str | None) -> FlightProfile:
        """The profile with another radio URI (``--uri``), or itself for None."""
        if uri is None:
            return self
        return dataclasses.replace(self, radio=dataclasses.replace(self.radio, uri=uri))

    def model_path(self, override: Path | None) -> Path | None:
        """The model file: ``override`` (``--model``), ``perception.model`` or None (the
        shipped one)."""
        if override is not None:
            return override
        return None if self.perception.model is None else Path(self.perception.model)


def _host_port(uri: str, scheme: str, key: str) -> tuple[str, int]:
    parsed = urlparse(uri)
    if parsed.scheme != scheme or parsed.hostname is None or parsed.port is None:
        raise ValueError(f"{key} must be {scheme}://HOST:PORT here, got {uri!r}")
    return parsed.hostname, parsed.port


def load_flight_profile(path: str | Path = SITL_PROFILE) -> FlightProfile:
    """Load and validate a flight profile.

    Raises:
        ConfigError: the file is invalid; the message names the file and key.
    """
    return load_config(path, FlightProfile)
