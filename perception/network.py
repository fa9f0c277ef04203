"""The waypoint network: frozen encoder features and the flight state to a waypoint.

The decoder is the paper's: 5 fully connected layers with ReLU over [encoder features,
goal, velocity, yaw rate], outputting ``[x, y, z, yaw]``. Goal, velocity and waypoint
are in the heading frame (the body frame without roll and pitch, ``flight.types``).
Outputs are bounded: the position by ``max_offset_m`` per axis, the yaw by pi.

The last layer gives the yaw as a direction ``(cos, sin)``, and the MSE is taken on
``[x, y, z, cos yaw, sin yaw]``: a turn of +179 degrees and one of -179 degrees are then
close targets, where the MSE of raw angles would average them to no turn at all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

GOAL_CLIP_M = 3.0  # farther goals are seen as this far, in their direction
STATE_SIZE = 8  # goal (3), log goal distance, velocity (3), yaw rate


@dataclass(frozen=True)
class DecoderConfig:
    """Shape of the decoder.

    Attributes:
        hidden_size: width of the four hidden layers.
        dropout: dropout after each hidden layer while training.
        feature_dropout: dropout on the encoder features while training.
        max_offset_m: bound on each axis of the output waypoint.
    """

    hidden_size: int = 256
    dropout: float = 0.1
    feature_dropout: float = 0.0
    max_offset_m: float = 2.0


DEFAULT_DECODER = DecoderConfig()


def state_vector(
    goal_heading_m: np.ndarray, velocity_heading_mps: np.ndarray, yaw_rate_radps: np.ndarray
) -> np.ndarray:
    """The decoder's state inputs (N, 8) from goals (N, 3), velocities (N, 3), yaw rates (N,).

    The goal enters as its direction scaled to at most ``GOAL_CLIP_M`` and as the log of
    its distance, so far goals do not swamp the other inputs.
    """
    goal = np.atleast_2d(np.asarray(goal_heading_m, dtype=np.float64))
    velocity = np.atleast_2d(np.asarray(velocity_heading_mps, dtype=np.float64))
    yaw_rate = np.atleast_1d(np.asarray(yaw_rate_radps, dtype=np.float64))
    distance = np.linalg.norm(goal, axis=1, keepdims=True)
    clipped = goal * np.minimum(1.0, GOAL_CLIP_M / np.maximum(distance, 1e-9))
    return np.concatenate(
        [clipped, np.log1p(distance), velocity, yaw_rate[:, None]], axis=1
    ).astype(np.float32)


class WaypointDecoder(nn.Module):
    """5 fully connected layers with ReLU: features and state to a bounded waypoint.

    Inputs are standardised with the training set's feature and state statistics,
    which are stored with the weights.
    """

    input_mean: torch.Tensor
    input_std: torch.Tensor

    def __init__(self, feature_size: int, config: DecoderConfig = DEFAULT_DECODER) -> None:
        super().__init__()
        self.feature_size = feature_size
        self.config = config
        width = config.hidden_size
        layers: list[nn.Module] = []
        in_size = feature_size + STATE_SIZE
        for _ in range(4):
            layers += [nn.Linear(in_size, width), nn.ReLU(inplace=True), nn.Dropout(config.dropout)]
            in_size = width
        layers.append(nn.Linear(width, 5))
        self.layers = nn.Sequential(*layers)
        self.feature_dropout = nn.Dropout(config.feature_dropout)
        self.register_buffer("input_mean", torch.zeros(feature_size + STATE_SIZE))
        self.register_buffer("input_std", torch.ones(feature_size + STATE_SIZE))

    def forward(self, features: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """Waypoints ``[x, y, z, yaw]`` (B, 4) from features (B, F) and state inputs (B, 8)."""
        encoded = self.encoded(features, state)
        yaw = torch.atan2(encoded[:, 4], encoded[:, 3])
        return torch.cat([encoded[:, :3], yaw[:, None]], dim=1)

    def encoded(self, features: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """The trained outputs ``[x, y, z, cos yaw, sin yaw]`` (B, 5)."""
        inputs = torch.cat([features.flatten(1), state], dim=1)
        inputs = (inputs - self.input_mean) / self.input_std
        inputs = torch.cat(
            [self.feature_dropout(inputs[:, : self.feature_size]), inputs[:, self.feature_size :]],
            dim=1,
        )
        raw = self.layers(inputs)
        position = torch.tanh(raw[:, :3]) * self.config.max_offset_m
        return torch.cat([position, nn.functional.normalize(raw[:, 3:], dim=1)], dim=1)


def encode_waypoints(waypoints: np.ndarray) -> np.ndarray:
    """Targets ``[x, y, z, cos yaw, sin yaw]`` (N, 5) of waypoints ``[x, y, z, yaw]`` (N, 4)."""
    waypoints = np.asarray(waypoints, dtype=np.float32)
    yaw = waypoints[:, 3]
    return np.column_stack([waypoints[:, :3], np.cos(yaw), np.sin(yaw)]).astype(np.float32)


def mirror_inputs(
    goal_heading_m: np.ndarray, velocity_heading_mps: np.ndarray, yaw_rate_radps: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Goal, velocity and yaw rate of the left-right mirrored flight (y and yaw flip sign)."""
    flip = np.array([1.0, -1.0, 1.0], dtype=np.float32)
    return goal_heading_m * flip, velocity_heading_mps * flip, -yaw_rate_radps


def mirror_waypoints(waypoints: np.ndarray) -> np.ndarray:
    """Waypoints ``[x, y, z, yaw]`` of the left-right mirrored flight."""
    return waypoints * np.array([1.0, -1.0, 1.0, -1.0], dtype=np.float32)
