"""Appearance randomisation: new looks of the same geometry, never in the held-out kinds."""

from __future__ import annotations

import numpy as np
import pytest

from flight.sim_profile import load_sim_profile
from sim.appearance import HELD_OUT_KINDS, REPAINT_KINDS, TRAIN_KINDS, SceneRepainter
from sim.scene_files import load_scene
from sim.scene_gen import STYLES
from sim.scene_gen_wild import WILD_TEXTURE_KINDS
from sim.textures import render_recoloured_texture, render_texture
from sim.world import SimWorld


def test_repainting_uses_only_the_training_style_kinds() -> None:
    train, novel = STYLES["train"].look, STYLES["novel"].look

    def kinds(look: object) -> set[str]:
        names = ("floor_kinds", "wall_kinds", "ceiling_kinds", "furniture_kinds")
        return {kind for name in names for kind in getattr(look, name)}

    assert set(TRAIN_KINDS) == kinds(train)
    assert set(HELD_OUT_KINDS) == kinds(novel) | set(WILD_TEXTURE_KINDS)  # novel's and wild's
    assert set(TRAIN_KINDS) < set(REPAINT_KINDS)
    assert not set(REPAINT_KINDS) & set(HELD_OUT_KINDS)


def test_a_held_out_or_unknown_kind_is_refused() -> None:
    with SimWorld(load_sim_profile(), load_scene("room"), [0.0, 0.0, 1.0]) as world:
        bodies = [*world.obstacle_ids, world.physics.floor_id]
        for kinds in (["tiles", "bricks"], ["no_such_kind"], []):
            with pytest.raises(ValueError, match="allowed: checker, wood"):
                SceneRepainter(world.physics.client, bodies, np.random.default_rng(0), kinds)


def test_recoloured_textures_are_seeded_and_differ_from_the_palette_ones() -> None:
    first = render_recoloured_texture("tiles", 7)
    assert np.array_equal(first, render_recoloured_texture("tiles", 7))
    assert not np.array_equal(first, render_recoloured_texture("tiles", 8))
    assert not np.array_equal(first, render_texture("tiles", 7))


@pytest.mark.parametrize("kinds", [TRAIN_KINDS, ("stripes", "mosaic", "speckle", "plaid")])
def test_a_repainted_scene_looks_different_and_collides_the_same(kinds: tuple[str, ...]) -> None:
    profile = load_sim_profile()
    with SimWorld(profile, load_scene("room"), [0.0, 0.0, 1.0]) as world:
        pose = world.pose_source.latest()
        before = world.camera.render(pose)[0]
        clearance = world.check(0.0, world.vehicle.state())
        distance_m = world.min_clearance_m
        bodies = [*world.obstacle_ids, world.physics.floor_id]
        SceneRepainter(world.physics.client, bodies, np.random.default_rng(0), kinds).repaint()
        after = world.camera.render(pose)[0]
        assert world.check(0.0, world.vehicle.state()) == clearance
        assert world.min_clearance_m == distance_m
    assert np.abs(before.astype(int) - after.astype(int)).mean() > 10.0
