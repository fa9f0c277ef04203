"""flight.atomic_write: a file is written whole or not at all."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flight.atomic_write import atomic_write, is_partial


def test_the_file_appears_only_when_the_block_ends(tmp_path: Path) -> None:
    target = tmp_path / "deep" / "folder" / "flight.npz"
    with atomic_write(target) as partial:
        np.savez_compressed(partial, x=np.arange(3))
        assert partial.parent == target.parent
        assert partial.name.endswith(".tmp.npz") and is_partial(partial)
        assert partial.exists() and not target.exists()
    assert not is_partial(target)
    with np.load(target) as data:
        assert data["x"].tolist() == [0, 1, 2]
    assert [p.name for p in target.parent.iterdir()] == ["flight.npz"]


def test_a_failed_write_leaves_the_old_file_and_no_partial(tmp_path: Path) -> None:
    target = tmp_path / "manifest.json"
    target.write_text("old")
    with pytest.raises(RuntimeError, match="disk full"), atomic_write(target) as partial:
        partial.write_text("half of the new")
        raise RuntimeError("disk full")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["manifest.json"]
