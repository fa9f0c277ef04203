"""The hardware flight profile (``configs/flight.yaml``, ``configs/sitl.yaml``): where the
Crazyflie, the mocap system and the camera are found.

``configs/sitl.yaml`` points the same keys at the stand-ins ``python -m sim.sitl`` serves
on loopback, which reads them too, so the two sides always agree.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal
from urllib.parse import urlparse

from flight.camera_config import CameraConfig
from flight.config import load_config

SITL_PROFILE = Path(__file__).resolve().parent.parent / "configs" / "sitl.yaml"


@dataclass(frozen=True)
class RadioConfig:
    """The Crazyflie link.

    Attributes:
        uri: cflib URI: ``radio://0/80/2M/E7E7E7E7E7``, ``usb://0`` or ``udp://HOST:PORT``.
    """

    uri: str

    def __post_init__(self) -> None:
        if urlparse(self.uri).scheme not in ("radio", "usb", "udp", "tcp"):
            raise ValueError(f"uri must be radio://, usb://, udp:// or tcp://, got {self.uri!r}")

    @property
    def udp_address(self) -> tuple[str, int]:
        """Host and port of a ``udp://`` URI.

        Raises:
            ValueError: not a ``udp://HOST:PORT`` URI.
        """
        parsed = urlparse(self.uri)
        if parsed.scheme != "udp" or parsed.hostname is None or parsed.port is None:
            raise ValueError(f"radio.uri must be udp://HOST:PORT here, got {self.uri!r}")
        return parsed.hostname, parsed.port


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


@dataclass(frozen=True)
class CameraStreamConfig(CameraConfig):
    """The onboard camera: where its stream comes from, and its pinhole model and mount.

    Attributes:
        source: ``tcp://HOST:PORT`` for the AI-deck's CPX stream (its access point
            serves ``tcp://192.168.4.1:5000``).
    """

    width_px: int = 324
    height_px: int = 324
    source: str = "tcp://192.168.4.1:5000"

    @property
    def tcp_address(self) -> tuple[str, int]:
        """Host and port of a ``tcp://`` source.

        Raises:
            ValueError: not a ``tcp://HOST:PORT`` source.
        """
        parsed = urlparse(self.source)
        if parsed.scheme != "tcp" or parsed.hostname is None or parsed.port is None:
            raise ValueError(f"camera.source must be tcp://HOST:PORT here, got {self.source!r}")
        return parsed.hostname, parsed.port


@dataclass(frozen=True)
class FlightProfile:
    """Settings of a flight on hardware (or on the ``sim.sitl`` stand-ins)."""

    radio: RadioConfig
    mocap: MocapConfig
    camera: CameraStreamConfig


def load_flight_profile(path: str | Path = SITL_PROFILE) -> FlightProfile:
    """Load and validate a flight profile.

    Raises:
        ConfigError: the file is invalid; the message names the file and key.
    """
    return load_config(path, FlightProfile)
