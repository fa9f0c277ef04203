"""``python -m tools.pipeline --out runs/NAME``: the whole learning pipeline in one command.

Runs the stages of a recipe (``--config``, default ``configs/pipeline.yaml``; the format is
in :mod:`tools.pipeline_recipe`) in order, each as its own command in a subprocess
(``python -m tools.datagen ...``), with its outputs under ``OUT/STAGE/``. After every stage
``OUT/pipeline-manifest.json`` records its command, its inputs and outputs with their
SHA-256, its seconds and when it finished. A stage is skipped when it finished, its
outputs' SHA-256 still match, its inputs' too, and no stage it reads ran in this
invocation; otherwise it runs again and its command resumes from what it left (each
command is resumable), except where its inputs changed since it last started: then its
folder is cleared first, since what is there was made from other inputs. A folder's
SHA-256 is over its files' names and SHA-256, leaving out the ``features/`` cache that
``perception.train`` writes into a data folder and partial files. ``--seed S`` adds S to
every stage's seed; ``--only STAGE ...`` runs those stages alone (the stages they read
must be done); ``--dry-run`` prints the plan and the commands and writes nothing.
``--ray ADDRESS`` goes to the commands that take it. Bad input (the recipe, ``--only``,
an ``--out`` made by another recipe) is one line on stderr and exit code 2, before any
work; a failed stage stops the pipeline with exit code 1. At the end ``OUT/pipeline.json``
holds each finished stage's seconds, their total, the machine and the commands.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import re
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Iterable, Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from flight.atomic_write import is_partial
from flight.cli import ArgumentParser, write_json
from flight.config import ConfigError
from tools.pipeline_recipe import Recipe, Step, load_recipe, resolve

MANIFEST = "pipeline-manifest.json"
SUMMARY = "pipeline.json"
DEFAULT_RECIPE = Path("configs/pipeline.yaml")
FEATURE_CACHE = "features"  # perception.train's cache inside a data folder, not an output
CHUNK_BYTES = 1 << 20
RUN, SKIP, UNSELECTED = "run", "skip", "not selected"


class PipelineError(ValueError):
    """Bad input found before any work (the message names the key, stage or folder)."""


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file, read in chunks."""
    digest = hashlib.sha256()
    with path.open("rb") as source:
        while chunk := source.read(CHUNK_BYTES):
            digest.update(chunk)
    return digest.hexdigest()


def path_sha256(path: Path) -> str | None:
    """A file's SHA-256; for a folder, that of its files' names and SHA-256 (the feature
    cache and partial files left out); None if ``path`` does not exist."""
    if path.is_file():
        return file_sha256(path)
    if not path.is_dir():
        return None
    digest = hashlib.sha256()
    for file in sorted(p for p in path.rglob("*") if p.is_file()):
        relative = file.relative_to(path)
        if relative.parts[0] != FEATURE_CACHE and not is_partial(file):
            digest.update(f"{relative.as_posix()}\0{file_sha256(file)}\n".encode())
    return digest.hexdigest()


class Hashes:
    """Paths' SHA-256, each computed once until :meth:`forget` (a stage rewrote it)."""

    def __init__(self) -> None:
        self._known: dict[Path, str | None] = {}

    def of(self, paths: Iterable[Path]) -> dict[str, str | None]:
        """``{path: SHA-256 or None}`` for ``paths``."""
        for path in paths:
            if path not in self._known:
                self._known[path] = path_sha256(path)
        return {str(path): self._known[path] for path in paths}

    def forget(self, paths: Iterable[Path]) -> None:
        """Hash ``paths`` afresh next time."""
        for path in paths:
            self._known.pop(path, None)


def is_current(step: Step, record: dict[str, Any] | None, hashes: Hashes) -> bool:
    """Whether the stage finished and its outputs and inputs are as it left them."""
    return (
        record is not None
        and record.get("finished") is not None
        and record["outputs"] == hashes.of(step.outputs)
        and record["inputs"] == hashes.of(step.inputs)
    )


def plan(
    steps: Sequence[Step], records: dict[str, Any], hashes: Hashes, only: set[str]
) -> dict[str, str]:
    """Each stage's state: ``run``, ``skip`` or ``not selected`` (outside ``--only``).

    Raises:
        PipelineError: a stage to run reads a stage outside ``--only`` that is not done.
    """
    states: dict[str, str] = {}
    for step in steps:
        if only and step.name not in only:
            states[step.name] = UNSELECTED
        elif any(states[need] == RUN for need in step.needs):
            states[step.name] = RUN
        else:
            states[step.name] = SKIP if is_current(step, records.get(step.name), hashes) else RUN
    _check_unselected_needs(steps, states, records, hashes)
    return states


def _check_unselected_needs(
    steps: Sequence[Step], states: dict[str, str], records: dict[str, Any], hashes: Hashes
) -> None:
    by_name = {step.name: step for step in steps}
    for step in (s for s in steps if states[s.name] == RUN):
        for need in (n for n in step.needs if states[n] == UNSELECTED):
            if not is_current(by_name[need], records.get(need), hashes):
                raise PipelineError(
                    f"--only: stage '{step.name}' reads stage '{need}', which is not done "
                    "(or its files changed): add it to --only"
                )


def takes_flag(module: str, flag: str) -> bool:
    """Whether ``python -m MODULE --help`` lists ``flag``."""
    command = [sys.executable, "-m", module, "--help"]
    shown = subprocess.run(command, capture_output=True, text=True, check=False).stdout
    return re.search(rf"{re.escape(flag)}(?![\w-])", shown) is not None


def check_ray(steps: Sequence[Step], states: dict[str, str]) -> None:
    """Refuse ``--ray`` if a command to run that should take it does not.

    Raises:
        PipelineError: naming the command.
    """
    to_run = [step for step in steps if step.stage.takes_ray and states[step.name] == RUN]
    for module in sorted({step.stage.module for step in to_run}):
        if not takes_flag(module, "--ray"):
            raise PipelineError(f"--ray: python -m {module} takes no --ray flag")


def read_manifest(out: Path, recipe: Recipe, seed_offset: int) -> dict[str, Any]:
    """The run folder's manifest, or a new one for an empty or missing folder.

    Raises:
        PipelineError: ``out`` was made by another recipe, or is no pipeline folder.
    """
    path = out / MANIFEST
    digest = recipe.sha256()
    if path.is_file():
        manifest: dict[str, Any] = json.loads(path.read_text())
        if manifest.get("recipe_sha256") != digest:
            raise PipelineError(
                f"{out} was made by another recipe ({manifest.get('recipe')}, seed offset "
                f"{manifest.get('seed_offset')}): use another --out"
            )
        return manifest
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise PipelineError(f"{out} exists and holds no {MANIFEST}: use another --out")
    return {
        "version": 1,
        "recipe": str(recipe.path),
        "recipe_sha256": digest,
        "seed_offset": seed_offset,
        "stages": {},
    }


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def show(step: Step, count: int, state: str, seconds: float | None = None) -> None:
    """The stage's line of the progress display."""
    tail = "" if seconds is None else f" {seconds:10.1f} s"
    print(
        f"[{step.index + 1:>2}/{count}] {step.name:<24} {step.stage.kind:<8} {state}{tail}",
        flush=True,
    )


def run_step(step: Step, manifest: dict[str, Any], hashes: Hashes, out: Path) -> int:
    """Run (or resume) one stage's command, recording it; its exit code."""
    records = manifest["stages"]
    inputs = hashes.of(step.inputs)
    record = records.get(step.name)
    if record is not None and record["inputs"] != inputs:
        print(f"{step.name}: its inputs changed since it ran: clearing {step.folder}", flush=True)
        shutil.rmtree(step.folder, ignore_errors=True)
        record = None
    earlier_s = 0.0 if record is None else float(record["seconds"])
    record = {
        "kind": step.stage.kind,
        "command": shlex.join(step.argv),
        "inputs": inputs,
        "outputs": {},
        "seconds": earlier_s,
        "started": _now(),
        "finished": None,
    }
    records[step.name] = record
    write_json(out / MANIFEST, manifest)
    step.folder.mkdir(parents=True, exist_ok=True)
    started_s = time.monotonic()
    try:
        code = subprocess.run(step.argv, check=False).returncode
    finally:
        record["seconds"] = round(earlier_s + time.monotonic() - started_s, 1)
        write_json(out / MANIFEST, manifest)
    if code == 0:
        hashes.forget(step.outputs)
        record["outputs"] = hashes.of(step.outputs)
        record["finished"] = _now()
        write_json(out / MANIFEST, manifest)
    return code


def summary(steps: Sequence[Step], records: dict[str, Any]) -> dict[str, Any]:
    """``pipeline.json``: the finished stages' seconds, their total, machine, commands."""
    finished = [s.name for s in steps if (records.get(s.name) or {}).get("finished")]
    stages_s = {name: records[name]["seconds"] for name in finished}
    return {
        "stages_s": stages_s,
        "total_s": round(sum(stages_s.values()), 1),
        "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count()},
        "commands": [records[name]["command"] for name in finished],
    }


def run_all(
    steps: Sequence[Step],
    states: dict[str, str],
    manifest: dict[str, Any],
    hashes: Hashes,
    out: Path,
) -> int:
    """Run the stages to run, show every stage, write the summary; the exit code."""
    started_s = time.monotonic()
    write_json(out / MANIFEST, manifest)
    for step in steps:
        if states[step.name] == SKIP:
            show(step, len(steps), "skipped", manifest["stages"][step.name]["seconds"])
            continue
        if states[step.name] == UNSELECTED:
            show(step, len(steps), UNSELECTED)
            continue
        show(step, len(steps), "running")
        try:
            code = run_step(step, manifest, hashes, out)
        except KeyboardInterrupt:
            print(f"interrupted in {step.name}: run the same command again to resume")
            return 130
        seconds = manifest["stages"][step.name]["seconds"]
        show(step, len(steps), "done" if code == 0 else f"failed (exit {code})", seconds)
        if code != 0:
            return 1
    report = summary(steps, manifest["stages"])
    write_json(out / SUMMARY, report)
    print(
        f"total {report['total_s']:.1f} s over {len(report['stages_s'])} stages "
        f"({time.monotonic() - started_s:.1f} s this run): {out / SUMMARY}"
    )
    return 0


def print_plan(steps: Sequence[Step], states: dict[str, str]) -> None:
    """``--dry-run``: each stage's state and command."""
    for step in steps:
        state = {RUN: "would run", SKIP: "would skip"}.get(states[step.name], UNSELECTED)
        show(step, len(steps), state)
        print(f"    {shlex.join(step.argv)}")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line arguments of ``tools.pipeline``."""
    parser = ArgumentParser(
        prog="python -m tools.pipeline",
        description=__doc__,
    )
    parser.add_argument("--out", type=Path, required=True, help="run folder (runs/NAME)")
    parser.add_argument("--config", type=Path, default=DEFAULT_RECIPE, help="recipe file")
    parser.add_argument("--seed", type=int, default=0, help="added to every stage's seed")
    parser.add_argument("--ray", metavar="ADDRESS", help="passed to the commands that take it")
    parser.add_argument("--only", nargs="+", metavar="STAGE", default=[], help="run these alone")
    parser.add_argument("--dry-run", action="store_true", help="print the plan, run nothing")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run the pipeline; exit 2 on bad input, 1 if a stage failed."""
    args = parse_args(argv)
    try:
        recipe = load_recipe(args.config).with_seed_offset(args.seed)
        steps = resolve(recipe, args.out, args.ray)
        unknown = [name for name in args.only if name not in {s.name for s in steps}]
        if unknown:
            known = ", ".join(step.name for step in steps)
            raise PipelineError(f"--only: no stage '{unknown[0]}' in {args.config} ({known})")
        manifest = read_manifest(args.out, recipe, args.seed)
        hashes = Hashes()
        states = plan(steps, manifest["stages"], hashes, set(args.only))
        if args.ray is not None:
            check_ray(steps, states)
    except (ConfigError, PipelineError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if args.dry_run:
        print_plan(steps, states)
        return 0
    return run_all(steps, states, manifest, hashes, args.out)


if __name__ == "__main__":
    sys.exit(main())
