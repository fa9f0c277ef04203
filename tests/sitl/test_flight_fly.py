"""``python -m flight.fly`` through the stand-ins: the hardware path, flown end to end.

The link figures are read on the simulated Crazyflie's side (``link-stats``). The bars
of the hardware flight (setpoint gap p99 <= 15 ms, mocap to extpose p99 <= 5 ms) are
measured on a quiet machine (README); here, on a shared CI machine with the stand-ins,
the worker and the test on two cores, the test allows a margin on those two.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
from sitl_clients import distance

from flight.sim_profile import load_sim_profile
from flightlog.reader import read_log
from flightlog.summary import events, summarise
from sim.commander import COMMANDER_WDT_TIMEOUT_STABILIZE_S
from sim.expert_maps import profile_maps
from sim.scene_files import load_scene
from sim.sitl.bus import ControlClient
from sim.sitl.launch import ROOT

GOAL = [2.0, 1.0, 1.0]
FLY = [sys.executable, "-m", "flight.fly", "--config"]


def start_flight(
    tmp_path: Path, *args: str, config: str = "configs/sitl.yaml"
) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [*FLY, config, "--goal", *map(str, GOAL), "--json", str(tmp_path / "out.json"), *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def watch_until(process: subprocess.Popen[str], text: str, lines: list[str]) -> None:
    """Collect the flight's output on a thread; return once ``text`` was printed."""
    seen = threading.Event()

    def read() -> None:
        assert process.stdout is not None
        for line in process.stdout:
            lines.append(line)
            if text in line:
                seen.set()

    threading.Thread(target=read, daemon=True).start()
    assert seen.wait(120.0), "".join(lines)


def track(
    control: ControlClient, stop: threading.Event, rows: list[tuple[float, list[float]]]
) -> None:
    while not stop.is_set():
        rows.append((time.monotonic(), control.request("status")["position_m"]))
        time.sleep(0.05)


def open_line_m(scene: str, start: list[float], goal: list[float]) -> float:
    """The least clearance to the scene's obstacles along the straight line start-goal."""
    maps, _ = profile_maps(load_sim_profile(), load_scene(scene))
    points = np.linspace(start, goal, 200)
    return float(maps.obstacle_distance.sample(points).min())


def test_flies_the_shipped_model_to_the_goal_and_lands_below_it(
    control: ControlClient, tmp_path: Path
) -> None:
    # The episode is one any working model must fly: the goal in plain sight, the way to it
    # clear by half a metre (checked here, so a changed lab scene cannot make it a lottery).
    assert open_line_m("lab", [0.0, 0.0, 1.02], GOAL) >= 0.5
    lines: list[str] = []
    flight = start_flight(tmp_path, "--log", str(tmp_path / "flight.mcap"))
    watch_until(flight, "navigate:", lines)
    assert flight.wait(120) == 0, "".join(lines)
    record = json.loads((tmp_path / "out.json").read_text())
    assert record["success"] and record["outcome"] == "reached" and record["policy"] == "learned"
    log = read_log(tmp_path / "flight.mcap")
    for topic in ("/mocap/pose", "/telemetry", "/preflight", "/outcome", "/camera/image"):
        assert log.messages(topic), topic
    assert summarise(log)["outcome"] == "reached"
    status = control.request("status")
    assert not status["collided"] and status["collision"] is None
    assert not status["motors_running"] and status["navigation_started_s"] > 0.0
    assert status["position_m"][2] < 0.05 and distance(status["position_m"][:2], GOAL[:2]) < 0.35
    link = control.request("link-stats")
    assert record["setpoint_rate_hz"] is None and link["setpoints"] == 0  # uploaded plans
    assert link["mocap_to_extpose_p99_ms"] <= 20.0, link
    assert link["extposes_matched"] > 100
    for key in ("mocap_rate_hz", "mocap_to_extpose_p99_ms"):
        assert np.isfinite(record[key])


def test_killing_the_perception_worker_in_flight_holds_then_lands(
    control: ControlClient, tmp_path: Path
) -> None:
    lines: list[str] = []
    flight = start_flight(tmp_path)
    watch_until(flight, "navigate:", lines)
    time.sleep(1.0)
    children = subprocess.run(
        ["ps", "-o", "pid=,args=", "--ppid", str(flight.pid)], capture_output=True, text=True
    ).stdout.splitlines()
    (worker,) = [int(row.split()[0]) for row in children if "flight.perception_worker" in row]
    rows: list[tuple[float, list[float]]] = []
    stop = threading.Event()
    tracker = threading.Thread(target=track, args=(control, stop, rows), daemon=True)
    tracker.start()
    killed_s = time.monotonic()
    subprocess.run(["kill", "-9", str(worker)], check=True)
    code = flight.wait(60)
    stop.set()
    tracker.join()
    output = "".join(lines)
    assert code == 1, output
    record = json.loads((tmp_path / "out.json").read_text())
    assert record["outcome"] == "landed", output
    status = control.request("status")
    assert not status["collided"] and not status["motors_running"]
    assert status["position_m"][2] < 0.05
    after = [(t - killed_s, p) for t, p in rows]
    at_kill = after[0][1]
    # The segment in flight ends at its waypoint (at most the view cone's 1.5 m ahead); the
    # next decision finds no worker within a period and its timeout, then it brakes and holds.
    assert max(distance(p[:2], at_kill[:2]) for _, p in after) < 1.6  # no fly-away
    times = np.array([t for t, _ in after])
    heights = np.array([p[2] for _, p in after])
    held = [p for t, p in after if t > 2.2]  # braked: it holds, then lands where it is
    assert held and max(distance(p[:2], held[0][:2]) for p in held) < 0.15
    descent = -np.diff(heights) / np.diff(times)
    assert descent.max() < 1.0  # landed, not fell (free fall from 1 m reaches 4 m/s)
    kinds = [event["kind"] for event in record["events"]]
    assert {"decision-timeout", "decision-failed"} & set(kinds), kinds  # the worker was missed
    failsafes = [e["detail"] for e in record["events"] if e["kind"] == "failsafe"]
    assert any(detail.startswith("land") for detail in failsafes), failsafes


def test_streamed_setpoints_fly_to_the_goal_at_100_hz(
    control: ControlClient, tmp_path: Path
) -> None:
    config = tmp_path / "stream.yaml"
    text = (ROOT / "configs" / "sitl.yaml").read_text()
    assert "trajectory: upload" in text
    config.write_text(text.replace("trajectory: upload", "trajectory: stream"))
    lines: list[str] = []
    flight = start_flight(tmp_path, config=str(config))
    watch_until(flight, "navigate:", lines)
    assert flight.wait(120) == 0, "".join(lines)
    record = json.loads((tmp_path / "out.json").read_text())
    assert record["success"], "".join(lines)
    status = control.request("status")
    assert not status["collided"] and status["position_m"][2] < 0.05, (status, "".join(lines))
    assert distance(status["position_m"][:2], GOAL[:2]) < 0.35
    link = control.request("link-stats")
    # The stream's rate from its typical gap (a 3 s flight's mean rate moves by 3 Hz with
    # one 100 ms hiccup). The tails are bounds against stalls, not figures: on the shared
    # 2-core machine the suite runs on, one late packet in a hundred gave a p99 of 12 to
    # 38 ms and the host's own pauses a largest gap of 190 ms; what matters to the vehicle
    # is that no gap reaches the commander watchdog's 500 ms (it would level out). The
    # figures, under load too, are python -m tools.bench sitl's.
    assert abs(1000.0 / link["setpoint_gap_median_ms"] - 100.0) <= 1.0, link
    assert link["setpoint_rate_hz"] > 90.0, link
    assert (
        link["setpoint_gap_p99_ms"] <= 50.0
        and link["setpoint_gap_max_ms"] < 1000 * COMMANDER_WDT_TIMEOUT_STABILIZE_S
    ), link
    for key in ("setpoint_rate_hz", "setpoint_gap_p99_ms"):
        assert np.isfinite(record[key])


def test_a_link_lost_for_good_lands_by_itself(control: ControlClient, tmp_path: Path) -> None:
    lines: list[str] = []
    flight = start_flight(tmp_path)
    watch_until(flight, "navigate:", lines)
    time.sleep(1.0)
    stop, rows = threading.Event(), []
    tracker = threading.Thread(target=track, args=(control, stop, rows), daemon=True)
    tracker.start()
    control.request("fault", spec="link-loss")  # for good: nothing gets through either way
    flight.wait(90)
    time.sleep(2.0)  # the tail's end
    stop.set()
    tracker.join()
    status = control.request("status")
    assert not status["collided"] and status["position_m"][2] < 0.05, (status, "".join(lines))
    times = np.array([t for t, _ in rows])
    heights = np.array([p[2] for _, p in rows])
    assert (-np.diff(heights) / np.diff(times)).max() < 1.0  # came down, not fell
    record = json.loads((tmp_path / "out.json").read_text())
    kinds = [event["kind"] for event in record["events"]]
    assert "plan-lost" in kinds and "link-lost" in kinds, kinds


def test_ctrl_c_lands_where_it_is(control: ControlClient, tmp_path: Path) -> None:
    lines: list[str] = []
    flight = start_flight(tmp_path)
    watch_until(flight, "navigate:", lines)
    time.sleep(1.5)
    flight.send_signal(signal.SIGINT)
    at_interrupt = control.request("status")["position_m"]
    assert flight.wait(60) == 1, "".join(lines)
    assert json.loads((tmp_path / "out.json").read_text())["outcome"] == "landed"
    status = control.request("status")
    assert not status["motors_running"] and status["position_m"][2] < 0.05
    assert distance(status["position_m"][:2], at_interrupt[:2]) < 1.6  # the segment's end
    assert "Ctrl+C: landing" in "".join(lines)


def test_mocap_lost_in_flight_lands_on_the_onboard_estimate(
    control: ControlClient, tmp_path: Path
) -> None:
    lines: list[str] = []
    flight = start_flight(tmp_path, "--log", str(tmp_path / "flight.mcap"))
    watch_until(flight, "navigate:", lines)
    time.sleep(1.5)
    control.request("fault", spec="mocap-dropout")
    assert flight.wait(60) == 1, "".join(lines)
    record = json.loads((tmp_path / "out.json").read_text())
    assert record["outcome"] == "landed" and record["inside_fence"], "".join(lines)
    kinds = [event["kind"] for event in record["events"]]
    assert kinds.index("navigate") < kinds.index("mocap-lost") < kinds.index("failsafe")
    assert "preflight" in kinds
    logged = {event["kind"] for event in events(read_log(tmp_path / "flight.mcap"))}
    assert {"mocap-lost", "failsafe", "landed"} <= logged
    status = control.request("status")
    assert not status["collided"] and not status["motors_running"]
    assert status["position_m"][2] < 0.05
