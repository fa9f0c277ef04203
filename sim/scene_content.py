"""What a scene's caches are keyed by: its settings and the bytes of every file it depends on.

A scene names asset and texture files; a URDF names its meshes (and their materials), an
OBJ its material library, a material library its texture images. Editing any of them
changes :func:`scene_sha256`, so the maps, episodes and resumable records made from the
old files are not reused (a path alone would be).
"""

from __future__ import annotations

import hashlib
import re
import xml.etree.ElementTree as ElementTree
from pathlib import Path

from sim.scene import Scene
from sim.scene_paths import resolve_file
from sim.textures import PROCEDURAL_PREFIX

_OBJ_LIBRARY = re.compile(r"^\s*mtllib\s+(.+?)\s*$", re.MULTILINE)
_MTL_MAPS = re.compile(r"^\s*(?:map_\w+|bump|disp|decal|refl)\s.*?(\S+)\s*$", re.M)  # options first
_PACKAGE_PREFIX = "package://"


def scene_sha256(scene: Scene) -> str:
    """Hex SHA-256 of the scene's settings and of every file it depends on, in order."""
    digest = hashlib.sha256(repr(scene).encode())
    for path in scene_dependencies(scene):
        digest.update(str(path).encode() + b"\0")
        digest.update(path.read_bytes() if path.is_file() else b"missing")
    return digest.hexdigest()


def scene_dependencies(scene: Scene) -> list[Path]:
    """Every file the scene depends on: its assets and texture files, and the files they
    name in turn (URDF meshes, OBJ material libraries, their images), each once."""
    found: dict[Path, None] = {}
    textures = [
        getattr(item, "texture", None)
        for item in (scene.floor, scene.ceiling, *(e for _, e in scene.elements()), *scene.assets)
    ]
    for texture in textures:
        if texture is not None and not texture.startswith(PROCEDURAL_PREFIX):
            found[resolve_file(texture)] = None
    for asset in scene.assets:
        _add_with_references(resolve_file(asset.path), found)
    return list(found)


def _add_with_references(path: Path, found: dict[Path, None]) -> None:
    """``path`` and, recursively, the files it names (read as text when it is a URDF, an
    OBJ or a material library)."""
    if path in found:
        return
    found[path] = None
    if not path.is_file():
        return
    suffix = path.suffix.lower()
    if suffix == ".urdf":
        names = _urdf_files(path)
    elif suffix == ".obj":
        names = _OBJ_LIBRARY.findall(path.read_text(errors="replace"))
    elif suffix == ".mtl":
        names = _MTL_MAPS.findall(path.read_text(errors="replace"))
    else:
        return
    for name in names:
        _add_with_references(path.parent / name.removeprefix(_PACKAGE_PREFIX), found)


def _urdf_files(path: Path) -> list[str]:
    """The mesh and texture file names a URDF gives (as written, relative to its folder)."""
    try:
        root = ElementTree.parse(path).getroot()
    except ElementTree.ParseError:
        return []  # PyBullet refuses it when the scene is built
    names = [mesh.get("filename", "") for mesh in root.iter("mesh")]
    names += [texture.get("filename", "") for texture in root.iter("texture")]
    return [name for name in names if name]
