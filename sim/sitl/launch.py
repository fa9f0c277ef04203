"""Start ``python -m sim.sitl`` as a subprocess and wait until it serves (tests, benchmarks)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

from flight.child_process import first_line

ROOT = Path(__file__).resolve().parents[2]
READY_TIMEOUT_S = 90.0


class SitlProcess:
    """``python -m sim.sitl ARGS`` in a subprocess of its own session, its stderr to ``log``.

    Raises:
        RuntimeError: it did not print its ready line in time (the log's end says why).
    """

    def __init__(self, log: Path, *args: str) -> None:
        self.log = log
        self._sink = log.open("w")
        self.process = subprocess.Popen(
            [sys.executable, "-m", "sim.sitl", *args],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=self._sink,
            text=True,
            start_new_session=True,
        )
        self.ready_line = self._wait_ready()

    def _wait_ready(self) -> str:
        line = first_line(self.process, READY_TIMEOUT_S)
        if "sim.sitl ready" not in line:
            self.process.kill()
            raise RuntimeError(f"sim.sitl did not start: {self.log.read_text()[-2000:]}")
        return line

    def stop(self, timeout_s: float = 20.0) -> int:
        """Ctrl+C, as a user would; the exit code."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        try:
            code = self.process.wait(timeout_s)
        finally:
            if self.process.poll() is None:
                os.killpg(self.process.pid, signal.SIGKILL)
            self._sink.close()
        return code
