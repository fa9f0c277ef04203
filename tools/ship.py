"""``python -m tools.ship RUN``: make a finished run of the default recipe the shipped model.

RUN is the ``--out`` folder of ``python -m tools.pipeline`` with ``configs/pipeline.yaml``'s
stages (its manifest's ``recipe_sha256``, whatever the recipe file was called).
Every file taken must be as the run's manifest recorded it (SHA-256); then it is copied:

============================================  ==========================================
from RUN                                      to
============================================  ==========================================
``train/model.{pt,json,csv,png}``             ``perception/models/learned.*``
``pretrain/encoder.{pt,csv,png}``             ``perception/models/encoder-compact.*``
``eval_learned_train/report.*``               ``perception/models/eval-learned-train.*``
``eval_learned_novel/report.*``               ``perception/models/eval-learned-novel.*``
``eval_expert_train/report.*``                ``perception/models/eval-expert-train.*``
``eval_expert_novel/report.*``                ``reports/eval-expert-novel.*``
``table1/table1.json``                        ``perception/models/table1.json``
``pipeline.json``                             ``perception/models/pipeline.json``
============================================  ==========================================

(``report.*``: ``report.json`` and ``report.episodes.jsonl``.) The model card names its
new file, and ``pipeline.json``'s commands name the interpreter ``python``. A missing or
changed file is refused in one line, before anything is copied (exit code 2).
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

from flight.cli import ArgumentParser, write_json
from perception.files import file_sha256
from tools.pipeline_recipe import load_recipe

ROOT = Path(__file__).resolve().parent.parent
RECIPE = "configs/pipeline.yaml"
MODELS = Path("perception/models")
EVALUATIONS = {
    "eval_learned_train": MODELS / "eval-learned-train",
    "eval_learned_novel": MODELS / "eval-learned-novel",
    "eval_expert_train": MODELS / "eval-expert-train",
    "eval_expert_novel": Path("reports/eval-expert-novel"),
}


class ShipError(ValueError):
    """The run cannot be shipped; the message names the file."""


def shipped_files(run: Path) -> dict[str, Path]:
    """What is copied: each stage output (``STAGE/FILE``) and where it goes, relative to
    the repository root."""
    files = {f"train/model.{s}": MODELS / f"learned.{s}" for s in ("pt", "json", "csv", "png")}
    files |= {
        f"pretrain/encoder.{s}": MODELS / f"encoder-compact.{s}" for s in ("pt", "csv", "png")
    }
    for stage, target in EVALUATIONS.items():
        files[f"{stage}/report.json"] = target.with_suffix(".json")
        files[f"{stage}/report.episodes.jsonl"] = target.with_suffix(".episodes.jsonl")
    files["table1/table1.json"] = MODELS / "table1.json"
    return files


def check_run(run: Path) -> None:
    """Check that every file to ship is there and as the run's manifest records it.

    Raises:
        ShipError: not a run of the default recipe, or a file missing or changed.
    """
    manifest_path = run / "pipeline-manifest.json"
    if not manifest_path.is_file() or not (run / "pipeline.json").is_file():
        raise ShipError(f"{run} is not a finished pipeline run (no pipeline.json)")
    manifest = json.loads(manifest_path.read_text())
    digest = load_recipe(ROOT / RECIPE).sha256()
    if manifest.get("recipe_sha256") != digest or manifest.get("seed_offset"):
        raise ShipError(
            f"{run} was not made by the stages of {RECIPE} with their own seeds "
            f"(its recipe: {manifest.get('recipe')}, seed offset {manifest.get('seed_offset')})"
        )
    for name in shipped_files(run):
        stage, _, file = name.partition("/")
        recorded = manifest["stages"].get(stage, {}).get("outputs", {})
        sha = next((v for k, v in recorded.items() if k.endswith(f"{stage}/{file}")), None)
        if not (run / name).is_file() or sha != file_sha256(run / name):
            raise ShipError(f"{run / name} is missing or not what the manifest records")


def ship(run: Path, root: Path = ROOT) -> list[Path]:
    """Copy the run's model, encoder, reports and times into ``root``; the files written.

    Raises:
        ShipError: see :func:`check_run`.
    """
    check_run(run)
    written = []
    for name, target in shipped_files(run).items():
        shutil.copyfile(run / name, root / target)
        written.append(target)
    card = root / MODELS / "learned.json"
    write_json(card, {**json.loads(card.read_text()), "model": "learned.pt"})
    times = json.loads((run / "pipeline.json").read_text())
    times["commands"] = [" ".join(["python", *c.split(" ")[1:]]) for c in times["commands"]]
    write_json(root / MODELS / "pipeline.json", times)
    return [*written, MODELS / "pipeline.json"]


def main(argv: list[str] | None = None) -> int:
    """Ship the run; exit 2 if it cannot be."""
    parser = ArgumentParser(prog="python -m tools.ship", description=__doc__)
    parser.add_argument("run", type=Path, help="the --out folder of a finished tools.pipeline")
    args = parser.parse_args(argv)
    try:
        written = ship(args.run)
    except ShipError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print("\n".join(str(path) for path in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
