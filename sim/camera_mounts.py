"""Cameras off their nominal, drawn per flight: the field of view a calibration may miss by,
the pitch a mount may have, the height above the body's centre the lens may sit at.

``tools.datagen --camera-jitter P`` flies that share of its flights with such a camera
(``SimWorld.mount``) while the network's view takes it for the profile's, so that the
network does not depend on one exact camera.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from flight.camera_config import CameraConfig

FOV_ERROR_DEG = 4.0
"""The field of view drawn within this much of the nominal (either way)."""
PITCH_DEG = 5.0
"""The pitch drawn within this much of the nominal (up or down)."""
HEIGHT_M = (-0.01, 0.02)
"""The lens's height above the nominal offset: from under the deck's board to a raised mount."""


def draw_mount(camera: CameraConfig, rng: np.random.Generator) -> CameraConfig:
    """``camera`` with its field of view, pitch and height drawn about the nominal."""
    x_m, y_m, z_m = camera.offset_m
    return dataclasses.replace(
        camera,
        horizontal_fov_deg=camera.horizontal_fov_deg + rng.uniform(-FOV_ERROR_DEG, FOV_ERROR_DEG),
        pitch_deg=camera.pitch_deg + rng.uniform(-PITCH_DEG, PITCH_DEG),
        offset_m=(x_m, y_m, z_m + rng.uniform(*HEIGHT_M)),
    )
