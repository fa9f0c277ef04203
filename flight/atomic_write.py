"""Write a file whole or not at all: to a temporary name beside it, renamed into place."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_write(path: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``, renamed onto ``path`` when the block succeeds.

    The folder is made if missing. The temporary name keeps ``path``'s suffix (so numpy
    and PIL add none), ends in ``.tmp`` before it and holds the process id (two processes
    filling the same cache entry do not share one). If the block raises, the partial
    file is removed, so a reader finds the whole file or none.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f"{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        yield partial
        partial.replace(path)
    finally:
        partial.unlink(missing_ok=True)


def is_partial(path: Path) -> bool:
    """Whether ``path`` is the temporary file of an :func:`atomic_write` (one a killed
    process may have left), not a finished file."""
    return Path(path).stem.endswith(".tmp")
