"""Flight logs: recorded by real flights, validated, summarised, replayed and recovered."""

from __future__ import annotations

import base64
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import jsonschema
import pytest
from mcap.reader import make_reader

from flightlog.reader import is_finished, read_log, recover
from flightlog.recorder import TOPICS
from flightlog.summary import summarise
from sim import fly
from tools import evaluate, replay

ROOT = Path(__file__).resolve().parents[2]
FLIGHT = ["--scene", "novel_0", "--seed", "0"]  # the quickstart's flight, a dozen decisions


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """The first of the quickstart's episodes (``novel_0``, seeds 0 to 4) that the shipped
    network flies to the goal in five decisions or more: the tests need a learned flight
    that arrived, whichever model is shipped, not one episode flown one way."""
    folder = tmp_path_factory.mktemp("flight")
    for seed in range(5):
        log, out = folder / f"f{seed}.mcap", folder / f"f{seed}.json"
        fly.main(["--scene", "novel_0", "--seed", str(seed), "--log", str(log), "--json", str(out)])
        record = json.loads(out.read_text())
        if record["outcome"] == "reached" and record["replans"] >= 5:
            return log, record
    pytest.fail("the shipped network reached none of novel_0's episodes of seeds 0 to 4")


def test_every_message_validates_against_its_channel_schema(flown: tuple[Path, dict]) -> None:
    path, record = flown
    decisions = record["replans"]
    counts: dict[str, int] = {}
    with path.open("rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count > 1000
        validators = {}
        for schema, channel, message in reader.iter_messages():
            assert schema is not None and schema.encoding == "jsonschema"
            assert channel.message_encoding == "json" and TOPICS[channel.topic] == schema.name
            if schema.name not in validators:
                document = json.loads(schema.data)
                jsonschema.Draft202012Validator.check_schema(document)
                validators[schema.name] = jsonschema.Draft202012Validator(document)
            data = json.loads(message.data)
            validators[schema.name].validate(data)
            if schema.name == "foxglove.CompressedImage":
                base64.b64decode(data["data"], validate=True)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
        metadata = {record.name: record.metadata for record in reader.iter_metadata()}
    assert counts["/camera/image"] == counts["/policy/input"] == counts["/policy"] == decisions
    assert counts["/plan"] == decisions and counts["/outcome"] == 1 and counts["/scene"] == 1
    at_100_hz = 95 * record["time_s"]  # both streams run at 100 Hz while navigating
    assert counts["/setpoint"] > at_100_hz and counts["/sim/pose"] > at_100_hz
    flight = metadata["flight"]
    assert flight["policy"] == "learned" and len(flight["model_sha256"]) == 64
    assert flight["git_revision"] and "navigation:" in flight["config"] and flight["seed"] == "0"


def test_a_schema_rejects_a_malformed_message() -> None:
    from flightlog.schemas import LOG

    validator = jsonschema.Draft202012Validator(LOG)
    good = {"timestamp": {"sec": 1, "nsec": 0}, "level": 2, "message": "m", "name": "n"}
    validator.validate({**good, "file": "", "line": 0})
    with pytest.raises(jsonschema.ValidationError):
        validator.validate({**good, "file": "", "line": 0, "level": 7})
    with pytest.raises(jsonschema.ValidationError, match="'line' is a required property"):
        validator.validate({**good, "file": ""})


def test_the_summary_matches_the_flights_own_outcome(flown: tuple[Path, dict]) -> None:
    path, outcome = flown
    summary = summarise(read_log(path))
    assert summary["outcome"] == outcome["outcome"] == "reached"
    assert abs(summary["distance_flown_m"] - outcome["path_length_m"]) <= 0.01
    assert abs(summary["duration_s"] - outcome["time_s"]) <= 0.02
    assert abs(summary["final_distance_m"] - outcome["final_distance_m"]) <= 0.01
    assert summary["min_clearance_m"] == outcome["min_clearance_m"]
    assert 99.0 <= summary["setpoint_rate_hz"] <= 101.0 and summary["setpoint_gap_max_ms"] < 11
    assert 0.5 < summary["max_speed_mps"] < 1.2  # the profile's limit is 1 m/s
    kinds = [event["kind"] for event in summary["events"]]
    assert kinds[0] == "navigate" and "reached" in kinds


def test_replay_json_and_rerun_perception_reproduce_the_flight(
    flown: tuple[Path, dict], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, outcome = flown
    assert replay.main([str(path), "--json", str(tmp_path / "s.json")]) == 0
    summary = json.loads((tmp_path / "s.json").read_text())
    expected = {"duration_s", "outcome", "distance_flown_m", "final_distance_m"}
    expected |= {"min_clearance_m", "max_speed_mps", "setpoint_rate_hz", "setpoint_gap_max_ms"}
    assert expected | {"events"} <= summary.keys()
    assert "distance flown" in capsys.readouterr().out
    out = tmp_path / "rerun.json"
    assert replay.main([str(path), "--rerun-perception", "--json", str(out)]) == 0
    rerun = json.loads(out.read_text())
    assert len(rerun["steps"]) == outcome["replans"]
    assert rerun["waypoint_diff_max"] <= 1e-4 and rerun["waypoint_diff_mean"] <= 1e-4


def test_rerun_perception_with_another_model_reports_its_differences(
    flown: tuple[Path, dict], tmp_path: Path
) -> None:
    from perception.files import SHIPPED_MODEL
    from perception.model import load_model

    model = load_model(SHIPPED_MODEL)
    with __import__("torch").no_grad():
        for parameter in model.decoder.parameters():
            parameter.add_(0.05)
    model.save(tmp_path / "other.pt")
    out = tmp_path / "rerun.json"
    args = [str(flown[0]), "--rerun-perception", "--model", str(tmp_path / "other.pt")]
    assert replay.main([*args, "--json", str(out)]) == 0
    assert json.loads(out.read_text())["waypoint_diff_max"] > 1e-3


def test_resim_flies_the_recorded_waypoints_along_the_same_track(
    flown: tuple[Path, dict], tmp_path: Path
) -> None:
    out = tmp_path / "resim.json"
    assert replay.main([str(flown[0]), "--resim", "--json", str(out)]) == 0
    resim = json.loads(out.read_text())
    assert resim["resim_outcome"] == resim["recorded_outcome"] == "reached"
    assert resim["waypoints"] == flown[1]["replans"] and resim["track_deviation_max_m"] < 0.05


def test_plots_and_video(flown: tuple[Path, dict], tmp_path: Path) -> None:
    video = tmp_path / "camera.mp4"
    assert (
        replay.main([str(flown[0]), "--plots", str(tmp_path / "plots"), "--video", str(video)]) == 0
    )
    for name in ("path", "setpoints", "latency"):
        image = cv2.imread(str(tmp_path / "plots" / f"{name}.png"))
        assert image is not None and image.shape[0] > 200
    has_telemetry = bool(read_log(flown[0]).messages("/telemetry"))
    assert (tmp_path / "plots" / "battery.png").exists() == has_telemetry  # no empty panel
    capture = cv2.VideoCapture(str(video))
    frames = 0
    while capture.read()[0]:
        frames += 1
    assert frames == flown[1]["replans"]


def test_a_flight_killed_mid_flight_leaves_a_recoverable_log(tmp_path: Path) -> None:
    log = tmp_path / "killed.mcap"
    command = [sys.executable, "-m", "sim.fly", *FLIGHT, "--real-time", "--log", str(log)]
    process = subprocess.Popen(command, cwd=ROOT, stderr=subprocess.PIPE, env=os.environ.copy())
    deadline_s = time.monotonic() + 60.0
    while (not log.exists() or log.stat().st_size < 200_000) and time.monotonic() < deadline_s:
        time.sleep(0.05)  # wait until the flight is some seconds in
    time.sleep(1.0)
    killed_ns = time.time_ns()
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=10)
    assert process.returncode == -signal.SIGKILL
    assert not is_finished(log)
    with pytest.raises(ValueError, match="recover"):
        read_log(log)
    fixed = tmp_path / "fixed.mcap"
    assert replay.main(["recover", str(log), str(fixed)]) == 0
    recovered = read_log(fixed)
    with fixed.open("rb") as stream:
        last_ns = max(message.log_time for _, _, message in make_reader(stream).iter_messages())
    assert (killed_ns - last_ns) / 1e9 <= 1.5
    summary = summarise(recovered)
    assert summary["outcome"] == "incomplete" and summary["duration_s"] > 2.0
    assert recovered.messages("/policy") and recovered.metadata["policy"] == "learned"


def test_recover_copies_a_whole_log_unchanged(flown: tuple[Path, dict], tmp_path: Path) -> None:
    recovery = recover(flown[0], tmp_path / "copy.mcap")
    original, copy = read_log(flown[0]), read_log(tmp_path / "copy.mcap")
    assert recovery.stopped_by is None
    assert recovery.messages == sum(len(rows) for rows in original.topics.values())
    assert copy.metadata == original.metadata
    assert {t: len(r) for t, r in copy.topics.items()} == {
        t: len(r) for t, r in original.topics.items()
    }


def test_bad_replay_input_is_refused_with_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "none.mcap"
    assert replay.main([str(missing)]) == 2
    assert "does not exist" in capsys.readouterr().err
    (tmp_path / "text.mcap").write_text("not a log")
    assert replay.main([str(tmp_path / "text.mcap")]) == 2
    assert "not a flight log: not an MCAP file" in capsys.readouterr().err
    assert replay.main(["recover", str(tmp_path / "text.mcap"), str(tmp_path / "o.mcap")]) == 2
    assert "no MCAP magic" in capsys.readouterr().err
    assert replay.main([str(tmp_path)]) == 2
    assert "is a folder, not a flight log" in capsys.readouterr().err
    assert replay.main([str(missing), "--model", "m.pt"]) == 2
    assert "--model goes with --rerun-perception" in capsys.readouterr().err


def test_evaluate_records_each_episode_when_asked(tmp_path: Path) -> None:
    logs = tmp_path / "logs"
    args = ["--policy", "direct", "--scenes", "novel", "--episodes", "2", "--workers", "1"]
    assert evaluate.main([*args, "--json", str(tmp_path / "e.json"), "--log-dir", str(logs)]) == 0
    records = [
        json.loads(line) for line in (tmp_path / "e.episodes.jsonl").read_text().splitlines()
    ]
    files = sorted(logs.glob("*.mcap"))
    assert len(files) == len(records) == 2
    for record in records:
        log = read_log(logs / f"novel_0-0-{record['index']:04d}.mcap")
        summary = summarise(log)
        assert summary["outcome"] == record["outcome"]
        assert abs(summary["distance_flown_m"] - record["path_length_m"]) <= 0.01


def test_a_cut_short_log_is_named_so_and_one_with_no_message_is_not_recovered(
    flown: tuple[Path, dict], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = flown[0].read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    assert replay.main([str(cut)]) == 2
    assert "cut short by a crash" in capsys.readouterr().err
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(data[:40])  # the magic and the header: no message
    assert replay.main(["recover", str(empty), str(tmp_path / "out.mcap")]) == 1
    assert "holds no complete message" in capsys.readouterr().err
