"""The simulated onboard camera: a PyBullet render from the vehicle's pose."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pybullet as p

from flight.camera_config import CameraConfig
from flight.frames import quat_to_matrix
from flight.types import Frame, Pose
from sim.lighting import DEFAULT_LIGHTING


class PinholeRenderer:
    """Renders a pinhole camera's view from a body pose with PyBullet's TinyRenderer."""

    def __init__(self, client: int, config: CameraConfig) -> None:
        self._client = client
        self._config = config
        self.lighting = DEFAULT_LIGHTING
        """The light of the renders."""
        self._projection = p.computeProjectionMatrixFOV(
            fov=config.vertical_fov_deg,
            aspect=config.width_px / config.height_px,
            nearVal=config.near_m,
            farVal=config.far_m,
        )
        pitch = np.radians(config.pitch_deg)
        # Camera axes in the body frame: forward tilted up by the pitch, and its up vector.
        self._forward_body = np.array([np.cos(pitch), 0.0, np.sin(pitch)])
        self.up_body = np.array([-np.sin(pitch), 0.0, np.cos(pitch)])
        """The camera's up axis in the body frame."""

    def render(self, pose: Pose, depth: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
        """The view from the body pose ``pose``: RGB (H, W, 3) uint8 and, with ``depth``,
        the metric depth along the optical axis (H, W)."""
        rotation = quat_to_matrix(pose.quat_xyzw)
        eye = pose.position_m + rotation @ np.asarray(self._config.offset_m)
        view = p.computeViewMatrix(
            cameraEyePosition=eye,
            cameraTargetPosition=eye + rotation @ self._forward_body,
            cameraUpVector=rotation @ self.up_body,
        )
        width, height = self._config.width_px, self._config.height_px
        _, _, rgba, buffer, _ = p.getCameraImage(
            width,
            height,
            viewMatrix=view,
            projectionMatrix=self._projection,
            renderer=p.ER_TINY_RENDERER,
            flags=p.ER_NO_SEGMENTATION_MASK,
            physicsClientId=self._client,
            **self.lighting.render_arguments(),
        )
        image = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)
        rgb = np.ascontiguousarray(image[:, :, :3])
        if not depth:
            return rgb, None
        near, far = self._config.near_m, self._config.far_m
        buffer = np.asarray(buffer, dtype=np.float64).reshape(height, width)
        return rgb, far * near / (far - (far - near) * buffer)


class SimCamera(PinholeRenderer):
    """The simulated onboard camera: renders the view from the vehicle's pose when a
    frame is asked for.

    Differs from the AI-deck: no lens distortion, no noise, no motion blur or rolling
    shutter, no Bayer pattern (``sim.aideck_sensor`` models those); the frame is
    rendered at the instant it is asked for, so it has no transport latency.
    """

    def __init__(
        self,
        client: int,
        config: CameraConfig,
        pose: Callable[[], Pose],
        now_s: Callable[[], float],
    ) -> None:
        super().__init__(client, config)
        self._pose = pose
        self._now_s = now_s

    def latest(self) -> Frame:
        """Render and return the current view."""
        rgb, _ = self.render(self._pose())
        return Frame(stamp_s=self._now_s(), rgb=rgb)
