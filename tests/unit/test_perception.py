"""The perception network: normals from depth, encoders, decoder, dataset, training, policy."""

from __future__ import annotations

import csv
import itertools
import subprocess
import sys
import time
import zlib
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from flight.types import FlatState, Frame, Observation, VehicleState
from perception import pretrain, train
from perception.dataset import (
    EXTRA_VIEW,
    FLOWN_BY_EXPERT,
    flight_files,
    flight_path,
    load_samples,
    plan_start_from_row,
    plan_start_row,
    read_flight,
    write_flight,
)
from perception.encoders import CompactEncoder, freeze, load_encoder, to_input
from perception.model import WaypointModel, load_model
from perception.network import (
    GOAL_CLIP_M,
    DecoderConfig,
    WaypointDecoder,
    encode_waypoints,
    state_vector,
)
from perception.normals import focal_px, normals_from_depth
from perception.policy import LearnedPolicy
from perception.pretrain import NormalsHead, augment, downsample_normals, normals_loss
from perception.train import (
    SCHEDULES,
    TrainSettings,
    cached_features,
    folded_batch_norms,
    mirror_inputs,
    mirror_waypoints,
    native_bfloat16,
    recoloured,
    train_decoder,
    train_model,
    training_views,
    validation_mask,
)


def plane_depth(normal: np.ndarray, offset_m: float, size_px: int, fov_deg: float) -> np.ndarray:
    """Depth of the plane ``normal . p = offset_m`` seen by a pinhole camera."""
    focal = focal_px(size_px, fov_deg)
    u = np.arange(size_px) + 0.5 - size_px / 2
    x, y = np.meshgrid(u / focal, u / focal, indexing="xy")
    rays = np.stack([x, y, np.ones_like(x)], -1)
    return offset_m / (rays @ normal)


@pytest.mark.parametrize(
    "normal", [(0.0, 0.0, -1.0), (0.5, 0.0, -1.0), (0.0, -0.7, -1.0), (0.3, 0.4, -1.0)]
)
def test_normals_of_a_plane_match_the_analytic_normal(normal: tuple[float, float, float]) -> None:
    unit = np.asarray(normal) / np.linalg.norm(normal)
    depth = plane_depth(-unit, 2.0, 64, 90.0)  # the plane faces the camera
    normals, valid = normals_from_depth(depth, 90.0)
    assert valid.mean() > 0.95
    assert np.abs(normals[valid] - unit).max() < 1e-6


def test_normals_are_invalid_beyond_the_far_plane_and_at_depth_steps() -> None:
    depth = np.full((32, 32), 2.0)
    depth[:, 16:] = 30.0  # background
    normals, valid = normals_from_depth(depth, 90.0, max_depth_m=29.0)
    assert not valid[:, 15:].any()  # the edge and the sky
    assert valid[:, :14].all()
    assert np.allclose(normals[valid], (0.0, 0.0, -1.0))


def test_downsampled_normals_stay_unit_and_keep_their_mask() -> None:
    normals = np.zeros((128, 128, 3))
    normals[..., 2] = -1.0
    valid = np.ones((128, 128), dtype=bool)
    valid[:, :64] = False
    small, ok = downsample_normals(normals, valid, 32)
    assert small.shape == (32, 32, 3) and ok[:, 16:].all() and not ok[:, :16].any()
    assert np.allclose(small[ok], (0.0, 0.0, -1.0))


def test_compact_encoder_and_decoder_shapes_and_output_bounds() -> None:
    encoder = CompactEncoder().eval()
    features = encoder(torch.rand(2, 3, 128, 128) * 2 - 1)
    assert features.shape == (2, *CompactEncoder.feature_shape)
    config = DecoderConfig(hidden_size=32, max_offset_m=1.5)
    decoder = WaypointDecoder(encoder.feature_size, config).eval()
    last = decoder.layers[-1]
    with torch.no_grad():
        torch.nn.init.zeros_(last.weight)
        last.bias.copy_(torch.tensor([50.0, -50.0, 50.0, -1.0, -1e-6]))  # saturate, turn about
        out = decoder(features * 1e3, torch.full((2, 8), 1e3))
        encoded = decoder.encoded(features, torch.zeros(2, 8))
    assert out.shape == (2, 4) and encoded.shape == (2, 5)
    assert torch.allclose(out[:, :3], torch.tensor([1.5, -1.5, 1.5]))
    assert torch.allclose(out[:, 3].abs(), torch.tensor(np.pi)) and (out[:, 3].abs() <= np.pi).all()
    assert torch.allclose(encoded[:, 3:].norm(dim=1), torch.tensor(1.0))  # a unit direction


def test_mirroring_flips_the_lateral_axis_and_the_turns() -> None:
    goal, velocity = np.array([[1.0, 2.0, 0.5]]), np.array([[0.3, -0.2, 0.1]])
    mirrored = mirror_inputs(goal, velocity, np.array([0.4]))
    assert np.allclose(mirrored[0], [[1.0, -2.0, 0.5]]) and np.allclose(
        mirrored[1], [[0.3, 0.2, 0.1]]
    )
    assert np.allclose(mirrored[2], [-0.4])
    waypoints = np.array([[1.0, 0.5, -0.2, 1.2]], dtype=np.float32)
    assert np.allclose(mirror_waypoints(waypoints), [[1.0, -0.5, -0.2, -1.2]])
    assert np.allclose(mirror_waypoints(mirror_waypoints(waypoints)), waypoints)


def test_state_vector_clips_far_goals_and_keeps_their_distance() -> None:
    state = state_vector(
        np.array([[30.0, 0.0, 0.0], [1.0, 1.0, 0.0]]), np.zeros((2, 3)), np.zeros(2)
    )
    assert state.shape == (2, 8)
    assert np.isclose(np.linalg.norm(state[0, :3]), GOAL_CLIP_M)
    assert np.allclose(state[1, :3], (1.0, 1.0, 0.0))
    assert np.isclose(state[0, 3], np.log1p(30.0))


def test_to_input_scales_to_minus_one_one_and_resizes() -> None:
    images = np.zeros((1, 256, 256, 3), dtype=np.uint8)
    images[..., 0] = 255
    tensor = to_input(images, 128)
    assert tensor.shape == (1, 3, 128, 128)
    assert torch.allclose(tensor[:, 0], torch.tensor(1.0)) and torch.allclose(
        tensor[:, 1], torch.tensor(-1.0)
    )
    with pytest.raises(ValueError, match="uint8"):
        to_input(images.astype(np.float32), 128)


def write_encoder(path: Path) -> Path:
    torch.manual_seed(0)
    torch.save({"encoder": CompactEncoder().state_dict()}, path)
    return path


def test_encoder_checkpoint_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"missing\.pt"):
        load_encoder("compact", tmp_path / "missing.pt")
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match=r"corrupt\.pt"):
        load_encoder("compact", corrupt)
    encoder = load_encoder("compact", write_encoder(tmp_path / "enc.pt"))
    assert not any(p.requires_grad for p in encoder.parameters()) and not encoder.training


def fake_flight(rng: np.random.Generator, steps: int) -> dict[str, np.ndarray]:
    """Samples whose expert waypoint is a function of the goal, so it can be learned."""
    goal = rng.uniform(-3.0, 3.0, (steps, 3)).astype(np.float32)
    waypoint = np.column_stack([np.tanh(goal) * 0.8, np.arctan2(goal[:, 1], goal[:, 0]) / 2])
    return {
        "image": rng.integers(0, 256, (steps, 128, 128, 3), dtype=np.uint8),
        "goal_heading_m": goal,
        "velocity_heading_mps": rng.normal(0, 0.3, (steps, 3)).astype(np.float32),
        "yaw_rate_radps": rng.normal(0, 0.2, steps).astype(np.float32),
        "expert_waypoint": waypoint.astype(np.float32),
        "flown_by": np.where(np.arange(steps) % 2, EXTRA_VIEW, FLOWN_BY_EXPERT).astype(np.uint8),
        "step": (np.arange(steps) // 2).astype(np.int32),
    }


def make_folder(root: Path, flights: int, steps: int) -> None:
    rng = np.random.default_rng(1)
    for index in range(flights):
        for direction in "fr":
            name = f"000-{index:04d}-{direction}"
            meta = {"scene": "s", "episode": name, "seed": index, "round": 0}
            write_flight(flight_path(root, 0, "s", name), fake_flight(rng, steps), meta)


def test_a_flight_file_round_trips(tmp_path: Path) -> None:
    samples = fake_flight(np.random.default_rng(0), 6)
    path = flight_path(tmp_path, 2, "train_1", "003-0007-r")
    write_flight(
        path, samples, {"scene": "train_1", "episode": "003-0007-r", "seed": 9, "round": 2}
    )
    loaded = read_flight(path)
    for name, array in samples.items():
        assert np.array_equal(loaded[name], array) and loaded[name].dtype == array.dtype
    assert (loaded["scene"], loaded["episode"], loaded["seed"], loaded["round"]) == (
        "train_1",
        "003-0007-r",
        9,
        2,
    )
    assert flight_files(tmp_path) == [path]
    assert not list(tmp_path.rglob("*.tmp.npz"))
    short = dict(samples, step=samples["step"][:3])
    with pytest.raises(ValueError, match="differ in length"):
        write_flight(path, short, {})
    with pytest.raises(ValueError, match="lack quat_xyzw, plan_start"):  # all states or none
        write_flight(path, dict(samples, position_m=np.zeros((6, 3))), {})


def test_a_plan_start_round_trips_through_its_row() -> None:
    start = FlatState(
        [1.0, 2.0, 0.5], [0.3, -0.1, 0.0], [0.2, 0.0, -0.4], [1.0, 2.0, 3.0], 1.2, -0.3
    )
    row = plan_start_row(start)
    assert row.shape == (14,)
    again = plan_start_from_row(row)
    for name in ("position_m", "velocity_mps", "acceleration_mps2", "jerk_mps3"):
        assert np.array_equal(getattr(again, name), getattr(start, name))
    assert (again.yaw_rad, again.yaw_rate_radps) == (1.2, -0.3)


def test_validation_split_keeps_both_directions_of_an_episode_together(tmp_path: Path) -> None:
    make_folder(tmp_path, 10, 2)
    samples = load_samples(flight_files(tmp_path))
    mask = validation_mask(samples, 0.3, seed=0)
    per_flight = {
        samples.files[f].stem: bool(mask[samples.flight == f][0]) for f in range(len(samples.files))
    }
    assert sum(per_flight.values()) == 6  # 3 of 10 episodes, two flights each
    for name, held_out in per_flight.items():
        assert per_flight[name[:-1] + ("r" if name.endswith("f") else "f")] == held_out


@pytest.mark.parametrize("schedule", SCHEDULES)
def test_decoder_training_lowers_the_loss(schedule: str) -> None:
    rng = np.random.default_rng(0)
    count = 4000
    goal = rng.uniform(-3.0, 3.0, (count, 3))
    state = state_vector(goal, np.zeros((count, 3)), np.zeros(count))
    targets = np.column_stack([np.tanh(goal) * 0.8, np.zeros(count)])
    features = rng.normal(size=(count, 64)).astype(np.float16)
    validation = np.arange(count) % 5 == 0
    settings = TrainSettings(schedule=schedule)
    _, history = train_decoder(
        features, state, targets, validation, 40, 0, DecoderConfig(hidden_size=64), None, settings
    )
    assert history[-1]["val_loss"] < 0.5 * history[0]["val_loss"]
    assert history[-1]["train_loss"] < history[0]["train_loss"]


def test_the_cosine_schedule_falls_from_the_rate_to_zero_and_the_constant_one_stays() -> None:
    cosine = TrainSettings(learning_rate=1e-3, schedule="cosine")
    rates = [cosine.rate_at(step, 100) for step in range(101)]
    assert rates[0] == pytest.approx(1e-3) and rates[50] == pytest.approx(5e-4)
    assert rates[100] == pytest.approx(0.0, abs=1e-12)
    assert all(a > b for a, b in itertools.pairwise(rates))
    constant = TrainSettings(learning_rate=1e-3, schedule="constant")
    assert {constant.rate_at(step, 100) for step in range(101)} == {1e-3}
    with pytest.raises(ValueError, match="allowed are constant, cosine"):
        TrainSettings(schedule="linear")


def test_auto_precision_is_bfloat16_only_where_the_cpu_has_it() -> None:
    resolved = TrainSettings().resolved()
    assert resolved.precision == ("bfloat16" if native_bfloat16() else "float32")
    assert resolved.dtype == (torch.bfloat16 if native_bfloat16() else torch.float32)
    assert TrainSettings(precision="float32").resolved().precision == "float32"
    with pytest.raises(ValueError, match="allowed are auto, bfloat16, float32"):
        TrainSettings(precision="float16")


RESUMABLE_TRAINING = """
import sys
from pathlib import Path
import numpy as np
from perception.network import DecoderConfig, state_vector
from perception.train import train_decoder

rng = np.random.default_rng(0)
goal = rng.uniform(-3.0, 3.0, (3000, 3))
state = state_vector(goal, np.zeros((3000, 3)), np.zeros(3000))
targets = np.column_stack([np.tanh(goal) * 0.8, np.zeros(3000)])
features = rng.normal(size=(3000, 64)).astype(np.float16)
validation = np.arange(3000) % 5 == 0
resume = Path(sys.argv[1]) if len(sys.argv) > 1 else None
decoder, history = train_decoder(
    features, state, targets, validation, 60, 0, DecoderConfig(hidden_size=64), resume
)
print(repr([round(row["val_loss"], 9) for row in history]))
print(repr(float(sum(p.double().sum() for p in decoder.parameters()))))
"""


def _run_training(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", RESUMABLE_TRAINING, *args],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )


def _kill_once_saved(command: list[str], state: Path, epochs: int, deadline_s: float) -> None:
    """Run ``command`` and kill it, as a session's end would, once the state file it
    writes after every epoch holds ``epochs`` epochs; fail if it ends or stalls first."""
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + deadline_s
        while time.monotonic() < deadline and process.poll() is None:
            if state.exists() and len(torch.load(state, weights_only=True)["history"]) >= epochs:
                break
            time.sleep(0.01)
        else:
            pytest.fail(f"the run ended or stalled before epoch {epochs} was saved in {state}")
        process.kill()
        process.wait()
    finally:
        if process.poll() is None:
            process.kill()


def test_an_interrupted_training_resumes_where_it_stopped(tmp_path: Path) -> None:
    resume = tmp_path / "m.resume.pt"
    _kill_once_saved([sys.executable, "-c", RESUMABLE_TRAINING, str(resume)], resume, 3, 120.0)
    interrupted = torch.load(resume, weights_only=True)["history"]
    stopped_after = len(interrupted)
    assert 3 <= stopped_after < 60
    resumed = _run_training(str(resume))
    assert f"resumed from {resume} after epoch {stopped_after}" in resumed.stderr
    assert resumed.stderr.count("epoch ") == 1 + 60 - stopped_after  # only the epochs left
    # The epochs' times survive the interruption: the interrupted run's rows are kept.
    finished = torch.load(resume, weights_only=True)["history"]
    assert finished[:stopped_after] == interrupted and len(finished) == 60
    assert all(row["epoch_s"] > 0 for row in finished)
    # The same losses and weights as one uninterrupted training.
    assert resumed.stdout == _run_training().stdout


def test_a_resume_file_of_another_training_is_refused(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    goal = rng.uniform(-3.0, 3.0, (200, 3))
    state = state_vector(goal, np.zeros((200, 3)), np.zeros(200))
    targets = np.column_stack([np.tanh(goal), np.zeros(200)])
    features = rng.normal(size=(200, 16)).astype(np.float16)
    validation = np.arange(200) % 5 == 0
    resume = tmp_path / "m.resume.pt"
    config = DecoderConfig(hidden_size=16)
    train_decoder(features, state, targets, validation, 2, 0, config, resume)
    with pytest.raises(ValueError, match=r"m\.resume\.pt holds the state of a training on other"):
        train_decoder(features, state, targets * 0.5, validation, 2, 0, config, resume)
    with pytest.raises(ValueError, match=r"m\.resume\.pt holds the state of a training on other"):
        train_decoder(
            features, state, targets, validation, 2, 0, config, resume, TrainSettings(batch_size=64)
        )


@pytest.mark.parametrize("precision", ["bfloat16", "float32"])
def test_the_validation_loss_is_that_of_the_decoder_as_flown(precision: str) -> None:
    rng = np.random.default_rng(2)
    count = 2000
    goal = rng.uniform(-3.0, 3.0, (count, 3))
    state = state_vector(goal, rng.normal(0, 0.3, (count, 3)), rng.normal(0, 0.2, count))
    targets = np.column_stack([np.tanh(goal) * 0.8, np.arctan2(goal[:, 1], goal[:, 0])])
    features = (rng.normal(size=(count, 48)) * 3.0 + 1.0).astype(np.float16)
    validation = np.arange(count) % 4 == 0
    settings = TrainSettings(batch_size=64, learning_rate=1e-3, precision=precision)
    decoder, history = train_decoder(
        features, state, targets, validation, 6, 0, DecoderConfig(hidden_size=32), None, settings
    )
    # The kept decoder, run in float32 on the raw features as a policy runs it, gives the
    # best epoch's validation loss (which training measures in its own precision).
    with torch.no_grad():
        predicted = decoder.encoded(
            torch.from_numpy(features[validation]).float(), torch.from_numpy(state[validation])
        )
    expected = encode_waypoints(targets[validation])
    flown_loss = float(((predicted.numpy() - expected) ** 2).mean())
    best = min(row["val_loss"] for row in history)
    assert flown_loss == pytest.approx(best, rel=0.01)
    assert best < 0.8 * history[0]["val_loss"]  # the epochs differ by more than that
    # The decoder standardises with the training rows' statistics.
    train_inputs = np.column_stack([features[~validation].astype(np.float64), state[~validation]])
    assert np.allclose(decoder.input_mean.numpy(), train_inputs.mean(axis=0), atol=1e-4)
    assert np.allclose(decoder.input_std.numpy(), train_inputs.std(axis=0, ddof=1), rtol=1e-4)


def test_training_stops_once_its_patience_is_spent_and_keeps_the_best_epoch(
    tmp_path: Path,
) -> None:
    rng = np.random.default_rng(0)
    count = 600
    goal = rng.uniform(-3.0, 3.0, (count, 3))
    state = state_vector(goal, np.zeros((count, 3)), np.zeros(count))
    # Labels that are noise: the validation loss soon stops falling while training overfits.
    targets = np.column_stack([rng.uniform(-1, 1, (count, 3)), rng.uniform(-3, 3, count)])
    features = rng.normal(size=(count, 32)).astype(np.float16)
    validation = np.arange(count) % 4 == 0
    settings = TrainSettings(batch_size=32, learning_rate=3e-3, patience_epochs=3)
    config = DecoderConfig(hidden_size=64, dropout=0.0)
    resume = tmp_path / "m.resume.pt"
    decoder, history = train_decoder(
        features, state, targets, validation, 80, 0, config, resume, settings
    )
    losses = [row["val_loss"] for row in history]
    best = int(np.argmin(losses))
    assert 4 <= len(history) < 80
    assert len(history) == best + 1 + 3  # stopped right after 3 epochs without a new best
    # The kept weights are the best epoch's, the last epoch's are not.
    last = torch.load(resume, weights_only=True)["decoder"]
    kept = decoder.state_dict()
    assert any(not torch.equal(kept[name], last[name]) for name in kept)
    assert torch.load(resume, weights_only=True)["best"].keys() == kept.keys()
    assert all(
        torch.equal(kept[name], value)
        for name, value in torch.load(resume, weights_only=True)["best"].items()
    )
    # Run again on its state, a stopped training stays stopped: no further epoch.
    _, again = train_decoder(features, state, targets, validation, 80, 0, config, resume, settings)
    assert again == history


RESUMABLE_PRETRAINING = """
import sys
from pathlib import Path
import numpy as np
from perception.pretrain import pretrain

views, out = Path(sys.argv[1]), Path(sys.argv[2])
files = []
for chunk in range(2):
    rng = np.random.default_rng(chunk)
    normals = rng.normal(size=(24, 32, 32, 3))
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    path = views / f"chunk{chunk}.npz"
    if not path.exists():
        np.savez(
            path,
            image=rng.integers(0, 256, (24, 64, 64, 3), dtype=np.uint8),
            normals=normals.astype(np.float16),
            valid=rng.random((24, 32, 32)) < 0.9,
        )
    files.append(path)
encoder, history = pretrain(files, out, int(sys.argv[3]), 0, batch_size=16)
print(repr([round(row["val_loss"], 9) for row in history]))
print(repr(float(sum(p.double().sum() for p in encoder.parameters()))))
"""


def _run_pretraining(views: Path, out: Path, epochs: int = 12) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", RESUMABLE_PRETRAINING, str(views), str(out), str(epochs)],
        capture_output=True,
        text=True,
        check=False,
        timeout=300,
    )


def test_an_interrupted_pretraining_resumes_to_the_same_encoder(tmp_path: Path) -> None:
    views, interrupted_out = tmp_path / "views", tmp_path / "interrupted"
    views.mkdir()
    checkpoint = interrupted_out / "pretrain-last.pt"
    command = [sys.executable, "-c", RESUMABLE_PRETRAINING, str(views), str(interrupted_out), "12"]
    _kill_once_saved(command, checkpoint, 2, 240.0)
    stopped_after = len(torch.load(checkpoint, weights_only=True)["history"])
    assert 2 <= stopped_after < 12
    resumed = _run_pretraining(views, interrupted_out)
    assert resumed.returncode == 0, resumed.stderr
    assert f"resumed from {checkpoint} after epoch {stopped_after}" in resumed.stderr
    history = torch.load(checkpoint, weights_only=True)["history"]
    assert len(history) == 12 and all(row["epoch_s"] > 0 for row in history)
    # The same losses and weights as one uninterrupted pretraining.
    assert resumed.stdout == _run_pretraining(views, tmp_path / "straight").stdout


def test_a_pretraining_state_of_other_settings_is_refused(tmp_path: Path) -> None:
    views, out = tmp_path / "views", tmp_path / "out"
    views.mkdir()
    assert _run_pretraining(views, out, epochs=1).returncode == 0
    refused = _run_pretraining(views, out, epochs=2)
    assert refused.returncode != 0
    assert "pretrain-last.pt holds the state of a pretraining on other views" in refused.stderr


def test_a_recoloured_look_keeps_the_shapes_and_changes_the_colours() -> None:
    images = np.zeros((2, 32, 32, 3), dtype=np.uint8)
    images[:, :, 16:] = (200, 40, 40)  # a red right half on black
    looks = [recoloured(images, np.random.default_rng([k, 7])) for k in (1, 2)]
    assert np.array_equal(recoloured(images, np.random.default_rng([1, 7])), looks[0])
    for look in looks:
        assert look.shape == images.shape and look.dtype == np.uint8
        assert (look[:, :, :16] == look[0, 0, 0]).all()  # flat areas stay flat
        assert not np.array_equal(look[:, :, 16:], images[:, :, 16:])
    assert not np.array_equal(looks[0], looks[1])


def per_pixel_recoloured(images: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The recolouring computed pixel by pixel in floating point (no table)."""
    shape = images.shape
    swapped = np.ascontiguousarray(images[..., rng.permutation(3)]).reshape(-1, shape[2], 3)
    hsv = cv2.cvtColor(swapped, cv2.COLOR_RGB2HSV)
    hsv[..., 0] = (hsv[..., 0].astype(np.int32) + int(rng.integers(0, 180))) % 180
    rgb = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB).reshape(shape).astype(np.float32) / 255.0
    rgb = rgb ** rng.uniform(0.6, 1.6, 3) * rng.uniform(0.6, 1.3, 3)
    return (np.clip(rgb, 0.0, 1.0) * 255.0).astype(np.uint8)


def test_the_recolouring_table_gives_the_per_pixel_look() -> None:
    images = np.random.default_rng(4).integers(0, 256, (3, 40, 24, 3), dtype=np.uint8)
    for look in range(1, 9):
        expected = per_pixel_recoloured(images, np.random.default_rng([look, 11]))
        assert np.array_equal(recoloured(images, np.random.default_rng([look, 11])), expected)


def test_folded_batch_norms_give_the_same_features() -> None:
    torch.manual_seed(3)
    encoder = CompactEncoder()
    for module in encoder.modules():
        if isinstance(module, torch.nn.BatchNorm2d):  # statistics far from the identity
            module.running_mean.uniform_(-0.5, 0.5)
            module.running_var.uniform_(0.2, 3.0)
            module.weight.data.uniform_(0.5, 1.5)
            module.bias.data.uniform_(-0.3, 0.3)
    encoder = freeze(encoder)
    folded = folded_batch_norms(encoder)
    count = sum(isinstance(m, torch.nn.BatchNorm2d) for m in encoder.modules())
    assert count == 4 and not any(isinstance(m, torch.nn.BatchNorm2d) for m in folded.modules())
    images = to_input(
        np.random.default_rng(5).integers(0, 256, (4, 128, 128, 3), dtype=np.uint8), 128
    )
    with torch.no_grad():
        expected, got = encoder(images), folded(images)
    assert torch.allclose(got, expected, atol=1e-4 * float(expected.abs().max()))
    assert sum(isinstance(m, torch.nn.BatchNorm2d) for m in encoder.modules()) == count


def test_cached_features_hold_every_view_of_every_flight(tmp_path: Path) -> None:
    data = tmp_path / "data"
    make_folder(data, 2, 3)
    files = flight_files(data)
    encoder = load_encoder("compact", write_encoder(tmp_path / "enc.pt"))
    views = training_views(True, 2)
    assert views == [(False, 0), (True, 0), (False, 1), (False, 2)]
    out = np.zeros((4, 12, encoder.feature_size), dtype=np.float16)
    cached_features(encoder, "enc", data, files, [3, 3, 3, 3], views, out)
    for index, path in enumerate(files):
        images = read_flight(path)["image"]
        key = zlib.crc32(str(path.relative_to(data)).encode())
        seen = [
            images,
            images[:, :, ::-1],
            *(recoloured(images, np.random.default_rng([look, key])) for look in (1, 2)),
        ]
        for view, view_images in enumerate(seen):
            with torch.no_grad():
                expected = encoder(to_input(view_images, 128)).flatten(1).numpy()
            got = out[view, 3 * index : 3 * index + 3].astype(np.float32)
            assert np.allclose(got, expected, rtol=2e-3, atol=2e-3 * np.abs(expected).max())
    # Read back from the cache, the same features; a cache of another length is refused.
    again = np.zeros_like(out)
    cached_features(encoder, "enc", data, files, [3, 3, 3, 3], views, again)
    assert np.array_equal(again, out)
    stale = data / "features" / "enc-look2" / files[1].relative_to(data).with_suffix(".npy")
    np.save(stale, out[3, :2])
    with pytest.raises(ValueError, match=r"enc-look2/.*holds 2 samples, its flight 3"):
        cached_features(encoder, "enc", data, files, [3, 3, 3, 3], views, again)


def test_train_model_writes_a_model_its_losses_and_a_feature_cache(tmp_path: Path) -> None:
    data = tmp_path / "data"
    make_folder(data, 6, 4)
    out = tmp_path / "model.pt"
    model = train_model(data, out, write_encoder(tmp_path / "enc.pt"), epochs=3, seed=0)
    assert out.exists() and out.with_suffix(".csv").exists() and out.with_suffix(".png").exists()
    assert not out.with_suffix(".resume.pt").exists()  # removed once the model is written
    rows = list(csv.DictReader(out.with_suffix(".csv").open()))
    assert [int(row["epoch"]) for row in rows] == [1, 2, 3]
    epochs_s = sum(float(row["epoch_s"]) for row in rows)
    assert epochs_s > 0 and model.metadata["train_s"] >= round(epochs_s, 1)
    caches = sorted(path.name for path in (data / "features").iterdir())
    base = caches[0]
    assert caches == [base, f"{base}-look1", f"{base}-look2", f"{base}-mirrored"]
    for cache in caches:
        assert len(list((data / "features" / cache).rglob("*.npy"))) == 12
    assert model.metadata["data"]["samples"] == 48 and model.metadata["colour_copies"] == 2
    assert model.metadata["epochs_run"] == 3 and model.metadata["patience_epochs"] == 0
    losses = [float(row["val_loss"]) for row in rows]
    assert model.metadata["best_epoch"] == 1 + losses.index(min(losses))
    assert model.metadata["batch_size"] == train.BATCH_SIZE
    assert model.metadata["schedule"] == "cosine"
    assert model.metadata["threads"] == torch.get_num_threads()  # torch's default
    # One of the 6 episodes (its two flights of 4 samples) is held out, counted once
    # however many views of each sample the decoder sees.
    assert model.metadata["data"]["validation_samples"] == 8
    look1 = np.load(next((data / "features" / f"{base}-look1").rglob("*.npy")))
    plain = np.load(next((data / "features" / base).rglob("*.npy")))
    assert look1.shape == plain.shape and not np.allclose(look1, plain)
    loaded = load_model(out)
    images = np.random.default_rng(3).integers(0, 256, (2, 128, 128, 3), dtype=np.uint8)
    goal, zeros = np.array([[2.0, 0.5, 0.0], [0.5, -1.0, 0.2]]), np.zeros((2, 3))
    expected = model.predict(images, goal, zeros, np.zeros(2))
    assert np.allclose(loaded.predict(images, goal, zeros, np.zeros(2)), expected, atol=1e-6)


def test_train_model_takes_several_data_folders(tmp_path: Path) -> None:
    first, second = tmp_path / "a", tmp_path / "b"
    make_folder(first, 6, 4)
    make_folder(second, 4, 4)
    encoder = write_encoder(tmp_path / "enc.pt")
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        model = train_model(
            [first, second], tmp_path / "m.pt", encoder, epochs=2, colour_copies=0, threads=1
        )
        assert torch.get_num_threads() == 2  # trained on one thread, then given back
    finally:
        torch.set_num_threads(threads)
    assert model.metadata["threads"] == 1
    assert model.metadata["data"]["samples"] == 48 + 32
    assert model.metadata["data"]["folder"] == [str(first), str(second)]
    assert (second / "features").is_dir()  # each folder keeps its own feature cache
    with pytest.raises(ValueError, match="holds no flight files"):
        train_model([first, tmp_path / "empty"], tmp_path / "n.pt", encoder, epochs=1)


def test_model_file_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"nothing\.pt"):
        load_model(tmp_path / "nothing.pt")
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"\x00" * 64)
    with pytest.raises(ValueError, match=r"corrupt\.pt"):
        load_model(corrupt)
    other = tmp_path / "other.pt"
    torch.save({"format": 99}, other)
    with pytest.raises(ValueError, match=r"other\.pt"):
        load_model(other)


def test_learned_policy_proposes_a_bounded_waypoint() -> None:
    decoder = WaypointDecoder(CompactEncoder().feature_size, DecoderConfig(max_offset_m=1.5))
    policy = LearnedPolicy(WaypointModel("compact", CompactEncoder(), decoder))
    image = np.random.default_rng(0).integers(0, 256, (256, 256, 3), dtype=np.uint8)
    state = VehicleState(0.0, np.zeros(3), np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3))
    observation = Observation(
        0.0,
        Frame(0.0, image),
        np.array([4.0, 0.0, 0.0]),
        np.zeros(3),
        0.0,
        state,
        np.array([4.0, 0.0, 1.0]),
        FlatState.at_rest(np.zeros(3)),
    )
    waypoint = policy.propose(observation)
    assert np.all(np.abs(waypoint.position_m) <= 1.5) and abs(waypoint.yaw_rad) <= np.pi
    with pytest.raises(ValueError, match="camera frame"):
        policy.propose(Observation(**{**observation.__dict__, "image": None}))


def test_augmentation_mirrors_normals_with_the_image() -> None:
    images = torch.zeros(64, 3, 8, 8)
    images[..., :4] = 1.0  # bright left half
    normals = torch.zeros(64, 3, 4, 4)
    normals[:, 0, :, :2] = 1.0  # left half faces +x
    normals[:, 2, :, 2:] = -1.0
    valid = torch.ones(64, 4, 4, dtype=torch.bool)
    out, flipped, _ = augment(images, normals, valid, torch.Generator().manual_seed(0))
    mirrored = out[..., 4:].mean(dim=(1, 2, 3)) > out[..., :4].mean(dim=(1, 2, 3))
    assert 10 < int(mirrored.sum()) < 54  # about half are flipped
    for index in range(64):
        right_faces_minus_x = bool((flipped[index, 0, :, 2:] == -1.0).all())
        assert right_faces_minus_x == bool(mirrored[index])


def test_normals_loss_is_zero_for_the_truth_and_ignores_invalid_pixels() -> None:
    truth = torch.nn.functional.normalize(torch.rand(2, 3, 4, 4), dim=1)
    valid = torch.ones(2, 4, 4, dtype=torch.bool)
    assert float(normals_loss(truth, truth, valid)) < 1e-6
    valid[:, :, 2:] = False
    wrong = truth.clone()
    wrong[..., 2:] *= -1.0
    assert float(normals_loss(wrong, truth, valid)) < 1e-6
    assert NormalsHead()(torch.rand(1, 8, 16, 16)).shape == (1, 3, 32, 32)


def test_normals_of_the_rendered_floor_match_the_camera_pitch() -> None:
    from flight.frames import matrix_to_quat
    from flight.sim_profile import load_sim_profile
    from flight.types import Pose
    from perception.pretrain import _rotation
    from sim.scene_files import load_scene
    from sim.world import SimWorld

    profile = load_sim_profile()
    pitch = np.radians(30.0)  # nose down
    with SimWorld(profile, load_scene("empty"), [0.0, 0.0, 1.0]) as world:
        pose = Pose(0.0, np.array([0.0, 0.0, 1.0]), matrix_to_quat(_rotation(0.0, pitch, 0.0)))
        _, depth = world.camera.render(pose, depth=True)
    assert depth is not None
    camera = profile.camera
    normals, valid = normals_from_depth(depth, camera.horizontal_fov_deg, 0.99 * camera.far_m)
    assert valid[-20:].all() and not valid[:10].any()  # floor below, nothing above the horizon
    expected = np.array([0.0, -np.cos(pitch), -np.sin(pitch)])
    errors_deg = np.degrees(np.arccos(np.clip(normals[valid] @ expected, -1.0, 1.0)))
    assert np.median(errors_deg) < 1.0


def test_views_through_the_deck_keep_the_render_normals_where_its_frame_sees() -> None:
    ideal = pretrain.render_views("room", 3, 5)
    deck = pretrain.render_views("room", 3, 5, camera_model="aideck-mono")
    np.testing.assert_array_equal(deck["normals"], ideal["normals"])  # the same poses
    assert (deck["image"][..., 0] == deck["image"][..., 2]).all()  # monochrome
    assert not (ideal["image"][..., 0] == ideal["image"][..., 2]).all()
    # The QVGA window's band (18 to 24 of the view's 128 rows) has no image: no target.
    assert not deck["valid"][:, :4].any() and not deck["valid"][:, -4:].any()
    assert np.array_equal(deck["valid"][:, 6:26, 1:31], ideal["valid"][:, 6:26, 1:31])
    # The whole array, binned, covers all but the outermost ring of the normals' pixels.
    half = pretrain.render_views("room", 3, 5, camera_model="aideck-color-half")
    assert np.array_equal(half["valid"][:, 1:-1, 1:-1], ideal["valid"][:, 1:-1, 1:-1])


def test_the_mirror_averaged_policy_is_exactly_mirror_symmetric() -> None:
    torch.manual_seed(2)
    decoder = WaypointDecoder(CompactEncoder().feature_size, DecoderConfig(hidden_size=32))
    policy = LearnedPolicy(WaypointModel("compact", CompactEncoder(), decoder))
    image = np.random.default_rng(1).integers(0, 256, (128, 128, 3), dtype=np.uint8)
    state = VehicleState(0.0, np.zeros(3), np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3))

    def observe(
        rgb: np.ndarray, goal: list[float], velocity: list[float], rate: float
    ) -> Observation:
        return Observation(
            0.0,
            Frame(0.0, rgb),
            np.array(goal),
            np.array(velocity),
            rate,
            state,
            np.zeros(3),
            FlatState.at_rest(np.zeros(3)),
        )

    plain = policy.propose(observe(image, [2.0, 0.7, 0.1], [0.3, 0.2, 0.0], 0.3))
    mirrored = policy.propose(
        observe(image[:, ::-1].copy(), [2.0, -0.7, 0.1], [0.3, -0.2, 0.0], -0.3)
    )
    assert np.allclose(mirrored.position_m, plain.position_m * [1.0, -1.0, 1.0], atol=1e-5)
    assert np.isclose(mirrored.yaw_rad, -plain.yaw_rad, atol=1e-5)
    assert abs(plain.position_m[1]) > 1e-4 or abs(plain.yaw_rad) > 1e-4  # not trivially zero


@pytest.mark.parametrize(
    ("command", "flags", "named"),
    [
        (train.main, ["--data", "x", "--out", "m.pt", "--epochs", "0"], "--epochs"),
        (train.main, ["--data", "x", "--out", "m.pt", "--val-fraction", "1"], "--val-fraction"),
        (train.main, ["--data", "x", "--out", "m.pt", "--val-fraction", "0"], "--val-fraction"),
        (train.main, ["--data", "x", "--out", "m.pt", "--colour-copies", "-1"], "--colour-copies"),
        (train.main, ["--data", "x", "--out", "m.pt", "--patience", "-1"], "--patience"),
        (train.main, ["--data", "x", "--out", "m.pt", "--threads", "0"], "--threads"),
        (train.main, ["--data", "x", "--out", "m.pt", "--schedule", "linear"], "--schedule"),
        (pretrain.main, ["--views", "zero"], "--views"),
        (pretrain.main, ["--repaint", "2"], "--repaint"),
    ],
)
def test_bad_training_flags_are_named_in_one_line(
    command: Callable[[list[str]], int],
    flags: list[str],
    named: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        command([*flags, "--out", str(tmp_path / "out")] if command is pretrain.main else flags)
    assert exit_info.value.code == 2
    error = capsys.readouterr().err
    assert named in error and len(error.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()
