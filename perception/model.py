"""The learned waypoint model: a frozen encoder and the decoder, saved as one file.

A model file (``torch.save`` of a dict, read with ``weights_only``) holds the format
version, the encoder kind and, for the compact encoder, its weights (the Taskonomy
encoder's weights stay in their own file, named by ``encoder_checkpoint``), the decoder
shape and weights, and free-form metadata (data manifest, training run).
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from flight.atomic_write import atomic_write
from perception.encoder_interface import Encoder
from perception.encoders import build_encoder, freeze, load_encoder, to_input
from perception.network import DecoderConfig, WaypointDecoder, state_vector
from perception.torchfile import read_torch_file

MODEL_FORMAT = 1


class WaypointModel:
    """Images and flight states to waypoints ``[x, y, z, yaw]`` (heading frame)."""

    def __init__(
        self,
        encoder_kind: str,
        encoder: Encoder,
        decoder: WaypointDecoder,
        encoder_checkpoint: Path | None = None,
        metadata: dict[str, Any] | None = None,
    ) -> None:
        self.encoder_kind = encoder_kind
        self.encoder = freeze(encoder)
        self.decoder = decoder.eval()
        self.encoder_checkpoint = encoder_checkpoint
        self.metadata = dict(metadata or {})

    @property
    def input_size_px(self) -> int:
        """Side of the square image the encoder sees."""
        return self.encoder.input_size_px

    @torch.no_grad()
    def encode(self, images: np.ndarray) -> torch.Tensor:
        """Flattened features (B, F) of uint8 RGB images (B, H, W, 3)."""
        return self.encoder(to_input(images, self.input_size_px)).flatten(1)

    @torch.no_grad()
    def predict(
        self,
        images: np.ndarray,
        goal_heading_m: np.ndarray,
        velocity_heading_mps: np.ndarray,
        yaw_rate_radps: np.ndarray,
    ) -> np.ndarray:
        """Waypoints (B, 4) for a batch of observations."""
        state = torch.from_numpy(state_vector(goal_heading_m, velocity_heading_mps, yaw_rate_radps))
        return self.decoder(self.encode(images), state).numpy().astype(np.float64)

    def save(self, path: Path) -> None:
        """Write the model to ``path`` (parent folders are created)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        data = {
            "format": MODEL_FORMAT,
            "encoder_kind": self.encoder_kind,
            "encoder": self.encoder.state_dict() if self.encoder_kind == "compact" else None,
            "encoder_checkpoint": None
            if self.encoder_checkpoint is None
            else str(self.encoder_checkpoint),
            "decoder_config": asdict(self.decoder.config),
            "feature_size": self.decoder.feature_size,
            "decoder": self.decoder.state_dict(),
            "metadata": self.metadata,
        }
        with atomic_write(path) as partial:
            torch.save(data, partial)


def load_model(path: Path, encoder_checkpoint: Path | None = None) -> WaypointModel:
    """Read a model file; ``encoder_checkpoint`` overrides the Taskonomy weights' path.

    Raises:
        FileNotFoundError: the model (or the encoder checkpoint it needs) is missing.
        ValueError: the file is corrupt or not a model of this format (names the file).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"model file {path} does not exist")
    data = read_torch_file(path, "model file")
    if not isinstance(data, dict) or data.get("format") != MODEL_FORMAT:
        raise ValueError(f"model file {path} is not a waypoint model of format {MODEL_FORMAT}")
    try:
        kind = str(data["encoder_kind"])
        if kind == "compact":
            encoder = build_encoder(kind)
            encoder.load_state_dict(data["encoder"])
            checkpoint = None
        else:
            checkpoint = Path(encoder_checkpoint or data["encoder_checkpoint"])
            encoder = load_encoder(kind, checkpoint)
        decoder = WaypointDecoder(
            int(data["feature_size"]), DecoderConfig(**data["decoder_config"])
        )
        decoder.load_state_dict(data["decoder"])
    except (KeyError, TypeError, RuntimeError) as error:
        raise ValueError(f"model file {path} is incomplete or mismatched: {error}") from error
    return WaypointModel(kind, encoder, decoder, checkpoint, data.get("metadata"))
