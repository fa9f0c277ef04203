"""On a real Crazyflie in a mocap room: set CF_NAV_HARDWARE_URI (and CF_NAV_HARDWARE_CONFIG
for a profile other than configs/flight.yaml) to run these; nothing here arms the vehicle."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

URI = os.environ.get("CF_NAV_HARDWARE_URI")
CONFIG = os.environ.get("CF_NAV_HARDWARE_CONFIG", "configs/flight.yaml")
ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(not URI, reason="no Crazyflie: set CF_NAV_HARDWARE_URI")


def test_connects_and_reads_telemetry() -> None:
    from flight.crazyflie import CrazyflieVehicle
    from flight.hardware_profile import load_flight_profile
    from flight.pacing import WallClock

    profile = load_flight_profile(ROOT / CONFIG)
    radio = profile.radio.__class__(URI or "", profile.radio.connect_timeout_s, 3)
    vehicle = CrazyflieVehicle(radio, profile.vehicle, WallClock().now_s)
    vehicle.connect()
    try:
        import time

        time.sleep(1.0)
        telemetry = vehicle.telemetry()
        assert 3.0 < telemetry.battery_v < 4.3 and not telemetry.armed
    finally:
        vehicle.close()


def test_dry_run_passes_every_check_before_take_off() -> None:
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "flight.fly",
            "--config",
            CONFIG,
            "--uri",
            URI or "",
            "--dry-run",
            "--goal",
            "1",
            "0",
            "1",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "all passed" in result.stdout
