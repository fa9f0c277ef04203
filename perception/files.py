"""The shipped model's and encoder's paths, file hashes and the decoder's default epochs,
without importing torch (flight logs and the data workers that fly only the expert need
them)."""

from __future__ import annotations

import hashlib
from pathlib import Path

SHIPPED_MODEL = Path(__file__).resolve().parent / "models" / "learned.pt"
DEFAULT_ENCODER = Path(__file__).resolve().parent / "models" / "encoder-compact.pt"
"""The shipped pretrained compact encoder."""
DECODER_EPOCHS = 20
"""``perception.train``'s epochs, and those of each DAgger round's retraining."""


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes (model identity in reports and logs)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
