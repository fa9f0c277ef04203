"""The light a camera render sees: PyBullet's one directional light, drawn per flight.

TinyRenderer shades each pixel as ambient + diffuse (Lambert) + specular terms of one
light at infinity; ``draw_lighting`` spreads those settings so that the network does not
learn one light. No shadows: TinyRenderer's shadow map stripes every lit floor and wall
with bands of false shadow (at any ``lightDistance``), which the network would learn.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

ELEVATION_DEG = (20.0, 80.0)
"""The light's height above the horizon: from a low window to overhead."""
AMBIENT = (0.3, 0.7)
DIFFUSE = (0.2, 0.6)
SPECULAR = (0.0, 0.2)
COLOUR_SPREAD = 0.15
"""Each channel of the light's colour within this much below white (warm to cool)."""


@dataclass(frozen=True)
class Lighting:
    """One directional light.

    Attributes:
        direction: unit vector toward the light, world frame.
        colour: its RGB colour, each in [0, 1].
        ambient, diffuse, specular: the shading coefficients.
    """

    direction: tuple[float, float, float]
    colour: tuple[float, float, float]
    ambient: float
    diffuse: float
    specular: float

    def render_arguments(self) -> dict[str, Any]:
        """Its keyword arguments of ``pybullet.getCameraImage``."""
        return {
            "lightDirection": list(self.direction),
            "lightColor": list(self.colour),
            "lightAmbientCoeff": self.ambient,
            "lightDiffuseCoeff": self.diffuse,
            "lightSpecularCoeff": self.specular,
            "shadow": 0,
        }


_DEFAULT_DIRECTION = np.array([-50.0, 30.0, 100.0]) / np.linalg.norm([-50.0, 30.0, 100.0])
DEFAULT_LIGHTING = Lighting(
    (float(_DEFAULT_DIRECTION[0]), float(_DEFAULT_DIRECTION[1]), float(_DEFAULT_DIRECTION[2])),
    (1.0, 1.0, 1.0),
    0.6,
    0.35,
    0.05,
)
"""TinyRenderer's own light in a Z-up world, given explicitly: a client keeps the last light
it was given, so a render after a drawn light must name the default to get it back."""


def draw_lighting(rng: np.random.Generator) -> Lighting:
    """A light from anywhere around the room, of any height in :data:`ELEVATION_DEG`,
    warm to cool, soft to harsh."""
    azimuth = rng.uniform(0.0, 2.0 * np.pi)
    elevation = np.radians(rng.uniform(*ELEVATION_DEG))
    direction = (
        float(np.cos(elevation) * np.cos(azimuth)),
        float(np.cos(elevation) * np.sin(azimuth)),
        float(np.sin(elevation)),
    )
    colour = tuple(float(v) for v in 1.0 - rng.uniform(0.0, COLOUR_SPREAD, 3))
    return Lighting(
        direction,
        (colour[0], colour[1], colour[2]),
        float(rng.uniform(*AMBIENT)),
        float(rng.uniform(*DIFFUSE)),
        float(rng.uniform(*SPECULAR)),
    )
