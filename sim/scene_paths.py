"""Where the files a scene names are: ``pybullet_data:<path>``, absolute, or relative."""

from __future__ import annotations

from pathlib import Path

import pybullet_data

PYBULLET_DATA_PREFIX = "pybullet_data:"


def resolve_file(spec: str, base_dir: Path | None = None) -> Path:
    """The file a scene names: ``pybullet_data:<path>``, absolute, or relative to ``base_dir``."""
    if spec.startswith(PYBULLET_DATA_PREFIX):
        return Path(pybullet_data.getDataPath()) / spec[len(PYBULLET_DATA_PREFIX) :]
    path = Path(spec).expanduser()
    return path if path.is_absolute() or base_dir is None else base_dir / path
