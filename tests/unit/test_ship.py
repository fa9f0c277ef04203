"""Shipping a pipeline run (tools/ship.py): every file checked against the run's manifest
before anything is copied, then copied where the shipped model's files live."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from perception.files import file_sha256
from tools import ship
from tools.pipeline_recipe import load_recipe


def fake_run(folder: Path) -> Path:
    """A finished run of the default recipe, its files recorded in its manifest."""
    run = folder / "runs" / "r"
    stages: dict[str, dict[str, dict[str, str]]] = {}
    for name in ship.shipped_files(run):
        path = run / name
        path.parent.mkdir(parents=True, exist_ok=True)
        body = {"model": "model.pt", "of": name} if name == "train/model.json" else {"of": name}
        path.write_text(json.dumps(body))
        stage = name.split("/")[0]
        stages.setdefault(stage, {"outputs": {}})["outputs"][f"runs/r/{name}"] = file_sha256(path)
    digest = load_recipe(ship.ROOT / ship.RECIPE).sha256()
    manifest = {"recipe": "x.yaml", "recipe_sha256": digest, "seed_offset": 0, "stages": stages}
    (run / "pipeline-manifest.json").write_text(json.dumps(manifest))
    commands = ["/some/venv/bin/python -m tools.evaluate --policy expert --seed 0"]
    (run / "pipeline.json").write_text(json.dumps({"total_s": 1.0, "commands": commands}))
    return run


def test_a_finished_run_is_copied_where_the_shipped_files_live(tmp_path: Path) -> None:
    run = fake_run(tmp_path)
    root = tmp_path / "repo"
    for target in ship.shipped_files(run).values():
        (root / target).parent.mkdir(parents=True, exist_ok=True)
    written = ship.ship(run, root)
    assert set(written) == {*ship.shipped_files(run).values(), ship.MODELS / "pipeline.json"}
    report = json.loads((root / "reports/eval-expert-novel.episodes.jsonl").read_text())
    assert report == {"of": "eval_expert_novel/report.episodes.jsonl"}
    assert json.loads((root / ship.MODELS / "learned.json").read_text())["model"] == "learned.pt"
    times = json.loads((root / ship.MODELS / "pipeline.json").read_text())
    assert times["commands"] == ["python -m tools.evaluate --policy expert --seed 0"]


@pytest.mark.parametrize("fault", ["changed", "missing", "other recipe"])
def test_a_run_not_as_its_manifest_says_is_refused_before_any_copy(
    tmp_path: Path, fault: str, capsys: pytest.CaptureFixture[str]
) -> None:
    run = fake_run(tmp_path)
    if fault == "changed":
        (run / "pretrain/encoder.pt").write_text("retrained")
    elif fault == "missing":
        (run / "eval_learned_novel/report.episodes.jsonl").unlink()
    else:
        manifest = json.loads((run / "pipeline-manifest.json").read_text())
        other = {**manifest, "recipe_sha256": "0" * 64}
        (run / "pipeline-manifest.json").write_text(json.dumps(other))
    root = tmp_path / "repo"
    with pytest.raises(ship.ShipError):
        ship.ship(run, root)
    assert not root.exists()
    assert ship.main([str(run)]) == 2
    error = capsys.readouterr().err
    assert (
        ("configs/pipeline.yaml" in error and "its recipe: x.yaml" in error)
        if fault == "other recipe"
        else str(run) in error
    )
