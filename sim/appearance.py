"""Appearance randomisation of a built scene: training data in many looks of one geometry.

Domain randomisation for the learned policy's data: every visual part of the scene (the
floor included) is repainted with a texture of one of the given kinds (by default the
*training* style's, ``TRAIN_KINDS``) whose colours are drawn at random, under a random
tint. ``REPAINT_KINDS`` adds patterns no scene style uses (stripes, mosaic, speckle,
plaid). The held-out styles' texture kinds (``HELD_OUT_KINDS``: the novel style's and
the wild set's) and palettes are never used, so those scenes stay unseen. Collision
geometry is untouched.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pybullet as p

from sim.scene_gen_wild import WILD_TEXTURE_KINDS
from sim.textures import TEXTURE_KINDS, recoloured_texture_file

TRAIN_KINDS = ("checker", "wood", "tiles", "noise")  # the train style's kinds (sim.scene_gen)
HELD_OUT_KINDS = ("bricks", "dots", "waves", *WILD_TEXTURE_KINDS)  # novel's and wild's
REPAINT_KINDS = tuple(kind for kind in TEXTURE_KINDS if kind not in HELD_OUT_KINDS)
POOL_TEXTURES = 16
SEEDS_PER_KIND = 256
TINT_RANGE = (0.6, 1.0)


class SceneRepainter:
    """Repaints the visual parts of bodies with random recoloured textures.

    A pool of ``POOL_TEXTURES`` textures is loaded into the client once; each
    :meth:`repaint` gives every part a texture from the pool and a tint (so a repaint
    does not depend on the look before it). ``loaded`` maps texture files to the ids of
    textures already loaded into the client; files loaded here are added to it, so a
    client kept between flights loads each file once.
    """

    def __init__(
        self,
        client: int,
        body_ids: Sequence[int],
        rng: np.random.Generator,
        kinds: Sequence[str] = TRAIN_KINDS,
        loaded: dict[str, int] | None = None,
    ) -> None:
        """Raises ValueError when ``kinds`` is empty or holds a kind not in ``REPAINT_KINDS``."""
        refused = [kind for kind in kinds if kind not in REPAINT_KINDS]
        if refused or not kinds:
            raise ValueError(
                f"repaint kinds {refused or '(none)'} not allowed; "
                f"allowed: {', '.join(REPAINT_KINDS)}"
            )
        self._client = client
        self._rng = rng
        pool = rng.choice(list(kinds), POOL_TEXTURES)
        seeds = rng.integers(0, SEEDS_PER_KIND, POOL_TEXTURES)
        loaded = {} if loaded is None else loaded
        self._textures = []
        for kind, seed in zip(pool, seeds, strict=True):
            path = str(recoloured_texture_file(str(kind), int(seed)))
            if path not in loaded:
                loaded[path] = p.loadTexture(path, physicsClientId=client)
            self._textures.append(loaded[path])
        self._parts = [
            (body, int(shape[1]))
            for body in body_ids
            for shape in p.getVisualShapeData(body, physicsClientId=client)
        ]

    def repaint(self) -> None:
        """A new random look for every part."""
        for body, link in self._parts:
            texture = self._textures[int(self._rng.integers(len(self._textures)))]
            tint = [*self._rng.uniform(*TINT_RANGE, 3), 1.0]
            p.changeVisualShape(
                body,
                link,
                textureUniqueId=texture,
                rgbaColor=tint,
                physicsClientId=self._client,
            )
