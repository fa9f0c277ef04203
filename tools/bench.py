"""``python -m tools.bench NAME [--json PATH] [--SETTING VALUE ...]``: run a benchmark and
report medians. A benchmark's own settings (its keyword parameters) follow as flags.

Benchmarks:
    datagen: tools.datagen's samples per CPU second, this tree against ``--baseline REV``
        (default 53eb444) or ``--current REV``, expert-flown and network-flown rounds
        (``--samples``, ``--repeats``, ``--scenes``: default 1000 in train_0).
    planner: min-snap closed form (single and batched) against the stacked linear solve.
    sim: physics real-time factor with the controller in the loop, camera frame time.
    expert: one goal's Fast Marching field and slope-limited paths in the novel scene,
        time and candidates per decision.
    perception: the learned policy's step, its encoder and decoder, the paper's ResNet-50 encoder.
    precision: the decoder's training steps per second in bfloat16 and in float32.
    recorder: the flight loop's tick latency with and without a flight log, same flights.
    sitl: the sim.sitl stand-ins through cflib, motioncapture and CPX (connect, log, rates).
    stream: flight.fly's setpoint stream through sim.sitl, quiet and beside ``--load N``
        CPU-bound processes (rate, gap p99 and max, mocap to extpose p99).
    ray: seconds per 100 cheap flights with --ray local against the local pool, same flights.
    tracking: the onboard controllers' closed-loop tracking (RMS, max) on hover, steps and
        min-snap tours at 0.5, 1 and 1.5 m/s, this tree against ``--baseline REV``.
    train: perception.train's encoding and epochs on synthetic data, the code of 53eb444
        against this tree (``--samples``: default the shipped model's 213,511).
"""

from __future__ import annotations

import inspect
import sys
from collections.abc import Callable
from pathlib import Path

from flight.cli import ArgumentParser, write_json
from sim.batch import RayMissingError
from tools import (
    bench_datagen,
    bench_expert,
    bench_perception,
    bench_planner,
    bench_precision,
    bench_ray,
    bench_recorder,
    bench_sim,
    bench_sitl,
    bench_stream,
    bench_tracking,
    bench_train,
)

BENCHMARKS: dict[str, Callable[..., dict[str, float]]] = {
    "datagen": bench_datagen.run,
    "expert": bench_expert.run,
    "perception": bench_perception.run,
    "planner": bench_planner.run,
    "precision": bench_precision.run,
    "ray": bench_ray.ray_overhead,
    "recorder": bench_recorder.run,
    "sim": bench_sim.run,
    "sitl": bench_sitl.run,
    "stream": bench_stream.run,
    "tracking": bench_tracking.run,
    "train": bench_train.run,
}


def main(argv: list[str] | None = None) -> int:
    """Run the named benchmark, print its figures and optionally write them as JSON."""
    parser = ArgumentParser(
        prog="python -m tools.bench",
        description=__doc__,
    )
    parser.add_argument("name", choices=sorted(BENCHMARKS), help="the benchmark to run")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the figures as JSON")
    args, rest = parser.parse_known_args(argv)
    run = BENCHMARKS[args.name]
    settings = inspect.signature(run).parameters
    options: dict[str, str] = {}
    while rest:
        flag, *rest = rest
        key = flag.removeprefix("--").replace("-", "_")
        if not flag.startswith("--") or key not in settings or not rest:
            allowed = ", ".join(f"--{name.replace('_', '-')} VALUE" for name in settings)
            parser.error(
                f"{flag}: not a setting of {args.name} (its settings: {allowed or 'none'})"
            )
        options[key], *rest = rest
    try:
        figures = run(**options)
    except RayMissingError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    for key, value in figures.items():
        print(f"{key:40s} {value:.6g}")
    if args.json:
        write_json(args.json, figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
