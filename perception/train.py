"""``python -m perception.train``: train the waypoint decoder on a DAgger data folder.

The paper's recipe: MSE on the expert's ``[x, y, z, yaw]``, AdamW at weight decay 1e-2
and lr 1e-4 on batches of 256; here on batches of 512 at lr 4e-4 (the rate scaled with
the batch, then doubled: on the small real dataset, 3 seeds, that beats the paper's
rate). The encoder is frozen, so each image is encoded once and its features are
cached beside the data (``DIR/features/ENCODER/...``, see ``perception.dataset``); the
validation split is by episode (both directions of an episode fall on the same side).
Losses per epoch go to ``OUT.csv`` and ``OUT.png``; the weights of the epoch with the
lowest validation loss are kept (``--patience N`` stops once N epochs bring no lower
one; off by default, as the validation loss still falls at epoch 40; the model card
records ``epochs_run`` and ``best_epoch``). After every epoch the training state is
saved to ``OUT.resume.pt``, so an interrupted training resumes at its next epoch when
run again with the same data and settings (and gives the model an uninterrupted one
would); the file is removed once the model is written.

Made to fit the pipeline on 2 cores: a flight's images are read once for all its views
not cached yet, ``ENCODE_WORKERS`` flights are encoded at once (each on its own
thread), the encoder runs with its batch norms folded into its convolutions, and a
recoloured look's gamma and gain go through a table of the 256 values (the same looks,
bit for bit); the features of every view are one float16 array, standardised once into
the decoder's precision: bfloat16 under autocast (weights, fused AdamW and the loss in
float32) where the CPU computes it natively (AVX-512 BF16 or AMX), float32 elsewhere,
where bfloat16 is emulated and a decoder step twelve times slower (``--precision``; the
model card records which). Torch runs on its default threads (``--threads``: 1 where
other work shares the cores, as two then stall each other). The learning rate falls
along half a cosine to 0 at the last of 20 epochs (``--schedule``; the paper keeps it
constant): on the faithful vehicle's data (214,667 samples) that kept a validation MSE
of 0.0951 in 518 s, against 0.0960 in 1,533 s for 40 epochs at the constant rate, and
its model flew 93.0 % of the 200 ``train`` and 83.5 % of the 200 ``novel`` episodes
against 91.5 and 82.0 % (docs/results.md, "Training speed").
"""

from __future__ import annotations

import copy
import csv
import hashlib
import math
import sys
import time
import zlib
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval
from tqdm import tqdm

from flight.atomic_write import atomic_write
from flight.cli import ArgumentParser, at_least, fraction, write_json
from perception.dataset import Samples, flight_files, load_samples, read_manifest
from perception.encoder_interface import Encoder
from perception.encoders import ENCODER_KINDS, load_encoder, to_input
from perception.files import DECODER_EPOCHS, DEFAULT_ENCODER, file_sha256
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

BATCH_SIZE = 512  # twice the paper's 256
LEARNING_RATE = 4e-4  # the paper's 1e-4 at 256, scaled with the batch and doubled
WEIGHT_DECAY = 1e-2  # the paper's
COLOUR_COPIES = 2  # recoloured copies of every sample (the shipped model's setting)
PATIENCE_EPOCHS = 0  # early stopping off by default
SCHEDULES = ("constant", "cosine")  # the learning rate over the epochs
SCHEDULE = "cosine"  # 20 epochs of it beat 40 at the constant rate (docs/results.md)
PRECISIONS = ("auto", "bfloat16", "float32")  # the decoder's arithmetic; auto: see native_bfloat16
ENCODE_BATCH = 64  # images per encoder call (faster than larger batches here)
ENCODE_WORKERS = 2  # flights encoded at once, sharing the caller's torch threads
CHUNK_ROWS = 2048  # rows at a time when standardising the inputs (a buffer in cache)

View = tuple[bool, int]  # (left-right mirrored, recoloured look; 0: as recorded)


@dataclass(frozen=True)
class TrainSettings:
    """How the decoder is optimised.

    Attributes:
        batch_size: samples per step.
        learning_rate, weight_decay: AdamW's.
        patience_epochs: stop once this many epochs in a row bring no lower validation
            loss (0: run every epoch).
        schedule: ``constant`` keeps ``learning_rate``; ``cosine`` lowers it step by
            step along half a cosine, from ``learning_rate`` to 0 at the last epoch.
        precision: the decoder's arithmetic: ``bfloat16`` (autocast), ``float32``, or
            ``auto``: bfloat16 where :func:`native_bfloat16`, float32 elsewhere.
    """

    batch_size: int = BATCH_SIZE
    learning_rate: float = LEARNING_RATE
    weight_decay: float = WEIGHT_DECAY
    patience_epochs: int = PATIENCE_EPOCHS
    schedule: str = SCHEDULE
    precision: str = "auto"

    def __post_init__(self) -> None:
        if self.schedule not in SCHEDULES:
            raise ValueError(f"schedule {self.schedule!r}: allowed are {', '.join(SCHEDULES)}")
        if self.precision not in PRECISIONS:
            raise ValueError(f"precision {self.precision!r}: allowed are {', '.join(PRECISIONS)}")

    def resolved(self) -> TrainSettings:
        """These settings with ``auto`` precision made concrete for this CPU."""
        if self.precision != "auto":
            return self
        return replace(self, precision="bfloat16" if native_bfloat16() else "float32")

    @property
    def dtype(self) -> torch.dtype:
        """The decoder's arithmetic as a torch dtype (precision resolved first)."""
        return torch.bfloat16 if self.resolved().precision == "bfloat16" else torch.float32

    def rate_at(self, step: int, steps: int) -> float:
        """The learning rate of optimiser step ``step`` of ``steps`` in all."""
        if self.schedule == "constant":
            return self.learning_rate
        return 0.5 * self.learning_rate * (1.0 + math.cos(math.pi * step / steps))


DEFAULT_SETTINGS = TrainSettings()


def native_bfloat16() -> bool:
    """Whether this CPU does bfloat16 arithmetic in hardware (AVX-512 BF16 or AMX); torch
    emulates it elsewhere, slower than float32."""
    checks = ("_is_avx512_bf16_supported", "_is_amx_tile_supported")
    return any(getattr(torch.cpu, name, lambda: False)() for name in checks)


def recoloured(images: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """uint8 RGB images (N, H, W, 3) in one random new look: colour channels swapped, hue
    turned, and a gamma and a gain per channel (applied through a table of the 256
    values)."""
    shape = images.shape
    swapped = np.ascontiguousarray(images[..., rng.permutation(3)]).reshape(-1, shape[2], 3)
    hsv = cv2.cvtColor(swapped, cv2.COLOR_RGB2HSV)
    hsv[..., 0] = ((hsv[..., 0].astype(np.int32) + int(rng.integers(0, 180))) % 180).astype(
        np.uint8
    )
    rgb = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)
    levels = np.arange(256, dtype=np.float32)[:, None] / 255.0
    table = levels ** rng.uniform(0.6, 1.6, 3) * rng.uniform(0.6, 1.3, 3)
    table_u8 = (np.clip(table, 0.0, 1.0) * 255.0).astype(np.uint8)
    return cv2.LUT(rgb, table_u8[:, None, :]).reshape(shape)


def training_views(mirror: bool, colour_copies: int) -> list[View]:
    """The views every sample is trained in: as recorded, mirrored, each recoloured look."""
    return [
        (False, 0),
        *([(True, 0)] if mirror else []),
        *((False, k) for k in range(1, colour_copies + 1)),
    ]


def cached_features(
    encoder: Encoder,
    encoder_id: str,
    data_dir: Path,
    files: list[Path],
    counts: Sequence[int],
    views: Sequence[View],
    out: np.ndarray,
) -> None:
    """Fill ``out`` (len(views), N, F) with the float16 features of the N samples of
    ``files`` (``counts`` per flight) in each view, encoding only what is not cached.

    A mirrored view holds the left-right mirrored images; a look k > 0 the images
    :func:`recoloured` in look k of each flight (the same look every time for a flight
    and k). A flight's images are read once for all its views not cached yet, and
    ``ENCODE_WORKERS`` flights are encoded at once.

    Raises:
        ValueError: a cached feature file does not hold its flight's sample count.
    """
    roots = [Path(data_dir) / "features" / _cache_name(encoder_id, view) for view in views]
    targets = [[_feature_path(root, data_dir, path) for root in roots] for path in files]
    missing = [
        [index for index, target in enumerate(row) if not target.exists()] for row in targets
    ]
    jobs = [
        (path, [views[index] for index in todo])
        for path, todo in zip(files, missing, strict=True)
        if todo
    ]
    bar = tqdm(
        total=len(files),
        initial=len(files) - len(jobs),
        desc=f"encode {encoder_id} x{len(views)}",
        unit="flight",
    )
    fast = folded_batch_norms(encoder) if jobs else encoder

    def encode(job: tuple[Path, list[View]]) -> list[np.ndarray]:
        return _encode_views(fast, data_dir, *job)

    # Whole flights at a time on each worker thread, the caller's torch threads shared out
    # among them: nothing for the threads to wait on.
    threads = max(1, torch.get_num_threads() // ENCODE_WORKERS)
    pool = ThreadPoolExecutor(
        ENCODE_WORKERS, initializer=torch.set_num_threads, initargs=(threads,)
    )
    try:
        encoded = pool.map(encode, jobs)
        start = 0
        for count, row, todo in zip(counts, targets, missing, strict=True):
            if todo:
                for index, array in zip(todo, next(encoded), strict=True):
                    with atomic_write(row[index]) as partial:
                        np.save(partial, array)
                    out[index, start : start + count] = array
                bar.update()
            for index, target in enumerate(row):
                if index in todo:
                    continue
                array = np.load(target)
                if len(array) != count:
                    raise ValueError(f"{target} holds {len(array)} samples, its flight {count}")
                out[index, start : start + count] = array
            start += count
    finally:
        pool.shutdown(cancel_futures=True)  # an error stops the flights not started yet
    bar.close()


def _cache_name(encoder_id: str, view: View) -> str:
    mirrored, look = view
    return encoder_id + ("-mirrored" if mirrored else "") + (f"-look{look}" if look else "")


def _feature_path(root: Path, data_dir: Path, flight: Path) -> Path:
    return (root / flight.relative_to(data_dir)).with_suffix(".npy")


def _encode_views(
    encoder: Encoder, data_dir: Path, flight: Path, views: Sequence[View]
) -> list[np.ndarray]:
    """float16 features (N, F) of one flight's images in each of ``views``."""
    with np.load(flight) as data:
        recorded = data["image"]
    flight_key = zlib.crc32(str(flight.relative_to(data_dir)).encode())
    images = []
    for mirrored, look in views:
        seen = recorded[:, :, ::-1] if mirrored else recorded
        images.append(recoloured(seen, np.random.default_rng([look, flight_key])) if look else seen)
    batch = np.concatenate(images)
    with torch.inference_mode():
        features = torch.cat(
            [
                encoder(to_input(batch[i : i + ENCODE_BATCH], encoder.input_size_px)).flatten(1)
                for i in range(0, len(batch), ENCODE_BATCH)
            ]
        )
    return np.split(features.numpy().astype(np.float16), len(views))


def folded_batch_norms(encoder: Encoder) -> Encoder:
    """A copy of the frozen ``encoder`` with every batch norm that follows a convolution in
    a sequence folded into that convolution's weights (the same features, fewer passes)."""
    folded = copy.deepcopy(encoder)
    for module in folded.modules():
        if not isinstance(module, nn.Sequential):
            continue
        for index in range(len(module) - 1):
            conv, norm = module[index], module[index + 1]
            if isinstance(conv, nn.Conv2d) and isinstance(norm, nn.BatchNorm2d):
                module[index] = fuse_conv_bn_eval(conv, norm)
                module[index + 1] = nn.Identity()
    return folded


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
    settings: TrainSettings = DEFAULT_SETTINGS,
) -> tuple[WaypointDecoder, list[dict[str, float]]]:
    """Train a decoder on float16 ``features`` (N, F) and waypoints ``targets`` (N, 4); it
    and the per-epoch ``train_loss`` and ``val_loss`` (MSE of ``[x, y, z, cos yaw, sin
    yaw]``).

    Each epoch's row also holds its wall time ``epoch_s``. With ``settings.patience_epochs``
    the training stops early (fewer rows than ``epochs``). With ``resume_path`` the state
    after every epoch (weights, optimiser, random number generators, the rows) is written
    there, and a state found there is continued from.

    Raises:
        ValueError: the state at ``resume_path`` belongs to other data or settings.
    """
    settings = settings.resolved()
    fingerprint = _fingerprint(features, state, targets, validation, epochs, seed, config, settings)
    torch.manual_seed(seed)
    x = torch.from_numpy(features)
    s = torch.from_numpy(state)
    y = torch.from_numpy(encode_waypoints(targets))
    train_index = torch.from_numpy(np.flatnonzero(~validation))
    val_index = torch.from_numpy(np.flatnonzero(validation))
    decoder = WaypointDecoder(features.shape[1], config)
    mean, std = _input_statistics(x, s, train_index)
    decoder.input_mean.copy_(mean)
    decoder.input_std.copy_(std.clamp_min(1e-3))
    inputs = _standardised(decoder, x, s, settings.dtype)
    optimiser = torch.optim.AdamW(
        decoder.parameters(),
        lr=settings.learning_rate,
        weight_decay=settings.weight_decay,
        fused=True,
    )
    generator = torch.Generator().manual_seed(seed)
    steps_per_epoch = -(-len(train_index) // settings.batch_size)
    total_steps = epochs * steps_per_epoch
    history: list[dict[str, float]] = []
    best_loss, best_state = float("inf"), decoder.state_dict()
    first_epoch = 0
    if resume_path is not None and resume_path.exists():
        saved = torch.load(resume_path, weights_only=True)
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
        if _patience_spent(history, settings.patience_epochs):
            print(
                f"stopped after epoch {epoch}: no lower validation loss in "
                f"{settings.patience_epochs} epochs",
                file=sys.stderr,
            )
            break
        epoch_started_s = time.monotonic()
        decoder.train()
        order = train_index[torch.randperm(len(train_index), generator=generator)]
        total = torch.zeros((), dtype=torch.float64)
        for step, start in enumerate(range(0, len(order), settings.batch_size)):
            for group in optimiser.param_groups:
                group["lr"] = settings.rate_at(epoch * steps_per_epoch + step, total_steps)
            batch = order[start : start + settings.batch_size]
            with _autocast(inputs.dtype):
                predicted = _outputs(decoder, inputs.index_select(0, batch))
            loss = torch.nn.functional.mse_loss(predicted, y[batch])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += loss.detach() * len(batch)
        train_loss = float(total) / max(len(order), 1)
        val_loss = _mse(decoder, inputs, y, val_index) if len(val_index) else train_loss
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


def _patience_spent(history: list[dict[str, float]], patience_epochs: int) -> bool:
    """Whether the last ``patience_epochs`` rows (0: never) hold no new lowest val_loss."""
    if patience_epochs <= 0 or len(history) <= patience_epochs:
        return False
    losses = [row["val_loss"] for row in history]
    return min(losses[-patience_epochs:]) >= min(losses[:-patience_epochs])


def _input_statistics(
    x: torch.Tensor, s: torch.Tensor, index: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean and standard deviation (float32) of the rows ``index`` of [x, s]: each chunk's
    in float32, merged in float64 (Chan's pairwise update)."""
    count = 0
    mean = torch.zeros(x.shape[1] + s.shape[1], dtype=torch.float64)
    squares = torch.zeros_like(mean)  # summed squared deviations from the mean
    for rows in _chunks(x, s, index):
        chunk_mean = rows.mean(dim=0)
        chunk_squares = rows.sub_(chunk_mean).square_().sum(dim=0).double()
        delta = chunk_mean.double() - mean
        merged = count + len(rows)
        mean += delta * (len(rows) / merged)
        squares += chunk_squares + delta.square() * (count * len(rows) / merged)
        count = merged
    return mean.float(), (squares / max(count - 1, 1)).sqrt().float()


def _chunks(x: torch.Tensor, s: torch.Tensor, index: torch.Tensor) -> Iterator[torch.Tensor]:
    """The rows ``index`` of [x, s] in float32, ``CHUNK_ROWS`` at a time, in one buffer
    (reused: each chunk is valid until the next)."""
    buffer = torch.empty((CHUNK_ROWS, x.shape[1] + s.shape[1]))
    for start in range(0, len(index), CHUNK_ROWS):
        chunk = index[start : start + CHUNK_ROWS]
        rows = buffer[: len(chunk)]
        rows[:, : x.shape[1]].copy_(x.index_select(0, chunk))
        rows[:, x.shape[1] :].copy_(s.index_select(0, chunk))
        yield rows


def _fingerprint(
    features: np.ndarray,
    state: np.ndarray,
    targets: np.ndarray,
    validation: np.ndarray,
    epochs: int,
    seed: int,
    config: DecoderConfig,
    settings: TrainSettings,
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
        "settings": asdict(settings),
    }


@torch.inference_mode()
def _mse(
    decoder: WaypointDecoder, inputs: torch.Tensor, y: torch.Tensor, index: torch.Tensor
) -> float:
    """The MSE over the rows ``index`` of the standardised ``inputs``, as trained."""
    decoder.eval()
    total = 0.0
    for i in range(0, len(index), 4096):
        chunk = index[i : i + 4096]
        with _autocast(inputs.dtype):
            predicted = _outputs(decoder, inputs.index_select(0, chunk))
        total += float(torch.nn.functional.mse_loss(predicted, y[chunk], reduction="sum"))
    return total / (len(index) * y.shape[1])


def _autocast(dtype: torch.dtype) -> torch.autocast:
    """The decoder's layers in ``dtype``: autocast to bfloat16, or off for float32."""
    return torch.autocast("cpu", dtype=torch.bfloat16, enabled=dtype == torch.bfloat16)


def _standardised(
    decoder: WaypointDecoder, x: torch.Tensor, s: torch.Tensor, dtype: torch.dtype
) -> torch.Tensor:
    """The decoder's inputs [x, s] (N, F + 8) standardised by its statistics, in ``dtype``
    (what its first layer gets), computed once for every epoch."""
    inputs = torch.empty((len(x), x.shape[1] + s.shape[1]), dtype=dtype)
    for start, rows in zip(
        range(0, len(x), CHUNK_ROWS), _chunks(x, s, torch.arange(len(x))), strict=True
    ):
        inputs[start : start + len(rows)] = rows.sub_(decoder.input_mean).div_(decoder.input_std)
    return inputs


def _outputs(decoder: WaypointDecoder, inputs: torch.Tensor) -> torch.Tensor:
    """``decoder.encoded`` (B, 5) of inputs it has standardised already (B, F + 8), in
    float32 (its layers in bfloat16 under autocast)."""
    if decoder.config.feature_dropout > 0:
        features = decoder.feature_dropout(inputs[:, : decoder.feature_size])
        inputs = torch.cat([features, inputs[:, decoder.feature_size :]], dim=1)
    raw = decoder.layers(inputs).float()
    position = torch.tanh(raw[:, :3]) * decoder.config.max_offset_m
    return torch.cat([position, torch.nn.functional.normalize(raw[:, 3:], dim=1)], dim=1)


@contextmanager
def torch_threads(count: int | None) -> Iterator[None]:
    """Torch's CPU threads set to ``count`` (None: left as they are) within the block,
    restored after it."""
    previous = torch.get_num_threads()
    torch.set_num_threads(count or previous)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def train_model(
    data_dir: Path | Sequence[Path],
    out: Path,
    encoder_checkpoint: Path = DEFAULT_ENCODER,
    epochs: int = DECODER_EPOCHS,
    seed: int = 0,
    val_fraction: float = 0.1,
    config: DecoderConfig = DEFAULT_DECODER,
    encoder_kind: str = "compact",
    mirror: bool = True,
    colour_copies: int = COLOUR_COPIES,
    settings: TrainSettings = DEFAULT_SETTINGS,
    threads: int | None = None,
) -> WaypointModel:
    """Train on every flight in ``data_dir`` (one data folder or several) and save the
    model to ``out`` with its losses
    (``OUT.csv``, ``OUT.png``) and its model card (``OUT.json``: settings and data).

    With ``mirror`` every sample is also used left-right mirrored (image, goal, velocity,
    yaw rate and waypoint), which doubles the data for free: the world has no handedness.
    ``colour_copies`` more copies of every sample show its image :func:`recoloured`, so
    the decoder leans on shapes more than on colours. Torch runs on ``threads`` threads
    (None: its default, one per core).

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
    samples = load_samples(files)
    validation = validation_mask(samples, val_fraction, seed)
    views = training_views(mirror, colour_copies)
    resume_path = out.with_suffix(".resume.pt")
    with torch_threads(threads):
        name = encoder_id(encoder_checkpoint)
        features = _view_features(encoder, name, folders, per_folder, samples, views)
        state, targets = _view_labels(samples, views)
        threads_used = torch.get_num_threads()
        settings = settings.resolved()  # the card says which precision it ran in
        setup_s = time.monotonic() - started_s
        decoder, history = train_decoder(
            features,
            state,
            targets,
            np.tile(validation, len(views)),
            epochs,
            seed,
            config,
            resume_path,
            settings,
        )
    manifests = [read_manifest(folder) for folder in folders]
    losses = [row["val_loss"] for row in history]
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
        "epochs_run": len(history),
        "best_epoch": int(np.argmin(losses)) + 1,
        "mirror": mirror,
        "colour_copies": colour_copies,
        "seed": seed,
        **asdict(settings),
        "threads": threads_used,
        "best_val_loss": min(losses),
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


def _view_features(
    encoder: Encoder,
    name: str,
    folders: list[Path],
    per_folder: list[list[Path]],
    samples: Samples,
    views: list[View],
) -> np.ndarray:
    """One float16 array (V * N, F) of every sample in every view, view after view (row
    v * N + i is sample i in view v), each folder's features cached in that folder."""
    features = np.empty((len(views) * len(samples), encoder.feature_size), dtype=np.float16)
    by_view = features.reshape(len(views), len(samples), -1)
    counts = np.bincount(samples.flight, minlength=len(samples.files))
    first_flight = first_row = 0
    for folder, found in zip(folders, per_folder, strict=True):
        flights = counts[first_flight : first_flight + len(found)]
        rows = by_view[:, first_row : first_row + int(flights.sum())]
        cached_features(encoder, name, folder, found, flights.tolist(), views, rows)
        first_flight, first_row = first_flight + len(found), first_row + int(flights.sum())
    return features


def _view_labels(samples: Samples, views: list[View]) -> tuple[np.ndarray, np.ndarray]:
    """State inputs (V * N, 8) and waypoints (V * N, 4) in the order of
    :func:`_view_features`, mirrored for the mirrored views."""
    goal, velocity = samples.goal_heading_m, samples.velocity_heading_mps
    yaw_rate, waypoints = samples.yaw_rate_radps, samples.expert_waypoint
    plain = state_vector(goal, velocity, yaw_rate)
    mirrored = state_vector(*mirror_inputs(goal, velocity, yaw_rate))
    state = np.concatenate([mirrored if flip else plain for flip, _ in views])
    targets = np.concatenate(
        [mirror_waypoints(waypoints) if flip else waypoints for flip, _ in views]
    )
    return state, targets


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
    parser.add_argument(
        "--epochs",
        type=at_least(1),
        default=DECODER_EPOCHS,
        help="most passes over the data (early stop)",
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the split, the batches and the weights"
    )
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
    parser.add_argument(
        "--patience",
        type=at_least(0),
        default=PATIENCE_EPOCHS,
        help="stop after this many epochs without a lower validation loss (0: never)",
    )
    parser.add_argument(
        "--schedule",
        choices=SCHEDULES,
        default=DEFAULT_SETTINGS.schedule,
        help="learning rate over the epochs: constant, or cosine down to 0 at the last",
    )
    parser.add_argument(
        "--precision",
        choices=PRECISIONS,
        default=DEFAULT_SETTINGS.precision,
        help="the decoder's arithmetic (auto: bfloat16 where the CPU has it natively, "
        "float32 elsewhere)",
    )
    parser.add_argument(
        "--threads",
        type=at_least(1),
        help="torch CPU threads (default: torch's, one per core; 1 where other work shares "
        "the cores)",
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
            settings=replace(
                DEFAULT_SETTINGS,
                patience_epochs=args.patience,
                schedule=args.schedule,
                precision=args.precision,
            ),
            threads=args.threads,
        )
    except (FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(
        f"model written to {args.out}: {model.metadata['data']['samples']} samples, "
        f"best validation MSE {model.metadata['best_val_loss']:.4f} at epoch "
        f"{model.metadata['best_epoch']} of {model.metadata['epochs_run']}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
