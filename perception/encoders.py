"""Image encoders behind one interface: an RGB batch in [-1, 1] to a feature map.

- ``compact`` (the default, shipped): a small convolutional encoder pretrained in this
  project on surface normals computed from the simulator's depth (``perception.pretrain``).
- ``taskonomy_normals``: the paper's encoder, the mid-level ResNet-50 surface-normals
  encoder (``perception.taskonomy``), loaded from a local checkpoint file.

Every encoder is frozen in use: :func:`load_encoder` returns it in eval mode with
gradients off.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

from perception.encoder_interface import Encoder
from perception.images import COMPACT_INPUT_PX, resize
from perception.taskonomy import TaskonomyEncoder, load_taskonomy_state
from perception.torchfile import read_torch_file

ENCODER_KINDS = ("compact", "taskonomy_normals")


def _conv(in_channels: int, out_channels: int, kernel: int, stride: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(in_channels, out_channels, kernel, stride, kernel // 2, bias=False),
        nn.BatchNorm2d(out_channels),
        nn.ReLU(inplace=True),
    )


class CompactEncoder(Encoder):
    """Five convolutions from a 128 x 128 image to an 8 x 16 x 16 feature map.

    The output has the shape of the Taskonomy encoder's, so either can feed the decoder.
    """

    input_size_px = COMPACT_INPUT_PX
    feature_shape = (8, 16, 16)

    def __init__(self) -> None:
        super().__init__()
        self.layers = nn.Sequential(
            _conv(3, 24, 5, 2),  # 64 x 64
            _conv(24, 32, 3, 2),  # 32 x 32
            _conv(32, 64, 3, 2),  # 16 x 16
            _conv(64, 64, 3, 1),
            nn.Conv2d(64, self.feature_shape[0], 1),
        )

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """Features (B, 8, 16, 16) of images (B, 3, 128, 128) in [-1, 1]."""
        return self.layers(images)


def build_encoder(kind: str) -> Encoder:
    """A freshly initialised encoder of ``kind``.

    Raises:
        ValueError: ``kind`` is not one of :data:`ENCODER_KINDS`.
    """
    if kind == "compact":
        return CompactEncoder()
    if kind == "taskonomy_normals":
        return TaskonomyEncoder()
    raise ValueError(f"unknown encoder {kind!r}; allowed: {', '.join(ENCODER_KINDS)}")


def load_encoder(kind: str, checkpoint: Path) -> Encoder:
    """The frozen encoder of ``kind`` with the weights in ``checkpoint``.

    Raises:
        FileNotFoundError: the checkpoint file does not exist.
        ValueError: the file is not a checkpoint of this encoder (names the file).
    """
    checkpoint = Path(checkpoint)
    if not checkpoint.is_file():
        raise FileNotFoundError(f"encoder checkpoint {checkpoint} does not exist")
    encoder = build_encoder(kind)
    if kind == "taskonomy_normals":
        state = load_taskonomy_state(checkpoint)
    else:
        state = _read_state(checkpoint)
    try:
        encoder.load_state_dict(state)
    except RuntimeError as error:
        raise ValueError(f"{checkpoint} does not hold a {kind} encoder: {error}") from error
    return freeze(encoder)


def freeze(encoder: Encoder) -> Encoder:
    """Put ``encoder`` in eval mode with its gradients off."""
    encoder.eval()
    for parameter in encoder.parameters():
        parameter.requires_grad_(False)
    return encoder


def _read_state(checkpoint: Path) -> dict[str, torch.Tensor]:
    data = read_torch_file(checkpoint, "encoder checkpoint")
    state = data.get("encoder", data) if isinstance(data, dict) else None
    if not isinstance(state, dict):
        raise ValueError(f"{checkpoint} holds no state dict")
    return state


def to_input(images: np.ndarray, size_px: int) -> torch.Tensor:
    """uint8 RGB images (B, H, W, 3) as the encoder's input (B, 3, S, S) in [-1, 1].

    Images of another size are resized with area averaging (what a camera's sensor does).
    """
    images = np.asarray(images)
    if images.ndim != 4 or images.shape[-1] != 3 or images.dtype != np.uint8:
        raise ValueError(f"images must be uint8 (B, H, W, 3), got {images.dtype} {images.shape}")
    if images.shape[1:3] != (size_px, size_px):
        images = np.stack([resize(image, size_px) for image in images])
    tensor = torch.from_numpy(np.ascontiguousarray(images)).permute(0, 3, 1, 2)
    return tensor.float().div_(127.5).sub_(1.0)
