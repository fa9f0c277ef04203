"""The learned policy: the waypoint network as a :class:`flight.interfaces.Policy`."""

from __future__ import annotations

import numpy as np
import torch

from flight.types import Observation, Waypoint
from perception.images import resize
from perception.model import WaypointModel
from perception.network import mirror_inputs, mirror_waypoints


class LearnedPolicy:
    """Proposes the network's waypoint for the camera image and the flight state.

    The image is resized to the encoder's input; goal, velocity and yaw rate are taken
    from the observation (heading frame). With ``mirror_average`` the network also sees
    the left-right mirrored observation (one batch of two) and the two answers are
    averaged, the mirrored one mirrored back: a steadier waypoint for one more image.
    """

    name = "learned"
    needs_image = True

    def __init__(self, model: WaypointModel, mirror_average: bool = True) -> None:
        self.model = model
        self.mirror_average = mirror_average

    def propose(self, observation: Observation) -> Waypoint:
        """The network's waypoint for ``observation``."""
        if observation.image is None:
            raise ValueError("the learned policy needs a camera frame")
        return self.waypoint(
            observation.image.rgb,
            observation.goal_heading_m,
            observation.velocity_heading_mps,
            observation.yaw_rate_radps,
        )

    def waypoint(
        self,
        rgb: np.ndarray,
        goal_heading_m: np.ndarray,
        velocity_heading_mps: np.ndarray,
        yaw_rate_radps: float,
    ) -> Waypoint:
        """The network's waypoint for an image and the flight state (heading frame)."""
        image = resize(rgb, self.model.input_size_px)
        goal = np.asarray(goal_heading_m, dtype=np.float64)
        velocity = np.asarray(velocity_heading_mps, dtype=np.float64)
        yaw_rate = float(yaw_rate_radps)
        if not self.mirror_average:
            (waypoint,) = self.model.predict(
                image[None], goal[None], velocity[None], np.array([yaw_rate])
            )
            return Waypoint(waypoint[:3], float(waypoint[3]))
        goal_m, velocity_m, yaw_rate_m = mirror_inputs(goal, velocity, np.array(yaw_rate))
        plain, mirrored = self.model.predict(
            np.stack([image, image[:, ::-1]]),
            np.stack([goal, goal_m]),
            np.stack([velocity, velocity_m]),
            np.array([yaw_rate, yaw_rate_m]),
        )
        back = mirror_waypoints(mirrored)
        position = (plain[:3] + back[:3]) / 2.0
        yaw = np.arctan2(np.sin(plain[3]) + np.sin(back[3]), np.cos(plain[3]) + np.cos(back[3]))
        return Waypoint(position, float(yaw))


def use_threads(count: int) -> None:
    """Run the network on ``count`` CPU threads (1 in each of several worker processes)."""
    torch.set_num_threads(count)
