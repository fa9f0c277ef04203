"""The simulated world's clearance: the nearest obstacle, however many bodies it has."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p

from sim.profile import load_sim_profile
from sim.scene import load_scene
from sim.world import CLEARANCE_HORIZON_M, SimWorld

# A fixed two-link body: a small box at its base and a post on a link 3 m away in x.
TWO_LINKS_URDF = """<robot name="two">
  <link name="base"><collision><geometry><box size="0.2 0.2 0.2"/></geometry></collision>
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial></link>
  <link name="post"><collision><geometry><box size="0.2 0.2 2.0"/></geometry></collision>
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial></link>
  <joint name="fixed" type="fixed"><parent link="base"/><child link="post"/>
    <origin xyz="3 0 1"/></joint>
</robot>
"""


def _every_body_m(world: SimWorld) -> float:
    nearest = CLEARANCE_HORIZON_M
    for body_id in world.obstacle_ids:
        for point in p.getClosestPoints(
            world.physics.drone_id,
            body_id,
            distance=CLEARANCE_HORIZON_M,
            physicsClientId=world.physics.client,
        ):
            nearest = min(nearest, point[8])
    return float(nearest)


def test_the_clearance_is_the_nearest_of_every_body_and_link(tmp_path: Path) -> None:
    (tmp_path / "two.urdf").write_text(TWO_LINKS_URDF)
    (tmp_path / "s.yaml").write_text(
        "version: 1\nname: t\n"
        "boxes:\n  - {center_m: [3.0, 1.5, 0.5], size_m: [0.4, 0.4, 1.0]}\n"
        "assets:\n  - {path: two.urdf, position_m: [0, 0, 0.1]}\n"
    )
    with SimWorld(load_sim_profile(), load_scene(tmp_path / "s.yaml"), (1.0, 0.0, 1.0)) as world:
        # Beside the post, the base link is 2.7 m away and the box 1.2 m: the post is nearest.
        world.physics.reset(np.array([2.6, 0.0, 1.0]), 0.0, hovering=True)
        beside_post = world.clearance_m()
        assert beside_post is not None and beside_post < 0.35
        assert beside_post == _every_body_m(world)
        rng = np.random.default_rng(0)
        for position in rng.uniform((-1.0, -1.5, 0.3), (5.0, 3.0, 2.0), (40, 3)):
            world.physics.reset(position, 0.0, hovering=True)
            assert world.clearance_m() == _every_body_m(world)
