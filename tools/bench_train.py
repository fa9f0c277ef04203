"""Benchmark of ``perception.train`` on a synthetic data folder, old code against new.

``python -m tools.bench train [--samples N]`` writes N samples (default the shipped
model's 213,511) as flights of 25 in ``perception.dataset``'s layout to a temporary
folder: random but valid labels and 128 x 128 images of random 8-pixel blocks with a
noisy band, which compress to about the 13 kB of a rendered image. In the same process
it then times ``perception/train.py`` as it was before the speed-up (``BASELINE_COMMIT``,
read with git) against the current one, alternating the two to even out the load of a
shared machine:

- ``encode_old_s``, ``encode_new_s``: encoding every sample's four views (as recorded,
  mirrored, two recoloured looks) with nothing cached, in chunks of flights, old then new;
- ``load_cached_old_s``, ``load_cached_new_s``: reading every view back from the cache;
- ``setup_old_s``, ``setup_new_s``: ``train_decoder``'s set-up before its first epoch
  (input statistics; the new code also standardises every input once), medians;
- ``epoch_old_s``, ``epoch_new_s``: one epoch (training and validation), medians, both
  on torch's default threads (``default_threads``); ``epoch_old_1_thread_s`` and
  ``epoch_new_1_thread_s`` both on one;
- ``*_ratio``: old over new (``epoch_1_thread_ratio``: both on one thread);
- ``projected_*_s``: for the shipped model's 213,511 samples (the figures scaled by
  213,511 / N), the old code's 40 epochs and the new code's ``DECODER_EPOCHS`` (20,
  cosine; the validation loss they keep is compared in docs/results.md):
  ``from_scratch`` encodes every sample,
  ``shipped_run`` only the 55,302 of the two folders the shipped run had not cached and
  reads the rest from the cache (the 1,644.7 s of ``perception/models/learned.json``
  were measured that way);
- ``shipped_run_ratio``: the old projection over the new; ``shipped_run_scaled_new_s``
  the 1,644.7 s divided by it (load on the machine slows both codes, the old one's two
  threads most, so a loaded run overstates the ratio);
- ``load_1min_start``, ``load_1min_end``: the machine's load average around the run.

The validation split holds the shipped run's share of the samples (86,312 of 213,511),
so an epoch's training and validation rows are in its proportion.
"""

from __future__ import annotations

import itertools
import math
import os
import statistics
import subprocess
import tempfile
import time
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

SHIPPED_SAMPLES = 213_511  # perception/models/learned.json
SHIPPED_VALIDATION_SAMPLES = 86_312
SHIPPED_UNCACHED_SAMPLES = 55_302  # runs/dagger-wb-iter5 and -iter5b: 213,511 - 158,209
SHIPPED_EPOCHS = 40
SHIPPED_TRAIN_S = 1644.7  # its train_s, measured by the old code on this machine
BASELINE_COMMIT = "53eb444"  # perception/train.py before the speed-up
FLIGHT_SAMPLES = 25  # the shipped data hold 24.5 samples a flight
ENCODE_CHUNKS = 6  # alternations of the old and the new encoding
EPOCH_REPEATS = 3  # one-epoch trainings of each code path


def run(samples: str = str(SHIPPED_SAMPLES)) -> dict[str, float]:
    """The figures above for ``samples`` synthetic samples."""
    import torch

    from perception import train
    from perception.dataset import flight_files, load_samples
    from perception.encoders import load_encoder
    from perception.files import DECODER_EPOCHS, DEFAULT_ENCODER
    from perception.network import state_vector

    count = int(samples)
    load_start = os.getloadavg()[0]
    default_threads = torch.get_num_threads()
    old = _baseline_module()
    encoder = load_encoder("compact", DEFAULT_ENCODER)
    views = train.training_views(True, train.COLOUR_COPIES)
    with tempfile.TemporaryDirectory(prefix="bench-train-") as folder:
        data = Path(folder)
        started_s = time.perf_counter()
        _write_data(data, count, np.random.default_rng(0))
        write_s = time.perf_counter() - started_s
        files = flight_files(data)
        loaded = load_samples(files)
        counts = np.bincount(loaded.flight, minlength=len(files))

        def encode_old(chunk: list[Path]) -> None:
            for mirrored, look in views:
                old.cached_features(encoder, "old", data, chunk, mirrored, look)

        def encode_new(chunk: list[Path], chunk_counts: np.ndarray, out: np.ndarray) -> None:
            train.cached_features(encoder, "new", data, chunk, chunk_counts.tolist(), views, out)

        encode_s = {"old": 0.0, "new": 0.0}
        bounds = np.linspace(0, len(files), ENCODE_CHUNKS + 1).astype(int)
        for first, last in itertools.pairwise(bounds):  # nothing cached: each encodes
            chunk, chunk_counts = files[first:last], counts[first:last]
            shape = (len(views), int(chunk_counts.sum()), encoder.feature_size)
            scratch = np.empty(shape, dtype=np.float16)
            with train.torch_threads(default_threads):
                encode_s["old"] += _seconds(encode_old, chunk)
            with train.torch_threads(default_threads):
                encode_s["new"] += _seconds(encode_new, chunk, chunk_counts, scratch)
        features = np.empty((len(views) * len(loaded), encoder.feature_size), dtype=np.float16)
        with train.torch_threads(default_threads):  # everything cached: each reads
            load_old_s = _seconds(encode_old, files)
        with train.torch_threads(default_threads):
            by_view = features.reshape(len(views), len(loaded), -1)
            load_new_s = _seconds(encode_new, files, counts, by_view)
    state = np.tile(
        state_vector(loaded.goal_heading_m, loaded.velocity_heading_mps, loaded.yaw_rate_radps),
        (len(views), 1),
    )
    targets = np.tile(loaded.expert_waypoint, (len(views), 1))
    share = SHIPPED_VALIDATION_SAMPLES / SHIPPED_SAMPLES
    validation = np.tile(train.validation_mask(loaded, share, 0), len(views))
    arrays = (features, state, targets, validation, 1, 0)
    runs = {
        "old": (old.train_decoder, default_threads),
        "old_1_thread": (old.train_decoder, 1),
        "new": (train.train_decoder, default_threads),
        "new_1_thread": (train.train_decoder, 1),
    }
    timings: dict[str, list[tuple[float, float]]] = {name: [] for name in runs}
    for _ in range(EPOCH_REPEATS):
        for name, (train_decoder, threads) in runs.items():
            with train.torch_threads(threads):
                timings[name].append(_one_epoch(train_decoder, arrays))
    setup = {name: statistics.median(s for s, _ in rows) for name, rows in timings.items()}
    epoch = {name: statistics.median(e for _, e in rows) for name, rows in timings.items()}
    scale = SHIPPED_SAMPLES / count
    figures = {
        "samples": float(count),
        "flights": float(len(files)),
        "default_threads": float(default_threads),
        "write_data_s": write_s,
        "encode_old_s": encode_s["old"],
        "encode_new_s": encode_s["new"],
        "encode_ratio": encode_s["old"] / encode_s["new"],
        "load_cached_old_s": load_old_s,
        "load_cached_new_s": load_new_s,
        "setup_old_s": setup["old"],
        "setup_new_s": setup["new"],
        "epoch_old_s": epoch["old"],
        "epoch_old_1_thread_s": epoch["old_1_thread"],
        "epoch_new_s": epoch["new"],
        "epoch_new_1_thread_s": epoch["new_1_thread"],
        "epoch_ratio": epoch["old"] / epoch["new"],
        "epoch_1_thread_ratio": epoch["old_1_thread"] / epoch["new_1_thread"],
    }
    loads_s = {"old": load_old_s, "new": load_new_s}
    for name, epochs in (("old", SHIPPED_EPOCHS), ("new", DECODER_EPOCHS)):
        training_s = scale * (setup[name] + epochs * epoch[name])
        encode_per_sample_s, load_per_sample_s = encode_s[name] / count, loads_s[name] / count
        figures[f"projected_from_scratch_{name}_s"] = (
            training_s + encode_per_sample_s * SHIPPED_SAMPLES
        )
        figures[f"projected_shipped_run_{name}_s"] = (
            training_s
            + encode_per_sample_s * SHIPPED_UNCACHED_SAMPLES
            + load_per_sample_s * (SHIPPED_SAMPLES - SHIPPED_UNCACHED_SAMPLES)
        )
    ratio = figures["projected_shipped_run_old_s"] / figures["projected_shipped_run_new_s"]
    figures["shipped_run_ratio"] = ratio
    figures["shipped_run_scaled_new_s"] = SHIPPED_TRAIN_S / ratio
    figures["load_1min_start"], figures["load_1min_end"] = load_start, os.getloadavg()[0]
    return figures


def _seconds(call: Callable[..., object], *args: Any) -> float:
    """Wall seconds of ``call(*args)``."""
    started_s = time.perf_counter()
    call(*args)
    return time.perf_counter() - started_s


def _one_epoch(train_decoder: Any, arrays: tuple[Any, ...]) -> tuple[float, float]:
    """Set-up and epoch seconds of one single-epoch ``train_decoder(*arrays)``."""
    started_s = time.perf_counter()
    _, history = train_decoder(*arrays)
    epoch_s = time.perf_counter() - started_s
    return epoch_s - history[0]["epoch_s"], history[0]["epoch_s"]


def _baseline_module() -> types.ModuleType:
    """``perception/train.py`` at ``BASELINE_COMMIT``, as a module of its own.

    Raises:
        RuntimeError: git cannot show that file (not a clone with that history).
    """
    root = Path(__file__).resolve().parents[1]
    shown = subprocess.run(
        ["git", "show", f"{BASELINE_COMMIT}:perception/train.py"],
        cwd=root,
        capture_output=True,
        text=True,
    )
    if shown.returncode != 0:
        raise RuntimeError(f"the baseline needs git history: {shown.stderr.strip()}")
    module = types.ModuleType("perception_train_baseline")
    exec(compile(shown.stdout, f"{BASELINE_COMMIT}:perception/train.py", "exec"), module.__dict__)
    return module


def _write_data(root: Path, samples: int, rng: np.random.Generator) -> None:
    """``samples`` synthetic samples as flights of ``FLIGHT_SAMPLES`` (both directions of
    an episode in a row) under ``root/round_0/``, with a manifest."""
    from perception.dataset import EXTRA_VIEW, FLOWN_BY_EXPERT, flight_path, write_flight

    for index in range(math.ceil(samples / FLIGHT_SAMPLES)):
        count = min(FLIGHT_SAMPLES, samples - index * FLIGHT_SAMPLES)
        scene = f"synthetic_{index // 2 % 4}"
        episode = f"{index // 200:03d}-{index // 2 % 100:04d}-{'fr'[index % 2]}"
        coarse = rng.integers(0, 256, (count, 16, 16, 3), dtype=np.uint8)
        images = np.stack(
            [cv2.resize(c, (128, 128), interpolation=cv2.INTER_NEAREST) for c in coarse]
        )
        band = images[:, 96:].astype(np.int16) + rng.integers(-8, 9, (count, 32, 128, 3))
        images[:, 96:] = np.clip(band, 0, 255).astype(np.uint8)
        quaternion = rng.normal(size=(count, 4))
        arrays = {
            "image": images,
            "goal_heading_m": rng.uniform(-4.0, 4.0, (count, 3)).astype(np.float32),
            "velocity_heading_mps": rng.normal(0.0, 0.3, (count, 3)).astype(np.float32),
            "yaw_rate_radps": rng.normal(0.0, 0.3, count).astype(np.float32),
            "expert_waypoint": np.column_stack(
                [rng.uniform(-1.5, 1.5, (count, 3)), rng.uniform(-np.pi, np.pi, count)]
            ).astype(np.float32),
            "flown_by": np.where(np.arange(count) % 3, EXTRA_VIEW, FLOWN_BY_EXPERT).astype(
                np.uint8
            ),
            "step": (np.arange(count) // 3).astype(np.int32),
            "position_m": rng.uniform(-3.0, 3.0, (count, 3)),
            "quat_xyzw": quaternion / np.linalg.norm(quaternion, axis=1, keepdims=True),
            "plan_start": rng.normal(0.0, 0.2, (count, 14)),
        }
        meta = {"scene": scene, "episode": episode, "seed": index, "round": 0}
        write_flight(flight_path(root, 0, scene, episode), arrays, meta)
