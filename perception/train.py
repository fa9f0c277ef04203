"""``python -m perception.train``: train the waypoint decoder on a DAgger data folder.

The paper's recipe: MSE on the expert's ``[x, y, z, yaw]``, AdamW at lr 1e-4 and weight
decay 1e-2. The encoder is frozen, so each image is encoded once and its features are
cached beside the data (``DIR/features/ENCODER/...``, see ``perception.dataset``); the
validation split is by episode (both directions of an episode fall on the same side).
Losses per epoch go to ``OUT.csv`` and ``OUT.png``; the weights of the epoch with the
lowest validation loss are kept. After every epoch the training state is saved to
``OUT.resume.pt``, so an interrupted training resumes at its next epoch when run again
with the same data and settings (and gives the model an uninterrupted one would); the
file is removed once the model is written.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import sys
import time
import zlib
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch

from flight.atomic_write import atomic_write
from flight.cli import ArgumentParser, at_least, fraction, write_json
from perception.dataset import Samples, flight_files, load_samples, read_manifest
from perception.encoders import DEFAULT_ENCODER, ENCODER_KINDS, Encoder, load_encoder, to_input
from perception.files import file_sha256
from perception.model import WaypointModel
from perception.network import (
    DEFAULT_DECODER,
    DecoderConfig,
    WaypointDecoder,
    encode_waypoints,
    mirror_inputs,
    mirror_waypoints,
    state_vector,
)
from tools.progress import ProgressBar

LEARNING_RATE = 1e-4  # the paper's
WEIGHT_DECAY = 1e-2  # the paper's
BATCH_SIZE = 256
COLOUR_COPIES = 2  # recoloured copies of every sample (the shipped model's setting)


def recoloured(images: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """uint8 RGB images (N, H, W, 3) in one random new look: colour channels swapped, hue
    turned, and a gamma and a gain per channel."""
    shape = images.shape
    swapped = np.ascontiguousarray(images[..., rng.permutation(3)]).reshape(-1, shape[2], 3)
    hsv = cv2.cvtColor(swapped, cv2.COLOR_RGB2HSV)
    hsv[..., 0] = ((hsv[..., 0].astype(np.int32) + int(rng.integers(0, 180))) % 180).astype(
        np.uint8
    )
    rgb = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB).reshape(shape).astype(np.float32) / 255.0
    rgb = rgb ** rng.uniform(0.6, 1.6, 3) * rng.uniform(0.6, 1.3, 3)
    return (np.clip(rgb, 0.0, 1.0) * 255.0).astype(np.uint8)


def cached_features(
    encoder: Encoder,
    encoder_id: str,
    data_dir: Path,
    files: list[Path],
    mirrored: bool = False,
    look: int = 0,
) -> np.ndarray:
    """Features (N, F) float16 of every sample of ``files``, encoding only new flights.

    With ``mirrored`` the features are those of the left-right mirrored images; with
    ``look`` k > 0 those of the images :func:`recoloured` in look k of each flight (the
    same look every time for a flight and k).
    """
    name = encoder_id + ("-mirrored" if mirrored else "") + (f"-look{look}" if look else "")
    root = Path(data_dir) / "features" / name
    parts = []
    todo = [path for path in files if not _feature_path(root, data_dir, path).exists()]
    bar = ProgressBar(f"encode {name}", len(files), done=len(files) - len(todo))
    for path in files:
        target = _feature_path(root, data_dir, path)
        if not target.exists():
            with np.load(path) as data:
                images = data["image"][:, :, ::-1] if mirrored else data["image"]
            if look:
                flight_key = zlib.crc32(str(path.relative_to(data_dir)).encode())
                images = recoloured(images, np.random.default_rng([look, flight_key]))
            with torch.no_grad():
                features = [
                    encoder(to_input(images[i : i + 128], encoder.input_size_px)).flatten(1)
                    for i in range(0, len(images), 128)
                ]
            array = torch.cat(features).numpy().astype(np.float16)
            with atomic_write(target) as partial:
                np.save(partial, array)
            bar.advance()
        parts.append(np.load(target))
    bar.close()
    return np.concatenate(parts)


def _feature_path(root: Path, data_dir: Path, flight: Path) -> Path:
    return (root / flight.relative_to(data_dir)).with_suffix(".npy")


def encoder_id(checkpoint: Path) -> str:
    """A short name for an encoder's weights (the start of their SHA-256)."""
    return hashlib.sha256(Path(checkpoint).read_bytes()).hexdigest()[:12]


def validation_mask(samples: Samples, fraction: float, seed: int) -> np.ndarray:
    """(N,) True for samples whose episode falls in the validation split (never all).

    An episode is its scene folder and file name without the ``-f``/``-r`` view suffix,
    so one episode name in several rounds or data folders falls in one split.
    """
    keys = [f"{path.parent.name}/{path.stem[:-2]}" for path in samples.files]  # drop -f / -r
    unique = sorted(set(keys))
    rng = np.random.default_rng(seed)
    count = min(max(1, round(fraction * len(unique))), len(unique) - 1)  # keep one to train on
    chosen = set(rng.permutation(unique)[:count].tolist())
    per_flight = np.array([key in chosen for key in keys])
    return per_flight[samples.flight]


def train_decoder(
    features: np.ndarray,
    state: np.ndarray,
    targets: np.ndarray,
    validation: np.ndarray,
    epochs: int,
    seed: int,
    config: DecoderConfig = DEFAULT_DECODER,
    resume_path: Path | None = None,
) -> tuple[WaypointDecoder, list[dict[str, float]]]:
    """Train a decoder on waypoints ``targets`` (N, 4); it and the per-epoch ``train_loss``
    and ``val_loss`` (MSE of ``[x, y, z, cos yaw, sin yaw]``).

    Each epoch's row also holds its wall time ``epoch_s``. With ``resume_path`` the state
    after every epoch (weights, optimiser, random number generators, the rows) is written
    there, and a state found there is continued from.

    Raises:
        ValueError: the state at ``resume_path`` belongs to other data or settings.
    """
    fingerprint = _fingerprint(features, state, targets, validation, epochs, seed, config)
    torch.manual_seed(seed)
    x = torch.from_numpy(features)
    s = torch.from_numpy(state)
    y = torch.from_numpy(encode_waypoints(targets))
    train_index = torch.from_numpy(np.flatnonzero(~validation))
    val_index = torch.from_numpy(np.flatnonzero(validation))
    decoder = WaypointDecoder(features.shape[1], config)
    decoder.set_input_statistics(torch.cat([x[train_index].float(), s[train_index]], dim=1))
    optimiser = torch.optim.AdamW(decoder.parameters(), lr=LEARNING_RATE, weight_decay=WEIGHT_DECAY)
    generator = torch.Generator().manual_seed(seed)
    history: list[dict[str, float]] = []
    best_loss, best_state = float("inf"), decoder.state_dict()
    first_epoch = 0
    if resume_path is not None and resume_path.exists():
        saved = torch.load(resume_path, weights_only=False)
        if saved["fingerprint"] != fingerprint:
            raise ValueError(
                f"{resume_path} holds the state of a training on other data or settings: "
                "delete it to start afresh"
            )
        decoder.load_state_dict(saved["decoder"])
        optimiser.load_state_dict(saved["optimiser"])
        generator.set_state(saved["generator"])
        torch.set_rng_state(saved["torch_rng"])
        history, best_loss, best_state = saved["history"], saved["best_loss"], saved["best"]
        first_epoch = len(history)
        print(f"resumed from {resume_path} after epoch {first_epoch}", file=sys.stderr)
    for epoch in range(first_epoch, epochs):
        epoch_started_s = time.monotonic()
        decoder.train()
        order = train_index[torch.randperm(len(train_index), generator=generator)]
        total = 0.0
        for start in range(0, len(order), BATCH_SIZE):
            batch = order[start : start + BATCH_SIZE]
            loss = torch.nn.functional.mse_loss(
                decoder.encoded(x[batch].float(), s[batch]), y[batch]
            )
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += loss.item() * len(batch)
        train_loss = total / max(len(order), 1)
        val_loss = _mse(decoder, x, s, y, val_index) if len(val_index) else train_loss
        history.append(
            {
                "epoch": epoch + 1,
                "train_loss": train_loss,
                "val_loss": val_loss,
                "epoch_s": round(time.monotonic() - epoch_started_s, 2),
            }
        )
        print(
            f"epoch {epoch + 1}/{epochs}: train {train_loss:.4f} val {val_loss:.4f}",
            file=sys.stderr,
        )
        if val_loss < best_loss:
            best_loss = val_loss
            best_state = {k: v.clone() for k, v in decoder.state_dict().items()}
        if resume_path is not None:
            progress = {
                "fingerprint": fingerprint,
                "decoder": decoder.state_dict(),
                "optimiser": optimiser.state_dict(),
                "generator": generator.get_state(),
                "torch_rng": torch.get_rng_state(),
                "history": history,
                "best_loss": best_loss,
                "best": best_state,
            }
            with atomic_write(resume_path) as partial:
                torch.save(progress, partial)
    decoder.load_state_dict(best_state)
    return decoder.eval(), history


def _fingerprint(
    features: np.ndarray,
    state: np.ndarray,
    targets: np.ndarray,
    validation: np.ndarray,
    epochs: int,
    seed: int,
    config: DecoderConfig,
) -> dict[str, Any]:
    """What a resumed training must share with the one it continues (data checksummed)."""
    checksum = 0
    for array in (features[:: max(len(features) // 4096, 1)], state, targets, validation):
        checksum = zlib.crc32(np.ascontiguousarray(array).tobytes(), checksum)
    return {
        "shape": list(features.shape),
        "checksum": checksum,
        "epochs": epochs,
        "seed": seed,
        "config": asdict(config),
        "learning_rate": LEARNING_RATE,
        "weight_decay": WEIGHT_DECAY,
        "batch_size": BATCH_SIZE,
    }


@torch.no_grad()
def _mse(
    decoder: WaypointDecoder, x: torch.Tensor, s: torch.Tensor, y: torch.Tensor, index: torch.Tensor
) -> float:
    decoder.eval()
    predicted = torch.cat(
        [
            decoder.encoded(x[index[i : i + 4096]].float(), s[index[i : i + 4096]])
            for i in range(0, len(index), 4096)
        ]
    )
    return float(torch.nn.functional.mse_loss(predicted, y[index]))


def train_model(
    data_dir: Path | Sequence[Path],
    out: Path,
    encoder_checkpoint: Path = DEFAULT_ENCODER,
    epochs: int = 40,
    seed: int = 0,
    val_fraction: float = 0.1,
    config: DecoderConfig = DEFAULT_DECODER,
    encoder_kind: str = "compact",
    mirror: bool = True,
    colour_copies: int = COLOUR_COPIES,
) -> WaypointModel:
    """Train on every flight in ``data_dir`` (one data folder or several) and save the
    model to ``out`` with its losses
    (``OUT.csv``, ``OUT.png``) and its model card (``OUT.json``: settings and data).

    With ``mirror`` every sample is also used left-right mirrored (image, goal, velocity,
    yaw rate and waypoint), which doubles the data for free: the world has no handedness.
    ``colour_copies`` more copies of every sample show its image :func:`recoloured`, so
    the decoder leans on shapes more than on colours.

    Raises:
        ValueError: the folder holds no flights.
    """
    started_s = time.monotonic()
    folders = [Path(data_dir)] if isinstance(data_dir, str | Path) else [Path(d) for d in data_dir]
    per_folder = [flight_files(folder) for folder in folders]
    files = [path for folder_files in per_folder for path in folder_files]
    empty = [str(folder) for folder, found in zip(folders, per_folder, strict=True) if not found]
    if empty:
        raise ValueError(f"{', '.join(empty)} holds no flight files (run tools.datagen first)")
    encoder = load_encoder(encoder_kind, encoder_checkpoint)
    name = encoder_id(encoder_checkpoint)
    samples = load_samples(files)
    goal, velocity = samples.goal_heading_m, samples.velocity_heading_mps
    yaw_rate, targets = samples.yaw_rate_radps, samples.expert_waypoint
    plain_state = state_vector(goal, velocity, yaw_rate)
    validation = validation_mask(samples, val_fraction, seed)
    # Every sample as recorded, mirrored, and in each recoloured look: (mirrored, look).
    views = [(False, 0), *([(True, 0)] if mirror else [])]
    views += [(False, look) for look in range(1, colour_copies + 1)]
    mirrored_state = state_vector(*mirror_inputs(goal, velocity, yaw_rate))
    features = np.concatenate(
        [
            np.concatenate(
                [
                    cached_features(encoder, name, folder, found, flip, look)
                    for folder, found in zip(folders, per_folder, strict=True)
                ]
            )
            for flip, look in views
        ]
    )
    state = np.concatenate([mirrored_state if flip else plain_state for flip, _ in views])
    targets = np.concatenate([mirror_waypoints(targets) if flip else targets for flip, _ in views])
    view_validation = np.concatenate([validation] * len(views))
    resume_path = out.with_suffix(".resume.pt")
    setup_s = time.monotonic() - started_s
    decoder, history = train_decoder(
        features, state, targets, view_validation, epochs, seed, config, resume_path
    )
    manifests = [read_manifest(folder) for folder in folders]
    metadata: dict[str, Any] = {
        "data": {
            "folder": str(folders[0]) if len(folders) == 1 else [str(f) for f in folders],
            "samples": len(samples),
            "flights": len(files),
            "validation_samples": int(validation.sum()),
            "manifest": manifests[0] if len(folders) == 1 else manifests,
        },
        "encoder_sha256": file_sha256(encoder_checkpoint),
        "epochs": epochs,
        "mirror": mirror,
        "colour_copies": colour_copies,
        "seed": seed,
        "learning_rate": LEARNING_RATE,
        "weight_decay": WEIGHT_DECAY,
        "best_val_loss": min(row["val_loss"] for row in history),
        # Every epoch's time, those of an interrupted run included, and this run's set-up.
        "train_s": round(setup_s + sum(row["epoch_s"] for row in history), 1),
    }
    checkpoint = None if encoder_kind == "compact" else Path(encoder_checkpoint)
    model = WaypointModel(encoder_kind, encoder, decoder, checkpoint, metadata)
    model.save(out)
    write_losses(out, history)
    card = {
        "model": out.name,
        "model_sha256": file_sha256(out),
        "encoder_kind": encoder_kind,
        "encoder_input_px": encoder.input_size_px,
        "feature_shape": list(encoder.feature_shape),
        "decoder": asdict(config),
        **metadata,
    }
    write_json(out.with_suffix(".json"), card)
    resume_path.unlink()
    return model


def write_losses(
    out: Path,
    history: list[dict[str, float]],
    loss_name: str = "MSE of [x, y, z, cos yaw, sin yaw]",
) -> None:
    """Per-epoch losses as ``OUT.csv`` and a plot ``OUT.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with out.with_suffix(".csv").open("w", newline="") as sink:
        writer = csv.DictWriter(sink, fieldnames=list(history[0]))
        writer.writeheader()
        writer.writerows(history)
    figure, axes = plt.subplots(figsize=(6, 4))
    epochs = [row["epoch"] for row in history]
    axes.plot(epochs, [row["train_loss"] for row in history], label="train")
    axes.plot(epochs, [row["val_loss"] for row in history], label="validation")
    axes.set_xlabel("epoch")
    axes.set_ylabel(loss_name)
    axes.set_yscale("log")
    axes.legend()
    axes.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(out.with_suffix(".png"), dpi=100)
    plt.close(figure)


def main(argv: list[str] | None = None) -> int:
    """Train and save a model; exit 2 on bad input."""
    parser = ArgumentParser(
        prog="python -m perception.train",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--data", type=Path, nargs="+", required=True, help="tools.datagen output folder(s)"
    )
    parser.add_argument("--out", type=Path, required=True, help="model file to write (.pt)")
    parser.add_argument(
        "--encoder-kind",
        default="compact",
        choices=ENCODER_KINDS,
        help="compact (shipped) or taskonomy_normals (the paper's ResNet-50)",
    )
    parser.add_argument(
        "--encoder",
        type=Path,
        default=DEFAULT_ENCODER,
        help="encoder checkpoint (for taskonomy_normals the visualpriors normal encoder file)",
    )
    parser.add_argument("--epochs", type=at_least(1), default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--val-fraction",
        type=fraction(closed=False),
        default=0.1,
        help="episodes held out to validate",
    )
    parser.add_argument(
        "--colour-copies",
        type=at_least(0),
        default=COLOUR_COPIES,
        help="recoloured copies of every sample (features cached per copy)",
    )
    args = parser.parse_args(argv)
    try:
        model = train_model(
            args.data,
            args.out,
            args.encoder,
            args.epochs,
            args.seed,
            args.val_fraction,
            encoder_kind=args.encoder_kind,
            colour_copies=args.colour_copies,
        )
    except (FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(
        f"model written to {args.out}: {model.metadata['data']['samples']} samples, "
        f"best validation MSE {model.metadata['best_val_loss']:.4f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
