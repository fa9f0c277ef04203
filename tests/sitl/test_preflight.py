"""``python -m tools.preflight`` against the stand-ins: it passes, and it fails naming the
check for each problem, with nothing sent to the vehicle beyond reads and set-up."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from sim.sitl.bus import ControlClient
from sim.sitl.firmware import SUPERVISOR_BITS
from sim.sitl.launch import ROOT

PROFILE = ROOT / "configs" / "sitl.yaml"
ARMED = 1 << SUPERVISOR_BITS.index("is_armed")


def preflight(*args: str, config: Path = PROFILE) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "tools.preflight", "--config", str(config), *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


def failed(result: subprocess.CompletedProcess[str]) -> list[str]:
    rows = [line.split() for line in result.stdout.splitlines() if "  FAIL  " in line]
    return [" ".join(row[: row.index("FAIL")]) for row in rows]


def nothing_flown(control: ControlClient) -> bool:
    status = control.request("status")
    return (
        control.request("link-stats")["setpoints"] == 0
        and not status["supervisor_info"] & ARMED
        and status["commander"] == "idle"  # not locked either: no e-stop watchdog started
    )


def test_every_check_passes_with_the_shipped_model(control: ControlClient) -> None:
    result = preflight("--goal", "2", "1", "1")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "preflight: all passed" in result.stdout and "perception" in result.stdout
    assert nothing_flown(control)


@pytest.mark.parametrize(
    ("fault", "args", "check"),
    [
        (None, ["--goal", "9", "1", "1"], "goal in fence"),
        ("battery-low:volts=0.5", [], "battery"),
        ("camera-freeze:ms=30000", [], "camera"),
    ],
)
def test_a_problem_fails_its_check(
    control: ControlClient, fault: str | None, args: list[str], check: str
) -> None:
    if fault is not None:
        control.request("fault", spec=fault)
        time.sleep(0.5)
    result = preflight("--policy", "direct", *args)
    assert result.returncode == 1, result.stdout + result.stderr
    assert failed(result) == [check], result.stdout
    assert f"FAILED: {check}" in result.stdout
    assert nothing_flown(control)


def test_a_missing_rigid_body_fails_the_mocap_check(control: ControlClient, tmp_path: Path) -> None:
    config = tmp_path / "other-body.yaml"
    config.write_text(PROFILE.read_text().replace("rigid_body: cf1", "rigid_body: cf9"))
    result = preflight("--policy", "direct", config=config)
    assert result.returncode == 1 and failed(result) == ["mocap"], result.stdout
    assert "no pose of rigid body 'cf9'" in result.stdout
    assert nothing_flown(control)


def test_a_missing_or_corrupt_model_fails_the_model_check(
    control: ControlClient, tmp_path: Path
) -> None:
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"\x00" * 128)
    for model in (tmp_path / "missing.pt", corrupt):
        result = preflight("--model", str(model))
        assert result.returncode == 1 and failed(result) == ["model"], result.stdout
        assert model.name in result.stdout
    assert nothing_flown(control)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("rigid_body: cf1", "rigid_body: cf1\n  markers: 5"), "unknown key 'mocap.markers'"),
        (("port_command: 1510", "port_command: fast"), "mocap.port_command' must be an integer"),
        (("  rigid_body: cf1\n", ""), "missing key 'mocap.rigid_body'"),
    ],
)
def test_a_malformed_profile_fails_the_config_check(
    tmp_path: Path, edit: tuple[str, str], message: str
) -> None:
    config = tmp_path / "bad.yaml"
    text = PROFILE.read_text()
    assert edit[0] in text
    config.write_text(text.replace(*edit))
    result = preflight(config=config)
    assert result.returncode == 1 and failed(result) == ["config"], result.stdout
    assert message in result.stdout and "bad.yaml" in result.stdout


@pytest.mark.parametrize(
    ("edit", "part", "key"),
    [
        (("port_command: 1510", "port_command: 1599"), "mocap", "mocap.host"),
        (("tcp://127.0.0.1:5000", "tcp://127.0.0.1:5099"), "camera", "camera.source"),
        (("udp://127.0.0.1:19850", "udp://127.0.0.1:19899"), "link", "radio.uri"),
        (("udp://127.0.0.1:19850", "radio://0/80/2M/E7E7E7E7E7"), "link", "Crazyradio"),
    ],
)
def test_a_missing_part_fails_in_one_line_naming_it_and_what_to_check(
    control: ControlClient, tmp_path: Path, edit: tuple[str, str], part: str, key: str
) -> None:
    config = tmp_path / "missing.yaml"
    text = PROFILE.read_text()
    assert edit[0] in text
    config.write_text(text.replace(*edit))
    started_s = time.monotonic()
    command = ["flight.fly", "--config", str(config), "--goal", "1", "0", "1", "--policy", "direct"]
    result = subprocess.run(
        [sys.executable, "-m", *command],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    elapsed_s = time.monotonic() - started_s
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert result.returncode == 1 and len(errors) == 1, result.stderr
    assert errors[0].startswith(f"error: {part}: ") and key in errors[0], errors
    assert "Traceback" not in result.stdout + result.stderr
    assert elapsed_s < 20.0  # it gives up; it does not hang on the missing part
    assert nothing_flown(control)
