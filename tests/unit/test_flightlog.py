"""The flight recorder's contract: topics, a failing message, windows of loop timing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flight.pacing import Pacer
from flightlog.reader import is_finished, read_log
from flightlog.recorder import FlightRecorder
from flightlog.summary import peak_speed_mps


class StepClock:
    def __init__(self) -> None:
        self.t_s = 0.0

    def now_s(self) -> float:
        return self.t_s

    def sleep_until_s(self, deadline_s: float) -> None:
        self.t_s = max(self.t_s, deadline_s)


def test_the_recorder_writes_stamped_messages_and_finishes_the_file(tmp_path: Path) -> None:
    path = tmp_path / "log.mcap"
    with FlightRecorder(path, {"seed": 3, "note": "x"}, clock_origin_s=10.0) as recorder:
        recorder.pose("/mocap/pose", 10.5, np.array([1.0, 2.0, 3.0]), np.array([0, 0, 0, 1.0]))
        recorder.event(11.0, "armed", "motors on")
        recorder.telemetry(11.0, 3.9, 0b11011, 95.0)
        recorder.check(11.0, "battery", True, "3.90 V")
    assert is_finished(path)
    log = read_log(path)
    assert log.metadata["seed"] == "3" and log.metadata["note"] == "x"
    (pose,) = log.messages("/mocap/pose")
    assert pose.t_s == pytest.approx(10.5, abs=1e-9)
    assert pose.data["pose"]["position"] == {"x": 1.0, "y": 2.0, "z": 3.0}
    (event,) = log.messages("/events")
    assert event.data["name"] == "armed" and event.data["level"] == 2
    assert log.messages("/telemetry")[0].data["supervisor_info"] == 27
    assert log.messages("/preflight")[0].data["passed"] is True


def test_unknown_topics_and_levels_are_refused(tmp_path: Path) -> None:
    with FlightRecorder(tmp_path / "log.mcap", {}, 0.0) as recorder:
        with pytest.raises(ValueError, match="unknown log topic '/nope'"):
            recorder.publish("/nope", 0.0, lambda stamp_ns: {})
        with pytest.raises(ValueError, match="log level"):
            recorder.event(0.0, "x", "y", level="loud")


def test_a_message_that_fails_to_encode_is_noted_and_the_rest_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "log.mcap"
    recorder = FlightRecorder(path, {}, 0.0)
    recorder.event(0.1, "first", "kept")

    def broken(stamp_ns: int) -> dict:
        raise RuntimeError("camera frame unreadable")

    recorder.publish("/camera/image", 0.2, broken)
    recorder.publish("/events", 0.25, lambda stamp_ns: {"not json": {1, 2}})  # a set: no JSON
    recorder.event(0.3, "later", "written after the failures")
    recorder.close()
    assert recorder.skipped == 2 and recorder.error is None
    assert "2 messages could not be encoded" in capsys.readouterr().err
    rows = [row.data for row in read_log(path).messages("/events")]
    assert [row["name"] for row in rows] == ["first", "log-skipped", "log-skipped", "later"]
    assert rows[1]["message"] == "/camera/image: RuntimeError: camera frame unreadable"
    assert "/events: TypeError" in rows[2]["message"]


def test_window_reports_cover_only_the_ticks_since_the_last_one() -> None:
    clock = StepClock()
    pacer = Pacer(clock, 100.0)
    for _ in range(50):
        pacer.next_tick()
        with pacer.stage("tick"):
            pass
    first = pacer.window_report()
    clock.t_s += 0.2  # a stall: the next tick is late
    for _ in range(30):
        pacer.next_tick()
        with pacer.stage("tick"):
            pass
    second = pacer.window_report()
    assert first.ticks == 50 and first.gap_max_ms == pytest.approx(10.0)
    assert second.ticks == 31  # the gap into the window counts, so its first tick is kept
    assert second.gap_max_ms == pytest.approx(200.0) and second.overruns == 1
    assert second.stage_median_ms.keys() == {"tick"} and pacer.report().ticks == 80


def test_the_peak_speed_ignores_a_pose_that_jumps_for_one_tick() -> None:
    times_s = np.arange(0.0, 3.0, 0.01)
    path_m = np.column_stack([times_s * 1.0, np.zeros_like(times_s), np.ones_like(times_s)])
    path_m[150, 1] += 0.5  # one mocap frame 0.5 m off: 50 m/s from tick to tick
    assert peak_speed_mps(times_s, path_m) == pytest.approx(1.0, abs=0.02)
    path_m[150:, 1] += 0.5  # a step that stays is motion, and shows
    assert peak_speed_mps(times_s, path_m) > 3.0
