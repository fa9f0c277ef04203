"""Where a flight came from, for its log's ``flight`` metadata: revision, profile, model."""

from __future__ import annotations

import subprocess
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent


def git_revision() -> str:
    """The checkout's commit (with ``-dirty`` if files changed), or ``unknown``."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=REPO_ROOT,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return commit + ("-dirty" if status.strip() else "")


def flight_metadata(
    config: Path, policy: str, model: Path | None, seed: int | None = None
) -> dict[str, str]:
    """The ``flight`` metadata of a flight: its profile (the file's text), the policy,
    the model file and its hash (learned policy), the seed (simulated flights)."""
    metadata = {
        "config_path": str(config),
        "config": Path(config).read_text(),
        "policy": policy,
    }
    if seed is not None:
        metadata["seed"] = str(seed)
    if policy == "learned":
        from perception.files import SHIPPED_MODEL, file_sha256

        model_path = Path(model or SHIPPED_MODEL)
        metadata.update(model=str(model_path), model_sha256=file_sha256(model_path))
    return metadata
