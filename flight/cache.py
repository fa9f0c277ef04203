"""The project's cache folder: ``$CF_NAV_CACHE``, by default ``~/.cache/cf-nav``."""

from __future__ import annotations

import os
from pathlib import Path


def cache_root() -> Path:
    """The cache folder (read from the environment at each call)."""
    return Path(os.environ.get("CF_NAV_CACHE", Path.home() / ".cache" / "cf-nav"))
