"""The mid-level surface-normals encoder of Sax et al. (2018), rebuilt to load its weights.

This is the encoder of the ``visualpriors`` package (``TaskonomyEncoder`` in
``visualpriors/taskonomy_network.py``): a ResNet-50 trunk (bottleneck blocks, [3, 4, 6, 3])
whose downsampling stops at 1/16 of the input, followed by a 3 x 3 convolution compressing
2048 channels to 8, batch norm, ReLU and a per-channel group norm. A 256 x 256 RGB image in
[-1, 1] becomes an 8 x 16 x 16 feature map. Module names and parameter shapes match the
original, so its published checkpoints load strictly.

The file a user needs is the visualpriors ``normal`` encoder checkpoint,
``normal_encoder-<sha256>.pth`` from the visualpriors release (the PyTorch assets of
``alexsax/visual-prior``). Nothing is downloaded here: the path of the local file is
configured with the model config key ``encoder_checkpoint``.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from perception.encoder_interface import Encoder
from perception.torchfile import read_torch_file

EXPANSION = 4  # output channels of a bottleneck block per channel of its 3 x 3 convolution
BLOCKS_PER_STAGE = (3, 4, 6, 3)  # ResNet-50
COMPRESSED_CHANNELS = 8


class Bottleneck(nn.Module):
    """ResNet bottleneck block: 1 x 1, 3 x 3 (carrying the stride), 1 x 1, plus a shortcut."""

    def __init__(
        self, in_channels: int, planes: int, stride: int = 1, downsample: nn.Module | None = None
    ) -> None:
        super().__init__()
        out_channels = planes * EXPANSION
        self.conv1 = nn.Conv2d(in_channels, planes, kernel_size=1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.conv2 = nn.Conv2d(planes, planes, kernel_size=3, stride=stride, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.conv3 = nn.Conv2d(planes, out_channels, kernel_size=1, bias=False)
        self.bn3 = nn.BatchNorm2d(out_channels)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = downsample

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """The block's output; the shortcut is ``downsample`` of the input when set."""
        out = self.relu(self.bn1(self.conv1(features)))
        out = self.relu(self.bn2(self.conv2(out)))
        out = self.bn3(self.conv3(out))
        shortcut = features if self.downsample is None else self.downsample(features)
        return self.relu(out + shortcut)


def _stage(in_channels: int, planes: int, blocks: int, stride: int) -> nn.Sequential:
    """One ResNet stage arranged as in visualpriors.

    The first block projects the channels (1 x 1 convolution and batch norm, stride 1); the
    stride, if any, sits in the *last* block, whose shortcut is then a parameter-free 1 x 1
    max pool with that stride.
    """
    out_channels = planes * EXPANSION
    projection = None
    if in_channels != out_channels:
        projection = nn.Sequential(
            nn.Conv2d(in_channels, out_channels, kernel_size=1, stride=1, bias=False),
            nn.BatchNorm2d(out_channels),
        )
    layers: list[nn.Module] = [Bottleneck(in_channels, planes, downsample=projection)]
    layers += [Bottleneck(out_channels, planes) for _ in range(blocks - 2)]
    pool = nn.Sequential(nn.MaxPool2d(kernel_size=1, stride=stride)) if stride != 1 else None
    layers.append(Bottleneck(out_channels, planes, stride, pool))
    return nn.Sequential(*layers)


class TaskonomyEncoder(Encoder):
    """The visualpriors Taskonomy encoder: (B, 3, 256, 256) in [-1, 1] to (B, 8, 16, 16).

    Spatial sizes for a 256 px input: stem convolution 128, max pool 64, layer1 32,
    layer2 16, layer3 and layer4 16.
    """

    input_size_px = 256
    feature_shape = (COMPRESSED_CHANNELS, 16, 16)

    def __init__(self) -> None:
        super().__init__()
        # The original zero-pads the input by 3 px and convolves unpadded: the same thing.
        self.conv1 = nn.Conv2d(3, 64, kernel_size=7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(kernel_size=3, stride=2, padding=0, ceil_mode=True)
        self.layer1 = _stage(64, 64, BLOCKS_PER_STAGE[0], stride=2)
        self.layer2 = _stage(64 * EXPANSION, 128, BLOCKS_PER_STAGE[1], stride=2)
        self.layer3 = _stage(128 * EXPANSION, 256, BLOCKS_PER_STAGE[2], stride=1)
        self.layer4 = _stage(256 * EXPANSION, 512, BLOCKS_PER_STAGE[3], stride=1)
        self.compress1 = nn.Conv2d(
            512 * EXPANSION, COMPRESSED_CHANNELS, kernel_size=3, stride=1, padding=1, bias=False
        )
        self.compress_bn = nn.BatchNorm2d(COMPRESSED_CHANNELS)
        self.relu1 = nn.ReLU(inplace=True)
        # One channel per group, no affine parameters: nothing in the state dict.
        self.groupnorm = nn.GroupNorm(COMPRESSED_CHANNELS, COMPRESSED_CHANNELS, affine=False)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """Features (B, 8, 16, 16) of images (B, 3, 256, 256) in [-1, 1]."""
        x = self.maxpool(self.relu(self.bn1(self.conv1(images))))
        x = self.layer4(self.layer3(self.layer2(self.layer1(x))))
        x = self.relu1(self.compress_bn(self.compress1(x)))
        return self.groupnorm(x)


def load_taskonomy_state(path: Path) -> dict[str, torch.Tensor]:
    """The encoder's state dict from a visualpriors checkpoint file.

    Accepts the published layout ``{"state_dict": {...}}`` or a bare state dict, with or
    without the ``module.`` prefix that ``nn.DataParallel`` adds to every key. Only tensors
    are unpickled (``weights_only``); no code in the file runs.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ValueError: the file is unreadable or holds no state dict (the message names it).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"Taskonomy encoder checkpoint {path} does not exist")
    data = read_torch_file(path, "Taskonomy encoder checkpoint")
    if isinstance(data, dict) and "state_dict" in data:
        data = data["state_dict"]
    if not isinstance(data, dict) or not data:
        raise ValueError(f"{path} holds no state dict (found {type(data).__name__})")
    state: dict[str, torch.Tensor] = {}
    for key, value in data.items():
        if not isinstance(key, str) or not isinstance(value, torch.Tensor):
            raise ValueError(f"{path} holds no state dict (entry {key!r} is not a named tensor)")
        state[key.removeprefix("module.")] = value
    return state
