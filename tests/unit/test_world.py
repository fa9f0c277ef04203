"""The simulated world: its clearance (the nearest obstacle, however many bodies it has),
its restart for another flight and the pool that keeps worlds between flights."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p

from flight.direct_policy import DirectPolicy
from flight.loop import NavigationLoop
from flight.sim_profile import load_sim_profile
from sim.scene_files import load_scene
from sim.world import CLEARANCE_HORIZON_M, SimWorld, WorldPool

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


def _fly_straight(world: SimWorld, goal_m: tuple[float, float, float]) -> tuple[str, np.ndarray]:
    """The direct policy's flight to ``goal_m``: its outcome and track."""
    profile = load_sim_profile()
    loop = NavigationLoop(
        world.vehicle,
        world.camera,
        world.clock,
        DirectPolicy(profile.direct_max_step_m),
        profile.navigation,
        [world.check],
    )
    result = loop.fly_to(np.array(goal_m))
    return result.outcome, result.track


def test_a_restarted_world_flies_as_a_new_one_even_after_a_crash(tmp_path: Path) -> None:
    (tmp_path / "s.yaml").write_text(
        "version: 1\nname: t\nboxes:\n  - {center_m: [2.0, 0.0, 1.0], size_m: [0.4, 2.0, 2.0]}\n"
    )
    scene = load_scene(tmp_path / "s.yaml")
    profile = load_sim_profile()
    start, clear_goal = (0.5, 0.0, 1.0), (0.5, 1.5, 1.2)
    with SimWorld(profile, scene, start) as fresh:
        expected = _fly_straight(fresh, clear_goal)
    with SimWorld(profile, scene, start) as world:
        crash, _ = _fly_straight(world, (3.5, 0.0, 1.0))  # straight into the box
        assert crash == "collided" and world.collided
        world.restart(start)
        assert not world.collided and world.clock.now_s() == 0.0
        outcome, track = _fly_straight(world, clear_goal)
    assert outcome == expected[0] == "reached"
    np.testing.assert_array_equal(track, expected[1])


def test_a_pool_keeps_one_world_per_scene_and_look_and_closes_the_oldest() -> None:
    profile = load_sim_profile()
    empty, room = load_scene("empty"), load_scene("room")
    pool = WorldPool(profile, capacity=2)
    first = pool.world(empty, "own", (0.0, 0.0, 1.0), 0.0)
    assert pool.world(empty, "own", (1.0, 0.0, 1.0), 0.0) is first
    np.testing.assert_allclose(first.vehicle.state().position_m, (1.0, 0.0, 1.0))
    other_look = pool.world(empty, "repainted", (0.0, 0.0, 1.0), 0.0)
    assert other_look is not first
    pool.world(room, "own", (1.0, 1.0, 1.0), 0.0)  # a third world: the oldest is closed
    assert not p.isConnected(first.physics.client)
    assert p.isConnected(other_look.physics.client)
    pool.close()
    assert not p.isConnected(other_look.physics.client)
