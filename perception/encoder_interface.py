"""What every image encoder is: the base class the compact and the Taskonomy encoders share."""

from __future__ import annotations

from torch import nn


class Encoder(nn.Module):
    """An image encoder: ``forward`` maps (B, 3, S, S) in [-1, 1] to (B, C, H, W) features.

    Attributes:
        input_size_px: the side S of the square input.
        feature_shape: (C, H, W) of the output.
    """

    input_size_px: int
    feature_shape: tuple[int, int, int]

    @property
    def feature_size(self) -> int:
        """Number of features per image (C * H * W)."""
        channels, height, width = self.feature_shape
        return channels * height * width
