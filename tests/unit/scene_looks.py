"""What a scene looks like, for the tests that keep held-out styles apart: the procedural
texture kinds and the colours its floor, ceiling and elements use."""

from __future__ import annotations

from sim.scene import Scene
from sim.textures import parse_procedural


def texture_kinds(scene: Scene) -> set[str]:
    """The procedural texture kinds of the scene's floor, ceiling and elements."""
    items = [scene.floor, scene.ceiling, *(element for _, element in scene.elements())]
    specs = {getattr(item, "texture", None) for item in items}
    return {parse_procedural(spec)[0] for spec in specs if spec}


def colors(scene: Scene) -> set[tuple[float, ...]]:
    """The colours of the scene's floor, ceiling and elements."""
    items = [scene.floor, scene.ceiling, *(element for _, element in scene.elements())]
    return {tuple(item.color_rgba) for item in items if item is not None}
