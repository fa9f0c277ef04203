"""Waiting on a child process's ready line."""

from __future__ import annotations

import subprocess
import threading


def first_line(process: subprocess.Popen[str], timeout_s: float) -> str:
    """The first line the child prints on its stdout pipe, or "" if none comes in time
    (the reading thread is left behind, a daemon)."""
    stdout = process.stdout
    if stdout is None:
        raise ValueError("the process was started without stdout=PIPE")
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.append(stdout.readline()), daemon=True)
    reader.start()
    reader.join(timeout_s)
    return lines[0] if lines else ""
