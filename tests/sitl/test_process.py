"""``python -m sim.sitl`` as a process: bad input, and a clean shutdown with nothing left over."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sim.sitl.bus import ControlClient
from sim.sitl.launch import ROOT, SitlProcess

PORTS = {
    "radio": 19855,
    "mocap": 15510,
    "camera": 15000,
    "bus": 19880,
    "control": 19881,
    "frames": 19882,
}


ALTERNATE_PORTS = ["--bus-port", "19890", "--control-port", "19891", "--frames-port", "19892"]


def write_profile(folder: Path) -> Path:
    path = folder / "sitl.yaml"
    path.write_text(
        "version: 1\n"
        f"radio: {{uri: 'udp://127.0.0.1:{PORTS['radio']}'}}\n"
        "mocap: {system: optitrack, host: 127.0.0.1, "
        f"port_command: {PORTS['mocap']}, rigid_body: cf2}}\n"
        f"camera: {{source: 'tcp://127.0.0.1:{PORTS['camera']}', width_px: 64, height_px: 48}}\n"
        "geofence: {min_m: [-1, -1, 0], max_m: [1, 1, 2]}\n"
    )
    return path


def children_of(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True)
    return [int(word) for word in out.stdout.split()]


def bindable(kind: int, port: int) -> bool:
    with socket.socket(socket.AF_INET, kind) as probe:
        try:
            probe.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def test_stops_cleanly_on_ctrl_c_leaving_no_process_or_port(tmp_path: Path) -> None:
    profile = write_profile(tmp_path)
    args = ["--config", str(profile), "--bus-port", str(PORTS["bus"])]
    args += ["--control-port", str(PORTS["control"]), "--frames-port", str(PORTS["frames"])]
    process = SitlProcess(tmp_path / "log", *args)
    assert "udp://127.0.0.1:19855" in process.ready_line and "rigid body cf2" in process.ready_line
    stand_ins = children_of(process.process.pid)
    assert len(stand_ins) >= 2  # the OptiTrack and AI-deck processes
    status = ControlClient(f"tcp://127.0.0.1:{PORTS['control']}").request("status")
    assert status["motors_running"] is False
    assert process.stop() == 0
    deadline = time.monotonic() + 3.0  # multiprocessing's resource tracker exits just after
    while [
        pid for pid in stand_ins if Path(f"/proc/{pid}").exists()
    ] and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [pid for pid in stand_ins if Path(f"/proc/{pid}").exists()]
    assert bindable(socket.SOCK_DGRAM, PORTS["radio"])
    assert bindable(socket.SOCK_DGRAM, PORTS["mocap"])
    for name in ("camera", "bus", "control", "frames"):
        assert bindable(socket.SOCK_STREAM, PORTS[name]), name


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--fault", "mocap-explode"], "unknown fault 'mocap-explode' (allowed: mocap-dropout"),
        (["--fault", "radio-loss:percent=150"], "percent must be at most 100"),
        (["--fault", "camera-freeze:ms=abc"], "ms must be a number, got 'abc'"),
        (["--scene", "no_such_scene"], "no_such_scene"),
        (["--mocap-rate-hz", "0"], "--mocap-rate-hz must be in (0, 1000]"),
        (["--start", "1.0", "-0.9"], "inside an obstacle of lab"),
    ],
)
def test_bad_input_is_one_line_and_a_non_zero_exit(args: list[str], message: str) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "sim.sitl", *args, *ALTERNATE_PORTS],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode in (1, 2)
    assert message in result.stderr
    assert "Traceback" not in result.stderr


def test_a_locked_crazyflie_is_power_cycled_from_the_command_line_or_when_its_link_closes(
    tmp_path: Path,
) -> None:
    import cflib.crtp
    from cflib.crazyflie import Crazyflie
    from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

    ports = ["--bus-port", str(PORTS["bus"]), "--control-port", str(PORTS["control"])]
    ports += ["--frames-port", str(PORTS["frames"])]
    sitl = SitlProcess(
        tmp_path / "sitl.log",
        "--config",
        str(write_profile(tmp_path)),
        *ports,
        "--no-mocap",
        "--no-camera",
        "--reboot-on-disconnect",
    )
    control = ControlClient(f"tcp://127.0.0.1:{PORTS['control']}")
    try:
        cflib.crtp.init_drivers()
        for _ in range(2):  # each time: locked by an emergency stop, unlocked again
            with SyncCrazyflie(f"udp://127.0.0.1:{PORTS['radio']}", cf=Crazyflie()) as scf:
                scf.cf.supervisor.send_emergency_stop()
                time.sleep(0.3)
                assert control.request("status")["commander"] == "locked"
            deadline_s = time.monotonic() + 5.0
            while control.request("status")["commander"] == "locked":
                assert time.monotonic() < deadline_s, "not power-cycled after the link closed"
                time.sleep(0.1)
        with SyncCrazyflie(f"udp://127.0.0.1:{PORTS['radio']}", cf=Crazyflie()) as scf:
            scf.cf.supervisor.send_emergency_stop()
            time.sleep(0.3)
            cycled = subprocess.run(
                [sys.executable, "-m", "sim.sitl", "--power-cycle", *ports],
                cwd=ROOT,
                capture_output=True,
                text=True,
                timeout=60,
            )
            assert cycled.returncode == 0, cycled.stderr
            assert control.request("status")["commander"] != "locked"
    finally:
        assert sitl.stop() == 0, sitl.log.read_text()[-2000:]


def test_power_cycling_with_no_simulator_running_is_one_line_and_exit_1() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "sim.sitl", "--power-cycle", "--control-port", "19899"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert result.returncode == 1 and len(errors) == 1, result.stderr
    assert "no sim.sitl answered on tcp://127.0.0.1:19899" in errors[0]
    assert "Traceback" not in result.stderr
