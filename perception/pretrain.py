"""``python -m perception.pretrain``: pretrain the compact encoder on surface normals.

The paper's idea (mid-level visual priors) on data this project can make: views of the
training scenes are rendered from random free poses, most of them in random looks
(``sim.appearance``: the training style's texture kinds in random colours); the surface
normals of each view are computed from the simulator's depth buffer
(``perception.normals``), and the encoder with a small upsampling head learns to predict
them (cosine loss over the pixels with a surface, with colour and flip augmentation, so
features depend on shape more than on paint). The head is then dropped and the encoder
saved, to be frozen.

Resumable: views are rendered in chunks, each written once as
``OUT/views/SCENE-seedS-CHUNK-Nviews[-repainted][-CAMERA].npz`` (the seed, view count and
camera model in the name, so another run's views are never taken for this one's). With
``--camera`` the views are the AI-deck's frames in the network's view
(``sim.aideck_sensor``), the normals still from the render's depth at the same pose;
given several camera models, each chunk draws one. The training state after
every epoch (weights, optimiser, schedule, random number generators, losses) is kept in
``OUT/pretrain-last.pt``; a run with the same views and settings goes on from its next
epoch and ends with the encoder an uninterrupted run gives, and a run with others is
refused.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from flight.atomic_write import atomic_write
from flight.camera_config import CameraConfig
from flight.cli import ArgumentParser, at_least, fraction
from flight.frames import matrix_to_quat
from flight.sim_profile import CameraModel, add_camera_argument
from flight.types import Frame, Pose
from perception.encoder_interface import Encoder
from perception.encoders import CompactEncoder, to_input
from perception.files import DEFAULT_ENCODER
from perception.normals import normals_from_depth
from perception.train import write_losses
from sim.batch import Batch, RayMissingError, add_ray_argument, require_ray

NORMALS_SIZE_PX = 32
CHUNK_VIEWS = 500


class NormalsHead(nn.Module):
    """Upsamples 8 x 16 x 16 features to a 3 x 32 x 32 map of unit normals."""

    def __init__(self, channels: int = 8) -> None:
        super().__init__()
        self.layers = nn.Sequential(
            nn.Conv2d(channels, 64, 3, padding=1),
            nn.ReLU(inplace=True),
            nn.Upsample(scale_factor=2, mode="bilinear", align_corners=False),
            nn.Conv2d(64, 32, 3, padding=1),
            nn.ReLU(inplace=True),
            nn.Conv2d(32, 3, 3, padding=1),
        )

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """Unit normals (B, 3, 32, 32)."""
        return nn.functional.normalize(self.layers(features), dim=1)


def downsample_normals(
    normals: np.ndarray, valid: np.ndarray, size_px: int
) -> tuple[np.ndarray, np.ndarray]:
    """Block-average unit normals (H, W, 3) to (size, size, 3); a block is valid when at
    least half of its pixels are."""
    block = valid.shape[0] // size_px
    weights = valid.astype(np.float64)
    summed = (normals * weights[..., None]).reshape(size_px, block, size_px, block, 3).sum((1, 3))
    counts = weights.reshape(size_px, block, size_px, block).sum((1, 3))
    norm = np.linalg.norm(summed, axis=-1, keepdims=True)
    out = summed / np.maximum(norm, 1e-12)
    ok = (counts >= block * block / 2) & (norm[..., 0] > 1e-6)
    out[~ok] = 0.0
    return out, ok


def render_views(
    scene_name: str,
    count: int,
    seed: int,
    repainted: bool = False,
    camera_model: CameraModel = "ideal",
) -> dict[str, np.ndarray]:
    """``count`` views of a scene from random free poses: images and their normals.

    With ``repainted`` every view shows the scene in a new random look
    (:class:`sim.appearance.SceneRepainter`); otherwise in its own. The images are made
    by ``camera_model``; the normals come from the ideal render's depth, valid only where
    the camera's frame covers the view.
    """
    from flight.sim_profile import load_sim_profile
    from sim.appearance import SceneRepainter
    from sim.camera import PinholeRenderer
    from sim.expert_maps import profile_maps
    from sim.scene_files import load_scene
    from sim.world import SimWorld

    profile = load_sim_profile()
    scene = load_scene(scene_name)
    maps, _ = profile_maps(profile, scene)
    rng = np.random.default_rng(seed)
    low, high = (np.asarray(bound, dtype=float) for bound in scene.interior_bounds())
    poses = _free_poses(maps.obstacle_distance.sample, low, high, count, rng)
    camera = profile.camera
    images = np.zeros((count, camera.height_px, camera.width_px, 3), np.uint8)
    normals = np.zeros((count, NORMALS_SIZE_PX, NORMALS_SIZE_PX, 3), np.float16)
    valid = np.zeros((count, NORMALS_SIZE_PX, NORMALS_SIZE_PX), bool)
    with SimWorld(profile, scene, poses[0].position_m.tolist()) as world:
        bodies = [*world.obstacle_ids, world.physics.floor_id]
        repainter = SceneRepainter(world.physics.client, bodies, rng) if repainted else None
        depth_camera = PinholeRenderer(world.physics.client, camera)
        covered = np.ones(valid.shape[1:], bool)
        if camera_model != "ideal":
            world.use_camera_model(camera_model)
            covered = _covered(camera_model, camera)
        for index, pose in enumerate(poses):
            if repainter is not None:
                repainter.repaint()
            rgb, depth_m = depth_camera.render(pose, depth=True)
            assert depth_m is not None
            if camera_model != "ideal":
                rgb = world.camera.render(pose)[0]
            full, ok = normals_from_depth(depth_m, camera.horizontal_fov_deg, 0.99 * camera.far_m)
            small, small_ok = downsample_normals(full, ok, NORMALS_SIZE_PX)
            images[index], normals[index], valid[index] = rgb, small, small_ok & covered
    return {"image": images, "normals": normals, "valid": valid}


def _covered(camera_model: CameraModel, network: CameraConfig) -> np.ndarray:
    """The normals' pixels (``NORMALS_SIZE_PX`` square) whose whole area the AI-deck frame
    of ``camera_model`` covers in the network's view."""
    from flight.camera import NetworkView
    from sim.aideck_sensor import aideck_lens

    lens = aideck_lens(camera_model, network)
    white = np.full((lens.height_px, lens.width_px, 3), 255, np.uint8)
    seen = NetworkView(lens, network)(Frame(0.0, white)).rgb[:, :, 0].astype(np.float32) / 255.0
    size = (NORMALS_SIZE_PX, NORMALS_SIZE_PX)
    return np.asarray(cv2.resize(seen, size, interpolation=cv2.INTER_AREA) > 0.999)


def _free_poses(
    clearance: Callable[[np.ndarray], np.ndarray],
    low: np.ndarray,
    high: np.ndarray,
    count: int,
    rng: np.random.Generator,
) -> list[Pose]:
    """Random poses at least 0.2 m from obstacles, level within 8 degrees, any heading."""
    margin = np.array([0.2, 0.2, 0.25])
    poses: list[Pose] = []
    while len(poses) < count:
        points = rng.uniform(low + margin, high - margin, (4 * count, 3))
        points = points[clearance(points) > 0.2]
        for point in points[: count - len(poses)]:
            roll, pitch = np.radians(rng.uniform(-8.0, 8.0, 2))
            rotation = _rotation(roll, pitch, rng.uniform(-np.pi, np.pi))
            poses.append(Pose(0.0, point, matrix_to_quat(rotation)))
    return poses


def _rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Z-Y-X (yaw, pitch, roll) rotation matrix."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    yaw_m = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    pitch_m = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    roll_m = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return yaw_m @ pitch_m @ roll_m


def augment(
    images: torch.Tensor, normals: torch.Tensor, valid: torch.Tensor, generator: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Random colour gains, brightness, contrast, grey and a horizontal flip of a batch.

    ``images`` (B, 3, S, S) in [-1, 1]; ``normals`` (B, 3, s, s); ``valid`` (B, s, s).
    A flip mirrors the normals' x component too.
    """
    batch = images.shape[0]

    def uniform(low: float, high: float, *shape: int) -> torch.Tensor:
        return low + (high - low) * torch.rand(batch, *shape, generator=generator)

    gains = uniform(0.7, 1.3, 3, 1, 1)
    contrast = uniform(0.6, 1.4, 1, 1, 1)
    offset = uniform(-0.25, 0.25, 1, 1, 1)
    mean = images.mean(dim=(1, 2, 3), keepdim=True)
    out = (images - mean) * contrast * gains + mean + offset
    grey = uniform(0.0, 1.0, 1, 1, 1) < 0.15
    out = torch.where(grey, out.mean(dim=1, keepdim=True).expand_as(out), out).clamp(-1.0, 1.0)
    flip = torch.rand(batch, generator=generator) < 0.5
    out[flip] = out[flip].flip(-1)
    normals = normals.clone()
    valid = valid.clone()
    normals[flip] = normals[flip].flip(-1)
    normals[flip, 0] *= -1.0
    valid[flip] = valid[flip].flip(-1)
    return out, normals, valid


def normals_loss(
    predicted: torch.Tensor, target: torch.Tensor, valid: torch.Tensor
) -> torch.Tensor:
    """Mean ``1 - cos`` between predicted and true normals over the valid pixels."""
    cosine = (predicted * target).sum(dim=1)
    weights = valid.float()
    return ((1.0 - cosine) * weights).sum() / weights.sum().clamp_min(1.0)


def render_chunks(
    out: Path,
    scenes: list[str],
    views: int,
    seed: int,
    workers: int,
    repaint: float,
    ray_address: str | None = None,
    cameras: Sequence[CameraModel] = ("ideal",),
) -> list[Path]:
    """Render (or find) ``views`` views per scene in chunks; the chunk files.

    A chunk is repainted (every view in a random look) with probability ``repaint``, and
    made by one of ``cameras`` (drawn when there are several).
    Chunks are rendered on a local pool of ``workers`` processes, or on Ray at
    ``ray_address`` (:mod:`sim.batch`), and come back here to be written.
    """
    from sim.scene_files import load_scene

    tasks = []
    rng = np.random.default_rng(seed)
    for scene_index, scene in enumerate(scenes):
        name = load_scene(scene).name  # a YAML path too: the file stays under OUT/views
        for chunk in range(-(-views // CHUNK_VIEWS)):
            count = min(CHUNK_VIEWS, views - chunk * CHUNK_VIEWS)
            repainted = bool(rng.random() < repaint)
            camera = cameras[int(rng.integers(len(cameras)))] if len(cameras) > 1 else cameras[0]
            look = ("-repainted" if repainted else "") + ("" if camera == "ideal" else f"-{camera}")
            path = out / "views" / f"{name}-seed{seed}-{chunk:03d}-{count}views{look}.npz"
            chunk_seed = seed * 100_003 + scene_index * 1009 + chunk
            tasks.append((path, scene, count, chunk_seed, repainted, camera))
    todo = [task for task in tasks if not task[0].exists()]
    bar = tqdm(total=len(tasks), initial=len(tasks) - len(todo), desc="views", unit="chunk")
    with Batch(workers, ray_address=ray_address) as pool:
        for path, rendered in pool.imap_unordered(_render_chunk, todo):
            with atomic_write(path) as partial:
                np.savez_compressed(
                    partial,
                    image=rendered["image"],
                    normals=rendered["normals"],
                    valid=rendered["valid"],
                )
            bar.update()
    bar.close()
    return [task[0] for task in tasks]


def _render_chunk(
    task: tuple[Path, str, int, int, bool, CameraModel],
) -> tuple[Path, dict[str, np.ndarray]]:
    """A chunk's file and its views (:func:`render_views`)."""
    path, scene, count, seed, repainted, camera = task
    return path, render_views(scene, count, seed, repainted, camera)


def load_views(files: list[Path]) -> tuple[np.ndarray, torch.Tensor, torch.Tensor]:
    """Images (uint8, N x S x S x 3), normals (N x 3 x s x s) and masks of chunk files."""
    images, normals, valid = [], [], []
    for path in files:
        with np.load(path) as data:
            images.append(data["image"])
            normals.append(data["normals"].astype(np.float32))
            valid.append(data["valid"])
    return (
        np.concatenate(images),
        torch.from_numpy(np.concatenate(normals)).permute(0, 3, 1, 2).contiguous(),
        torch.from_numpy(np.concatenate(valid)),
    )


def pretrain(
    files: list[Path], out: Path, epochs: int, seed: int, batch_size: int = 64
) -> tuple[Encoder, list[dict[str, float]]]:
    """Train the compact encoder and the normals head; the encoder and per-epoch losses.

    Each epoch's row also holds its wall time ``epoch_s``.

    Raises:
        ValueError: ``OUT/pretrain-last.pt`` holds the state of a run on other views or
            settings.
    """
    checkpoint = out / "pretrain-last.pt"
    fingerprint = {
        "views": [path.name for path in files],
        "epochs": epochs,
        "seed": seed,
        "batch_size": batch_size,
    }
    torch.manual_seed(seed)
    images, normals, valid = load_views(files)
    count = len(images)
    order = torch.randperm(count, generator=torch.Generator().manual_seed(seed))
    val_count = max(1, count // 20)
    val_index, train_index = order[:val_count], order[val_count:]
    encoder, head = CompactEncoder(), NormalsHead()
    parameters = [*encoder.parameters(), *head.parameters()]
    optimiser = torch.optim.AdamW(parameters, lr=1e-3, weight_decay=1e-4)
    schedule = torch.optim.lr_scheduler.OneCycleLR(
        optimiser, max_lr=2e-3, total_steps=epochs * -(-len(train_index) // batch_size)
    )
    generator = torch.Generator().manual_seed(seed + 1)
    history: list[dict[str, float]] = []
    if checkpoint.exists():
        state = torch.load(checkpoint, weights_only=True)
        if state.get("fingerprint") != fingerprint:
            raise ValueError(
                f"{checkpoint} holds the state of a pretraining on other views or settings: "
                "delete it to start afresh"
            )
        encoder.load_state_dict(state["encoder"])
        head.load_state_dict(state["head"])
        optimiser.load_state_dict(state["optimiser"])
        schedule.load_state_dict(state["schedule"])
        generator.set_state(state["generator"])
        torch.set_rng_state(state["torch_rng"])
        history = state["history"]
        print(f"resumed from {checkpoint} after epoch {len(history)}", file=sys.stderr)
    for epoch in range(len(history), epochs):
        epoch_started_s = time.monotonic()
        encoder.train()
        head.train()
        shuffled = train_index[torch.randperm(len(train_index), generator=generator)]
        bar = tqdm(total=len(shuffled), desc=f"epoch {epoch + 1}/{epochs}", unit="view")
        total = 0.0
        for start in range(0, len(shuffled), batch_size):
            batch = shuffled[start : start + batch_size]
            x = to_input(images[batch.numpy()], encoder.input_size_px)
            x, target, mask = augment(x, normals[batch], valid[batch], generator)
            loss = normals_loss(head(encoder(x)), target, mask)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            schedule.step()
            total += loss.item() * len(batch)
            bar.update(len(batch))
        bar.close()
        val_loss = _evaluate(encoder, head, images, normals, valid, val_index)
        history.append(
            {
                "epoch": epoch + 1,
                "train_loss": total / len(shuffled),
                "val_loss": val_loss,
                "epoch_s": round(time.monotonic() - epoch_started_s, 2),
            }
        )
        print(
            f"epoch {epoch + 1}: train {total / len(shuffled):.4f} val {val_loss:.4f}",
            file=sys.stderr,
        )
        state = {
            "fingerprint": fingerprint,
            "encoder": encoder.state_dict(),
            "head": head.state_dict(),
            "optimiser": optimiser.state_dict(),
            "schedule": schedule.state_dict(),
            "generator": generator.get_state(),
            "torch_rng": torch.get_rng_state(),
            "history": history,
        }
        with atomic_write(checkpoint) as partial:
            torch.save(state, partial)
    return encoder, history


@torch.no_grad()
def _evaluate(
    encoder: Encoder,
    head: NormalsHead,
    images: np.ndarray,
    normals: torch.Tensor,
    valid: torch.Tensor,
    index: torch.Tensor,
) -> float:
    encoder.eval()
    head.eval()
    total = 0.0
    for start in range(0, len(index), 256):
        batch = index[start : start + 256]
        x = to_input(images[batch.numpy()], encoder.input_size_px)
        total += float(normals_loss(head(encoder(x)), normals[batch], valid[batch])) * len(batch)
    return total / len(index)


def main(argv: list[str] | None = None) -> int:
    """Render views, pretrain, save the frozen-to-be encoder; exit 2 on bad input."""
    from sim.scene_files import scene_names

    parser = ArgumentParser(
        prog="python -m perception.pretrain",
        description=__doc__,
    )
    parser.add_argument("--scenes", nargs="+", default=["train"], help="scene sets or names")
    parser.add_argument("--views", type=at_least(1), default=4000, help="views per scene")
    parser.add_argument("--epochs", type=at_least(1), default=8, help="passes over the views")
    parser.add_argument(
        "--repaint",
        type=fraction(),
        default=0.75,
        help="fraction of views shown in random looks (sim.appearance)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the views and the training")
    parser.add_argument("--workers", type=at_least(1), default=2, help="render processes")
    parser.add_argument("--out", type=Path, default=Path("runs/pretrain"), help="work folder")
    parser.add_argument(
        "--encoder-out", type=Path, default=DEFAULT_ENCODER, help="where the encoder is written"
    )
    add_camera_argument(parser, several=True)
    add_ray_argument(parser)
    args = parser.parse_args(argv)
    cameras: tuple[CameraModel, ...] = tuple(args.camera or ("ideal",))
    try:
        if args.ray is not None:
            require_ray()
        scenes = [name for token in args.scenes for name in scene_names(token)]
    except (RayMissingError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    started_s = time.monotonic()
    files = render_chunks(
        args.out, scenes, args.views, args.seed, args.workers, args.repaint, args.ray, cameras
    )
    rendered_s = time.monotonic() - started_s
    try:
        encoder, history = pretrain(files, args.out, args.epochs, args.seed)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    metadata = {
        "scenes": scenes,
        "views_per_scene": args.views,
        "repaint": args.repaint,
        **({} if cameras == ("ideal",) else {"camera_models": list(cameras)}),
        "epochs": args.epochs,
        "seed": args.seed,
        "render_s": round(rendered_s, 1),  # this run's rendering
        "train_s": round(sum(row["epoch_s"] for row in history), 1),  # every epoch's
        "total_s": round(time.monotonic() - started_s, 1),  # this run's wall time
        "history": history,
    }
    with atomic_write(args.encoder_out) as partial:
        torch.save({"encoder": encoder.state_dict(), "metadata": metadata}, partial)
    write_losses(args.encoder_out, history, "1 - cos of the normal error")
    print(f"encoder written to {args.encoder_out} ({metadata['total_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
