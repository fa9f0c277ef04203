"""What the commands share: bad input is one line on stderr (exit 2); reports are JSON."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any, NoReturn


class ArgumentParser(argparse.ArgumentParser):
    """argparse whose errors are one line, ``PROG: error: MESSAGE`` (usage is in --help)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def write_json(path: Path, report: Any) -> None:
    """Write a command's report to ``path`` (its folder made if need be) as indented JSON."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2) + "\n")
