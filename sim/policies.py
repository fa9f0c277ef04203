"""Every policy by name, for simulated flights: the direct one, the expert (which needs the
scene) and the learned one (in process; a real flight asks a perception worker)."""

from __future__ import annotations

from pathlib import Path

from flight.direct_policy import DirectPolicy
from flight.interfaces import Policy
from flight.sim_profile import SimProfile
from planning.expert import ExpertPolicy
from sim.expert_maps import profile_maps
from sim.scene import Scene

SIM_POLICY_NAMES = ("direct", "expert", "learned")


def make_sim_policy(
    name: str, profile: SimProfile, scene: Scene, seed: int = 0, model: Path | None = None
) -> Policy:
    """Build policy ``name`` for a flight in ``scene``.

    ``model`` is the learned policy's model file (default: the shipped one).

    Raises:
        ValueError: ``name`` is not one of :data:`SIM_POLICY_NAMES`, or the model file is
            corrupt.
        FileNotFoundError: the model file does not exist.
    """
    if name == "expert":
        maps, _ = profile_maps(profile, scene)
        navigation = profile.navigation
        return ExpertPolicy(
            maps,
            navigation.limits,
            navigation.view_cone,
            profile.expert,
            seed,
            navigation.end_condition,
        )
    if name == "learned":
        from perception.files import SHIPPED_MODEL
        from perception.model import load_model
        from perception.policy import LearnedPolicy

        return LearnedPolicy(load_model(model or SHIPPED_MODEL))
    if name == "direct":
        return DirectPolicy(profile.direct_max_step_m)
    raise ValueError(f"unknown policy {name!r}; allowed: {', '.join(SIM_POLICY_NAMES)}")
