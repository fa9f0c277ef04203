"""The policy that needs no learning: straight at the goal (a baseline, and the loop's proof;
:func:`sim.policies.make_sim_policy` builds every policy by name)."""

from __future__ import annotations

import numpy as np

from flight.types import Observation, Waypoint


class DirectPolicy:
    """Straight toward the goal, at most ``max_step_m`` ahead, facing the goal.

    It ignores the image and obstacles: a baseline and a proof of the loop.
    """

    name = "direct"
    needs_image = False

    def __init__(self, max_step_m: float = 1.0) -> None:
        if max_step_m <= 0:
            raise ValueError(f"max_step_m must be positive, got {max_step_m}")
        self.max_step_m = max_step_m

    def propose(self, observation: Observation) -> Waypoint:
        """A waypoint on the straight line to the goal, heading toward it."""
        offset = observation.goal_heading_m
        distance_m = float(np.linalg.norm(offset))
        if distance_m > self.max_step_m:
            offset = offset * (self.max_step_m / distance_m)
        horizontal_m = float(np.hypot(offset[0], offset[1]))
        yaw_rad = float(np.arctan2(offset[1], offset[0])) if horizontal_m > 0.05 else 0.0
        return Waypoint(offset, yaw_rad)
