"""Benchmark of ``flight.fly``'s setpoint stream through ``sim.sitl``, quiet and under load.

Starts ``python -m sim.sitl``, then flies ``python -m flight.fly`` (configs/sitl.yaml with
``vehicle.trajectory: stream``: the mode whose timing the vehicle feels) to 2 1 1 with the
shipped model, ``flights`` times with nothing else running and ``flights`` times with
``load`` CPU-bound burner processes beside it, alternately. Each figure is read on the
simulated Crazyflie's side (``link-stats``: when the packets arrived): the setpoint rate
from the median gap, the gaps' p99 and largest, and the mocap pose to its ``extpose``
latency's p99; beside them flight.fly's own (``host_*``: when it handed each setpoint and
pose to cflib); medians over the flights of each kind, as ``quiet_*`` and ``load_*``.
"""

from __future__ import annotations

import json
import multiprocessing
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from flight.hardware_profile import SITL_PROFILE
from sim.sitl.bus import ControlClient
from sim.sitl.launch import ROOT, SitlProcess

CONTROL = "tcp://127.0.0.1:19871"
GOAL = ("2", "1", "1")
FIGURES = {
    "setpoint_rate_hz": lambda link: 1000.0 / link["setpoint_gap_median_ms"],
    "setpoint_gap_p99_ms": lambda link: link["setpoint_gap_p99_ms"],
    "setpoint_gap_max_ms": lambda link: link["setpoint_gap_max_ms"],
    "mocap_to_extpose_p99_ms": lambda link: link["mocap_to_extpose_p99_ms"],
}
HOST_FIGURES = ("setpoint_gap_p99_ms", "setpoint_gap_max_ms", "mocap_to_extpose_p99_ms")
"""flight.fly's own figures (when it handed each setpoint and pose to cflib)."""
FLIGHT_TIMEOUT_S = 180.0


def _burn() -> None:
    """One core's worth of pure Python arithmetic, until terminated."""
    value = 0
    while True:
        value = (value * 31 + 7) % 1_000_003


def _fly(config: Path, folder: Path) -> dict[str, float]:
    """One flight through the running stand-ins; its link figures."""
    control = ControlClient(CONTROL)
    control.request("reset")
    out = folder / "flight.json"
    command = [sys.executable, "-m", "flight.fly", "--config", str(config), "--goal", *GOAL]
    completed = subprocess.run(
        [*command, "--json", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=FLIGHT_TIMEOUT_S,
    )
    if completed.returncode != 0 or not json.loads(out.read_text())["success"]:
        raise RuntimeError(f"the flight failed:\n{completed.stdout[-2000:]}")
    link = control.request("link-stats")
    host = json.loads(out.read_text())
    return {
        **{name: float(figure(link)) for name, figure in FIGURES.items()},
        **{f"host_{name}": float(host[name]) for name in HOST_FIGURES},
    }


def run(load: str = "2", flights: str = "3") -> dict[str, float]:
    """Stream figures with no load and beside ``load`` burners, ``flights`` of each."""
    rows: dict[str, list[dict[str, float]]] = {"quiet": [], "load": []}
    with tempfile.TemporaryDirectory(prefix="bench-stream-") as name:
        folder = Path(name)
        config = folder / "stream.yaml"
        text = SITL_PROFILE.read_text()
        config.write_text(text.replace("trajectory: upload", "trajectory: stream"))
        sitl = SitlProcess(folder / "sitl.log", "--reboot-on-disconnect")
        try:
            for _ in range(int(flights)):
                rows["quiet"].append(_fly(config, folder))
                burners = [multiprocessing.Process(target=_burn) for _ in range(int(load))]
                for burner in burners:
                    burner.start()
                try:
                    rows["load"].append(_fly(config, folder))
                finally:
                    for burner in burners:
                        burner.terminate()
                        burner.join()
        finally:
            sitl.stop()
    figures: dict[str, float] = {"load_processes": float(load), "flights_each": float(flights)}
    for kind, flown in rows.items():
        for figure in flown[0]:
            figures[f"{kind}_{figure}"] = statistics.median(row[figure] for row in flown)
    return figures
