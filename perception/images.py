"""Camera images as the network takes them, without importing torch (data workers that
fly only the expert need not load it)."""

from __future__ import annotations

import cv2
import numpy as np

COMPACT_INPUT_PX = 128
"""The side of the compact encoder's square input (the images the data records)."""


def resize(image: np.ndarray, size_px: int) -> np.ndarray:
    """One uint8 RGB image resized to ``size_px`` x ``size_px`` by area averaging."""
    if image.shape[:2] == (size_px, size_px):
        return image
    return cv2.resize(image, (size_px, size_px), interpolation=cv2.INTER_AREA)
