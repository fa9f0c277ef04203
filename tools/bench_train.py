"""Benchmark of ``perception.train`` on a synthetic data folder, old code against new.

``python -m tools.bench train [--samples N]`` writes N samples (default the shipped
model's 213,511) as flights of 25 in ``perception.dataset``'s layout to a temporary
folder: random but valid labels and 128 x 128 images of random 8-pixel blocks with a
noisy band, which compress to about the 13 kB of a rendered image. In the same process
it then times ``perception/train.py`` as it was before the speed-up (``BASELINE_COMMIT``,
checked out beside the tree with ``git worktree`` and run there by
``tools/bench_train_baseline.py``, one measurement a process) against the current one,
alternating the two to even out the load of a shared machine:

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
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tools.worktree import ROOT, checked_out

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
    encoder = load_encoder("compact", DEFAULT_ENCODER)
    views = train.training_views(True, train.COLOUR_COPIES)
    with tempfile.TemporaryDirectory(prefix="bench-train-") as folder:
        data = Path(folder) / "data"
        started_s = time.perf_counter()
        _write_data(data, count, np.random.default_rng(0))
        write_s = time.perf_counter() - started_s
        files = flight_files(data)
        loaded = load_samples(files)
        counts = np.bincount(loaded.flight, minlength=len(files))
        with checked_out({"baseline": BASELINE_COMMIT}, Path(folder)) as trees:
            old = _Baseline(trees["baseline"], data, views)

            def encode_new(chunk: list[Path], chunk_counts: np.ndarray, out: np.ndarray) -> None:
                train.cached_features(
                    encoder, "new", data, chunk, chunk_counts.tolist(), views, out
                )

            encode_s = {"old": 0.0, "new": 0.0}
            bounds = np.linspace(0, len(files), ENCODE_CHUNKS + 1).astype(int)
            for first, last in itertools.pairwise(bounds):  # nothing cached: each encodes
                chunk, chunk_counts = files[first:last], counts[first:last]
                shape = (len(views), int(chunk_counts.sum()), encoder.feature_size)
                scratch = np.empty(shape, dtype=np.float16)
                encode_s["old"] += old.encode_s(chunk, default_threads)
                with train.torch_threads(default_threads):
                    encode_s["new"] += _seconds(encode_new, chunk, chunk_counts, scratch)
            features = np.empty((len(views) * len(loaded), encoder.feature_size), dtype=np.float16)
            load_old_s = old.encode_s(files, default_threads)  # everything cached: each reads
            with train.torch_threads(default_threads):
                by_view = features.reshape(len(views), len(loaded), -1)
                load_new_s = _seconds(encode_new, files, counts, by_view)
            state = np.tile(
                state_vector(
                    loaded.goal_heading_m, loaded.velocity_heading_mps, loaded.yaw_rate_radps
                ),
                (len(views), 1),
            )
            targets = np.tile(loaded.expert_waypoint, (len(views), 1))
            share = SHIPPED_VALIDATION_SAMPLES / SHIPPED_SAMPLES
            validation = np.tile(train.validation_mask(loaded, share, 0), len(views))
            old.save_arrays(features, state, targets, validation)
            arrays = (features, state, targets, validation, 1, 0)
            runs: dict[str, Callable[[], tuple[float, float]]] = {
                "old": lambda: old.epoch_s(default_threads),
                "old_1_thread": lambda: old.epoch_s(1),
                "new": lambda: _one_epoch(arrays, default_threads),
                "new_1_thread": lambda: _one_epoch(arrays, 1),
            }
            timings: dict[str, list[tuple[float, float]]] = {name: [] for name in runs}
            for _ in range(EPOCH_REPEATS):
                for name, one_epoch in runs.items():
                    timings[name].append(one_epoch())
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


def _one_epoch(arrays: tuple[Any, ...], threads: int) -> tuple[float, float]:
    """Set-up and epoch seconds of one single-epoch ``train_decoder(*arrays)`` on
    ``threads`` of torch's."""
    from perception import train

    with train.torch_threads(threads):
        started_s = time.perf_counter()
        _, history = train.train_decoder(*arrays)
        epoch_s = time.perf_counter() - started_s
    return epoch_s - history[0]["epoch_s"], history[0]["epoch_s"]


class _Baseline:
    """The old ``perception/train.py`` in its own checkout, one measurement a process
    (``tools/bench_train_baseline.py``)."""

    def __init__(self, tree: Path, data: Path, views: list[tuple[bool, int]]) -> None:
        self._tree, self._data, self._views = tree, data, views
        self._arrays = data.parent / "arrays.npz"
        self._source = (ROOT / "tools" / "bench_train_baseline.py").read_text()

    def encode_s(self, files: list[Path], threads: int) -> float:
        """Seconds for every view of ``files`` (encoded, or read from the cache)."""
        views = json.dumps([[mirrored, look] for mirrored, look in self._views])
        paths = [str(path) for path in files]
        return float(self._run("encode", str(self._data), str(threads), views, *paths)["seconds"])

    def save_arrays(
        self, features: np.ndarray, state: np.ndarray, targets: np.ndarray, validation: np.ndarray
    ) -> None:
        """The inputs of ``train_decoder`` its epochs train on."""
        np.savez(
            self._arrays, features=features, state=state, targets=targets, validation=validation
        )

    def epoch_s(self, threads: int) -> tuple[float, float]:
        """Set-up and epoch seconds of one epoch on the saved arrays."""
        figures = self._run("epoch", str(self._arrays), str(threads))
        return float(figures["setup_s"]), float(figures["epoch_s"])

    def _run(self, *args: str) -> dict[str, float]:
        done = subprocess.run(
            [sys.executable, "-c", self._source, *args],
            cwd=self._tree,
            capture_output=True,
            text=True,
        )
        if done.returncode != 0:
            raise RuntimeError(f"the baseline's {args[0]} failed: {done.stderr.strip()[-2000:]}")
        return dict(json.loads(done.stdout.strip().splitlines()[-1]))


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
