"""Scene files: loading them by name or path (files they name made absolute and checked),
the named scene sets, and writing a scene back as YAML."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import yaml

from flight.config import SUPPORTED_VERSION, ConfigError, load_config
from sim.scene import _ELEMENT_KEYS, Asset, Scene
from sim.scene_paths import PYBULLET_DATA_PREFIX, resolve_file
from sim.textures import PROCEDURAL_PREFIX

SCENES_DIR = Path(__file__).resolve().parent.parent / "configs" / "scenes"
SCENE_SETS: dict[str, tuple[str, ...]] = {
    "train": ("train_0", "train_1", "train_2", "train_3"),
    "novel": ("novel_0",),
    "wild": (
        "wild_0",
        "wild_1",
        "wild_2",
        "wild_3",
        "wild_4",
        "wild_5",
        "wild_6",
        "wild_7",
        "wild_8",
        "wild_9",
    ),
}
"""Named scene sets: ``train`` for learning, ``novel`` held out (other layout and looks),
``wild`` a held-out benchmark in other styles again (:mod:`sim.scene_gen_wild`)."""


def scene_set(name: str) -> list[str]:
    """The scene names of a named set (``train``, ``novel``).

    Raises:
        ConfigError: unknown set.
    """
    if name not in SCENE_SETS:
        raise ConfigError(f"unknown scene set {name!r}; known: {', '.join(SCENE_SETS)}")
    return list(SCENE_SETS[name])


def scene_names(token: str) -> list[str]:
    """A set name's scenes (``novel`` -> ``['novel_0']``); any other token (a scene name or a
    YAML path) stands for itself."""
    return scene_set(token) if token in SCENE_SETS else [token]


def load_scene(name_or_path: str | Path) -> Scene:
    """Load a scene by name (``configs/scenes/NAME.yaml``) or by path.

    Relative file paths in it (textures, assets) become absolute; every referenced
    file must exist. A scene of models only (assets, but no ``bounds_m``, rooms or
    walls) gets its ``bounds_m`` from their geometry (:mod:`sim.scene_geometry`).

    Raises:
        ConfigError: no such scene, the file is invalid or a file it names is missing.
    """
    path = Path(name_or_path)
    if path.suffix not in (".yaml", ".yml"):
        path = SCENES_DIR / f"{name_or_path}.yaml"
        if not path.exists():
            known = sorted(f.stem for f in SCENES_DIR.glob("*.yaml"))
            raise ConfigError(f"unknown scene {name_or_path!r}; known: {', '.join(known)}")
    scene = _resolve_files(load_config(path, Scene), path)
    if scene.assets and not (scene.bounds_m or scene.rooms or scene.walls):
        from sim.scene_geometry import geometry_bounds_m  # builds it: PyBullet

        scene = dataclasses.replace(scene, bounds_m=geometry_bounds_m(scene))
    return scene


def _resolve_files(scene: Scene, source: Path) -> Scene:
    """``scene`` with relative paths made absolute; raises ConfigError for missing files."""
    base_dir = source.resolve().parent

    def checked(spec: str, key: str) -> str:
        path = resolve_file(spec, base_dir)
        if not path.is_file():
            raise ConfigError(f"{source}: key '{key}': file not found: {path}")
        return spec if spec.startswith(PYBULLET_DATA_PREFIX) else str(path)

    def fix(item: Any, key: str) -> Any:
        changes = {}
        if isinstance(item, Asset):
            changes["path"] = checked(item.path, f"{key}.path")
        texture = getattr(item, "texture", None)
        if texture is not None and not texture.startswith(PROCEDURAL_PREFIX):
            changes["texture"] = checked(texture, f"{key}.texture")
        return dataclasses.replace(item, **changes) if changes else item

    changes: dict[str, Any] = {"floor": fix(scene.floor, "floor")}
    if scene.ceiling is not None:
        changes["ceiling"] = fix(scene.ceiling, "ceiling")
    for key in (*_ELEMENT_KEYS, "assets"):
        items = getattr(scene, key)
        changes[key] = tuple(fix(item, f"{key}[{i}]") for i, item in enumerate(items))
    return dataclasses.replace(scene, **changes)


def scene_to_yaml(scene: Scene, comment: str = "") -> str:
    """The scene file text of ``scene``: fields at their defaults are left out.

    Args:
        scene: the scene.
        comment: lines put at the top as YAML comments.
    """
    header = "".join(f"# {line}\n" if line else "#\n" for line in comment.splitlines())
    body = yaml.safe_dump(
        {"version": SUPPORTED_VERSION, **_plain(scene)},
        sort_keys=False,
        default_flow_style=None,
        width=100,
    )
    return header + body


def _plain(value: Any) -> Any:
    """Dataclasses as dicts without their default fields, tuples as lists."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        plain = {}
        for field in dataclasses.fields(value):
            item = getattr(value, field.name)
            if field.default is dataclasses.MISSING or item != field.default:
                plain[field.name] = _plain(item)
        return plain
    if isinstance(value, tuple):
        return [_plain(item) for item in value]
    return value
