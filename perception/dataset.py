"""The DAgger dataset on disk: one file per flight, grouped by round and scene.

Layout of a data folder (``tools.datagen --out DIR``)::

    DIR/manifest.json                      settings, seed, per-round sample counts
    DIR/round_R/SCENE/BBB-IIII-D.npz       one flight: batch BBB, episode IIII, direction D
                                           (f: start to goal, r: goal to start)
    DIR/models/round_R.pt                  the network trained after round R (none with
                                           ``--network``: that model flies every round)
    DIR/features/ENCODER/round_R/SCENE/BBB-IIII-D.npy   cached encoder features (float16)

A flight file is written once, atomically, when the flight ends; a flight is done if
and only if its file exists, which is what makes generation resumable. Arrays per
sample (N of them, one per decision step and per extra view):

- ``image`` (N, S, S, 3) uint8: the image exactly as the network sees it;
- ``goal_heading_m`` (N, 3), ``velocity_heading_mps`` (N, 3), ``yaw_rate_radps`` (N,);
- ``expert_waypoint`` (N, 4): the expert's ``[x, y, z, yaw]`` (heading frame);
- ``flown_by`` (N,) uint8: who chose the step's waypoint (0 expert, 1 network), or
  2 for an extra view rendered beside the flown pose (not flown);
- ``step`` (N,) int32: the decision step within the flight;

the state each label was computed at (float64, world frame), so that a flight can be
labelled again offline by another expert (``tools.relabel``):

- ``position_m`` (N, 3) and ``quat_xyzw`` (N, 4): the pose the sample was seen from;
- ``plan_start`` (N, 14): the setpoint state the expert planned from, as
  ``[position 3, velocity 3, acceleration 3, jerk 3, yaw, yaw rate]``;

and per flight the scalars ``scene``, ``episode`` (``BBB-IIII-D``), ``seed`` and ``round``
and the goal ``goal_m`` (3,). Flights written before the state was stored lack the state
arrays and ``goal_m``; they train as well but cannot be relabelled.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flight.atomic_write import atomic_write, is_partial
from flight.types import FlatState

SAMPLE_DTYPES: dict[str, type[np.generic]] = {
    "image": np.uint8,
    "goal_heading_m": np.float32,
    "velocity_heading_mps": np.float32,
    "yaw_rate_radps": np.float32,
    "expert_waypoint": np.float32,
    "flown_by": np.uint8,
    "step": np.int32,
}
SAMPLE_ARRAYS = tuple(SAMPLE_DTYPES)
STATE_DTYPES: dict[str, type[np.generic]] = {
    "position_m": np.float64,
    "quat_xyzw": np.float64,
    "plan_start": np.float64,
}
STATE_ARRAYS = tuple(STATE_DTYPES)
RECORDED_DTYPES = SAMPLE_DTYPES | STATE_DTYPES  # what tools.datagen writes per sample
FLOWN_BY_EXPERT, FLOWN_BY_NETWORK, EXTRA_VIEW = 0, 1, 2
MANIFEST = "manifest.json"


def flight_path(data_dir: Path, round_index: int, scene: str, episode: str) -> Path:
    """Where the flight ``episode`` of ``round_index`` in ``scene`` is stored."""
    return Path(data_dir) / f"round_{round_index}" / scene / f"{episode}.npz"


def plan_start_row(start: FlatState) -> np.ndarray:
    """A plan start as a ``plan_start`` row (14,)."""
    vectors = (start.position_m, start.velocity_mps, start.acceleration_mps2, start.jerk_mps3)
    return np.concatenate([*vectors, [start.yaw_rad, start.yaw_rate_radps]])


def plan_start_from_row(row: np.ndarray) -> FlatState:
    """The plan start of a ``plan_start`` row (14,); snap and yaw acceleration are zero."""
    return FlatState(
        row[0:3],
        row[3:6],
        row[6:9],
        row[9:12],
        yaw_rad=float(row[12]),
        yaw_rate_radps=float(row[13]),
    )


def write_flight(path: Path, samples: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
    """Write one flight atomically (a temporary file renamed into place).

    The state arrays (:data:`STATE_ARRAYS`) are optional, but all or none.

    Raises:
        ValueError: an array is missing or the arrays disagree in length.
    """
    names = [*SAMPLE_ARRAYS, *(STATE_ARRAYS if any(n in samples for n in STATE_ARRAYS) else ())]
    missing = [name for name in names if name not in samples]
    if missing:
        raise ValueError(f"flight samples lack {', '.join(missing)}")
    lengths = {len(samples[name]) for name in names}
    if len(lengths) != 1:
        raise ValueError(f"flight arrays differ in length: {sorted(lengths)}")
    arrays: dict[str, Any] = {name: samples[name] for name in names}
    arrays.update({key: np.asarray(value) for key, value in meta.items()})
    with atomic_write(path) as partial:
        write_npz(partial, arrays)


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez_compressed``'s file (read by ``np.load``), deflated at the fastest level:
    2.3x faster on camera images, 7 % larger. Its bytes depend only on the arrays."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as archive:
        for name, array in arrays.items():
            with archive.open(f"{name}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)


def read_flight(path: Path) -> dict[str, Any]:
    """One flight's arrays and scalars."""
    with np.load(path, allow_pickle=False) as data:
        return {key: data[key] if data[key].ndim else data[key].item() for key in data.files}


def flight_files(data_dir: Path) -> list[Path]:
    """Every finished flight file under ``data_dir``, in a fixed order."""
    return sorted(path for path in Path(data_dir).glob("round_*/*/*.npz") if not is_partial(path))


def count_samples(files: list[Path]) -> int:
    """Samples in ``files`` (reads only the step arrays)."""
    total = 0
    for path in files:
        with np.load(path, allow_pickle=False) as data:
            total += len(data["step"])
    return total


@dataclass(frozen=True)
class Samples:
    """Samples of many flights, without images (those stay on disk).

    Attributes:
        goal_heading_m, velocity_heading_mps, yaw_rate_radps, expert_waypoint,
        flown_by: as in a flight file, concatenated.
        flight: (N,) index into ``files`` of each sample's flight.
        files: the flight files, in order.
    """

    goal_heading_m: np.ndarray
    velocity_heading_mps: np.ndarray
    yaw_rate_radps: np.ndarray
    expert_waypoint: np.ndarray
    flown_by: np.ndarray
    flight: np.ndarray
    files: list[Path]

    def __len__(self) -> int:
        return len(self.flight)


def load_samples(files: list[Path]) -> Samples:
    """The non-image arrays of ``files``."""
    parts: dict[str, list[np.ndarray]] = {name: [] for name in SAMPLE_ARRAYS if name != "image"}
    flight: list[np.ndarray] = []
    for index, path in enumerate(files):
        with np.load(path, allow_pickle=False) as data:
            for name in parts:
                parts[name].append(data[name])
            flight.append(np.full(len(data["step"]), index, dtype=np.int32))
    joined = {
        name: np.concatenate(arrays) if arrays else np.zeros(0) for name, arrays in parts.items()
    }
    return Samples(
        goal_heading_m=joined["goal_heading_m"].reshape(-1, 3),
        velocity_heading_mps=joined["velocity_heading_mps"].reshape(-1, 3),
        yaw_rate_radps=joined["yaw_rate_radps"].reshape(-1),
        expert_waypoint=joined["expert_waypoint"].reshape(-1, 4),
        flown_by=joined["flown_by"].reshape(-1),
        flight=np.concatenate(flight) if flight else np.zeros(0, dtype=np.int32),
        files=list(files),
    )


def read_manifest(data_dir: Path) -> dict[str, Any]:
    """The data folder's manifest, or an empty dict when there is none yet."""
    path = Path(data_dir) / MANIFEST
    return json.loads(path.read_text()) if path.exists() else {}


def write_manifest(data_dir: Path, manifest: dict[str, Any]) -> None:
    """Write the manifest atomically."""
    with atomic_write(Path(data_dir) / MANIFEST) as partial:
        partial.write_text(json.dumps(manifest, indent=2) + "\n")
