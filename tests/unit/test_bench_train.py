"""tools.bench train: its synthetic data folder is one perception.train reads."""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np

from perception.dataset import STATE_ARRAYS, flight_files, load_samples, read_flight
from perception.train import validation_mask
from tools.bench_train import (
    FLIGHT_SAMPLES,
    SHIPPED_SAMPLES,
    SHIPPED_VALIDATION_SAMPLES,
    _write_data,
)


def test_the_synthetic_folder_holds_the_samples_in_the_dataset_layout(tmp_path: Path) -> None:
    _write_data(tmp_path, 21 * FLIGHT_SAMPLES + 7, np.random.default_rng(0))
    files = flight_files(tmp_path)
    assert len(files) == 22
    samples = load_samples(files)
    assert len(samples) == 21 * FLIGHT_SAMPLES + 7
    assert sorted(np.bincount(samples.flight).tolist()) == [7] + [FLIGHT_SAMPLES] * 21
    first = read_flight(files[0])
    assert first["image"].shape == (FLIGHT_SAMPLES, 128, 128, 3)
    assert first["image"].dtype == np.uint8 and first["round"] == 0
    assert all(name in first for name in STATE_ARRAYS)
    assert np.allclose(np.linalg.norm(first["quat_xyzw"], axis=1), 1.0)
    # Images compress like rendered ones (about 13 kB of 49 kB), not like noise.
    compressed = len(zlib.compress(first["image"].tobytes(), 6)) / FLIGHT_SAMPLES
    assert 6_000 < compressed < 25_000
    # Both directions of an episode: the validation split keeps them on one side.
    names = {path.stem for path in files}
    assert all(name[:-1] + "r" in names for name in names if name.endswith("f"))
    share = SHIPPED_VALIDATION_SAMPLES / SHIPPED_SAMPLES
    held_out = validation_mask(samples, share, 0)
    per_flight = [bool(held_out[samples.flight == index][0]) for index in range(len(files))]
    by_name = dict(zip((path.stem for path in files), per_flight, strict=True))
    assert all(by_name[name] == by_name[name[:-1] + "r"] for name in by_name if name[-1] == "f")
