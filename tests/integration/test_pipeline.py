"""The learning pipeline in one command (``tools.pipeline``): a tiny recipe end to end,
skipping what is done, rerunning what a deleted output needs, refusing bad input before
any work, and the shipped recipe's commands against ``perception/models/pipeline.json``."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from sim.scene_files import SCENE_SETS
from tools import pipeline
from tools.pipeline_recipe import DatagenStage, load_recipe, resolve

ROOT = Path(__file__).resolve().parents[2]
RECIPE = "tests/data/pipeline_tiny.yaml"  # relative to ROOT, where its paths are
STAGES = ["scenes", "pretrain", "data", "train", "eval_learned", "eval_expert", "table"]
LINE = re.compile(r"^\[\s*\d+/\d+\] (\S+)\s+\S+\s+(.+?)(?:\s+[\d.]+ s)?$")
SHIPPED = json.loads((ROOT / "perception" / "models" / "pipeline.json").read_text())
SHIPPED_RUN = "runs/p6"  # the --out of the run that made the shipped model


def run_pipeline(out: Path, *flags: str) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, "-m", "tools.pipeline", "--out", str(out), "--config", RECIPE]
    return subprocess.run([*command, *flags], cwd=ROOT, capture_output=True, text=True, check=False)


def states(stdout: str) -> dict[str, str]:
    """Each stage's last state on the progress display."""
    found = {}
    for line in stdout.splitlines():
        match = LINE.match(line)
        if match:
            found[match[1]] = match[2]
    return found


def manifest(out: Path) -> dict[str, Any]:
    return json.loads((out / pipeline.MANIFEST).read_text())


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def first_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("pipeline") / "tiny"
    completed = run_pipeline(out)
    assert completed.returncode == 0, completed.stdout[-3000:] + completed.stderr[-3000:]
    return out, completed.stdout


def test_the_first_run_runs_every_stage_and_records_commands_hashes_and_seconds(
    first_run: tuple[Path, str],
) -> None:
    out, stdout = first_run
    assert states(stdout) == dict.fromkeys(STAGES, "done")
    records = manifest(out)["stages"]
    assert list(records) == STAGES
    modules = ["make_scenes", "pretrain", "datagen", "train", "evaluate", "evaluate", "table1"]
    for (name, record), module in zip(records.items(), modules, strict=True):
        assert re.match(rf"{re.escape(sys.executable)} -m \w+\.{module} ", record["command"])
        assert record["seconds"] > 0 and record["finished"] is not None, name
        assert record["outputs"] and all(Path(p).exists() for p in record["outputs"]), name
        for path, digest in record["outputs"].items():
            assert Path(path).is_dir() or digest == sha256(Path(path)), path
    train = records["train"]
    assert f"--data {out / 'data'} --encoder {out / 'pretrain' / 'encoder.pt'}" in train["command"]
    assert train["inputs"][str(out / "data")] == records["data"]["outputs"][str(out / "data")]
    model = out / "train" / "model.pt"
    assert records["eval_learned"]["inputs"][str(model)] == sha256(model)
    assert records["eval_expert"]["inputs"]["configs/sim.yaml"] == sha256(ROOT / "configs/sim.yaml")
    summary = json.loads((out / pipeline.SUMMARY).read_text())
    assert summary["stages_s"] == {name: records[name]["seconds"] for name in STAGES}
    assert summary["total_s"] == pytest.approx(sum(summary["stages_s"].values()), abs=0.05)
    assert summary["machine"]["cpu_count"] == os.cpu_count() and summary["machine"]["platform"]
    assert summary["commands"] == [records[name]["command"] for name in STAGES]
    assert f"total {summary['total_s']:.1f} s" in stdout


def test_a_recorded_command_reruns_by_hand_to_the_same_output(first_run: tuple[Path, str]) -> None:
    out, _ = first_run
    record = manifest(out)["stages"]["table"]
    rerun = subprocess.run(shlex.split(record["command"]), cwd=ROOT, capture_output=True)
    assert rerun.returncode == 0
    table = out / "table" / "table1.json"
    assert record["outputs"] == {str(table): sha256(table)}


def test_a_second_run_skips_every_stage_and_rewrites_no_output(first_run: tuple[Path, str]) -> None:
    out, _ = first_run
    before = manifest(out)["stages"]
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    stamps.pop(out / pipeline.MANIFEST)
    stamps.pop(out / pipeline.SUMMARY)
    completed = run_pipeline(out)
    assert completed.returncode == 0
    assert states(completed.stdout) == dict.fromkeys(STAGES, "skipped")
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    assert manifest(out)["stages"] == before


def test_a_deleted_output_reruns_its_stage_and_the_stages_that_read_it(
    first_run: tuple[Path, str],
) -> None:
    out, _ = first_run
    before = manifest(out)["stages"]
    model = out / "train" / "model.pt"
    model.unlink()
    completed = run_pipeline(out)
    assert completed.returncode == 0, completed.stderr[-3000:]
    rerun = {"train", "eval_learned", "table"}
    assert states(completed.stdout) == {
        name: "done" if name in rerun else "skipped" for name in STAGES
    }
    after = manifest(out)["stages"]
    assert after["train"]["outputs"][str(model)] == sha256(model)
    assert after["eval_learned"]["inputs"][str(model)] == sha256(model)
    assert after["eval_expert"] == before["eval_expert"]
    # The learned evaluation's inputs changed, so it was cleared and flew the new model.
    episodes = (out / "eval_learned" / "report.episodes.jsonl").read_text().splitlines()
    assert {json.loads(line)["model_sha256"] for line in episodes} == {sha256(model)}


def test_only_runs_the_named_stages(first_run: tuple[Path, str]) -> None:
    out, _ = first_run
    (out / "eval_expert" / "report.json").unlink()
    completed = run_pipeline(out, "--only", "eval_expert", "table")
    assert completed.returncode == 0, completed.stderr[-3000:]
    selected = {"eval_expert": "done", "table": "done"}
    assert states(completed.stdout) == {n: selected.get(n, "not selected") for n in STAGES}
    assert (out / "eval_expert" / "report.json").is_file()


def test_the_recipe_loads_into_frozen_dataclasses() -> None:
    recipe = load_recipe(ROOT / RECIPE)
    assert [stage.name for stage in recipe.stages] == STAGES
    data = recipe.stages[2]
    assert isinstance(data, DatagenStage) and data.scenes == ("tests/data/four_cases.yaml",)
    with pytest.raises(dataclasses.FrozenInstanceError):
        data.samples = 1
    assert recipe.with_seed_offset(2).stages[2] == dataclasses.replace(data, seed=5)
    assert recipe.with_seed_offset(2).sha256() != recipe.sha256()


@pytest.mark.parametrize(
    ("camera", "flags"),
    [
        ("aideck-mono", ["aideck-mono"]),
        (["ideal", "aideck-color-half"], ["ideal", "aideck-color-half"]),
    ],
)
def test_a_data_stage_takes_one_camera_model_or_several(
    tmp_path: Path, camera: object, flags: list[str]
) -> None:
    (step,) = [
        step
        for step in resolve(load_recipe(_edited(tmp_path, 2, camera=camera)), tmp_path / "run")
        if step.name == "data"
    ]
    at = step.argv.index("--camera")
    assert list(step.argv[at + 1 : at + 1 + len(flags)]) == flags
    assert step.argv[at + 1 + len(flags)].startswith("--")


def _edited(tmp_path: Path, index: int, **changes: object) -> Path:
    recipe = yaml.safe_load((ROOT / RECIPE).read_text())
    recipe["stages"][index].update(changes)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(recipe, sort_keys=False))
    return path


@pytest.mark.parametrize(
    ("index", "changes", "expected"),
    [
        (1, {"kind": "pretrian"}, ["'stages.pretrain.kind'", "unknown stage kind 'pretrian'"]),
        (2, {"sample": 12}, ["unknown key 'stages.data.sample'", "allowed:", "samples"]),
        (3, {"data": ["dta"]}, ["'stages.train.data'", "'dta' is no stage of the recipe"]),
        (3, {"data": ["eval_expert"]}, ["'stages.train.data'", "a stage of kind evaluate"]),
        (2, {"network": "train"}, ["'stages.data.network'", "stage 'train' comes later"]),
        (0, {"extra": [2, 1]}, ["'stages.scenes'", "4 <= FIRST <= LAST"]),
    ],
)
def test_a_bad_recipe_is_refused_naming_the_key_before_any_work(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    index: int,
    changes: dict[str, object],
    expected: list[str],
) -> None:
    monkeypatch.chdir(ROOT)
    bad = _edited(tmp_path, index, **changes)
    out = tmp_path / "run"
    assert pipeline.main(["--out", str(out), "--config", str(bad)]) == 2
    error = capsys.readouterr().err.strip()
    assert "\n" not in error and str(bad) in error
    assert all(fragment in error for fragment in expected), error
    assert not out.exists()


def test_only_naming_an_unknown_stage_or_one_whose_input_is_missing_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(ROOT)
    out = tmp_path / "run"
    assert pipeline.main(["--out", str(out), "--config", RECIPE, "--only", "trian"]) == 2
    assert "--only: no stage 'trian'" in capsys.readouterr().err
    assert pipeline.main(["--out", str(out), "--config", RECIPE, "--only", "train"]) == 2
    assert "stage 'train' reads stage 'data', which is not done" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("change", ["seed", "recipe", "no manifest"])
def test_an_output_folder_of_another_recipe_is_refused(
    first_run: tuple[Path, str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    change: str,
) -> None:
    monkeypatch.chdir(ROOT)
    out, _ = first_run
    arguments = ["--out", str(out), "--config", RECIPE]
    if change == "seed":
        arguments += ["--seed", "1"]
    elif change == "recipe":
        arguments[3] = str(_edited(tmp_path, 5, episodes=3))
    else:
        out = tmp_path / "other"
        out.mkdir()
        (out / "notes.txt").write_text("not a pipeline's")
        arguments[1] = str(out)
    before = {p: p.read_bytes() for p in out.glob("*") if p.is_file()}
    assert pipeline.main(arguments) == 2
    error = capsys.readouterr().err
    assert str(out) in error
    assert ("another recipe" if change != "no manifest" else "holds no") in error
    assert {p: p.read_bytes() for p in out.glob("*") if p.is_file()} == before


def parsed(argv: list[str]) -> tuple[str, dict[str, list[str]], list[str]]:
    """A command's module, its flags' values and its positional arguments."""
    module, flags, positional, flag = argv[argv.index("-m") + 1], {}, [], None
    for word in argv[argv.index("-m") + 2 :]:
        if word.startswith("--"):
            flag = word
            flags[flag] = []
        elif flag is None:
            positional.append(word)
        else:
            flags[flag].append(word)
    return module, flags, positional


@pytest.mark.parametrize("seed_offset", [0, 3])
def test_the_shipped_recipe_gives_pipeline_json_commands(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    seed_offset: int,
) -> None:
    monkeypatch.chdir(ROOT)
    out = tmp_path / "shipped"
    assert pipeline.main(["--out", str(out), "--dry-run", "--seed", str(seed_offset)]) == 0
    printed = capsys.readouterr().out
    ours = [shlex.split(line) for line in printed.splitlines() if line.startswith("    ")]
    assert set(states(printed).values()) == {"would run"}
    assert not out.exists()
    assert len(ours) == len(SHIPPED["commands"]) == 20
    for argv, shipped_text in zip(ours, SHIPPED["commands"], strict=True):
        wanted = [word.replace(SHIPPED_RUN, str(out)) for word in shlex.split(shipped_text)]
        if "--seed" in wanted:
            at = wanted.index("--seed") + 1
            wanted[at] = str(int(wanted[at]) + seed_offset)
        assert argv[1:] == wanted[1:]  # the interpreter aside, word for word


@pytest.mark.parametrize("supported", [True, False])
def test_ray_goes_to_the_commands_that_take_it_or_is_refused(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    supported: bool,
) -> None:
    monkeypatch.chdir(ROOT)
    asked: list[str] = []

    def takes_flag(module: str, flag: str) -> bool:
        asked.append(module)
        return supported and flag == "--ray"

    monkeypatch.setattr(pipeline, "takes_flag", takes_flag)
    arguments = ["--out", str(tmp_path / "run"), "--dry-run", "--ray", "head:6379"]
    if not supported:
        assert pipeline.main(arguments) == 2
        assert "--ray: python -m perception.pretrain takes no --ray flag" in capsys.readouterr().err
        return
    assert pipeline.main(arguments) == 0
    assert sorted(asked) == ["perception.pretrain", "tools.datagen", "tools.evaluate"]
    for line in capsys.readouterr().out.splitlines():
        if line.startswith("    "):
            module = parsed(shlex.split(line))[0]
            takes = module in asked
            assert line.endswith(" --ray head:6379") == takes, line


def test_takes_flag_reads_the_command_help() -> None:
    assert pipeline.takes_flag("tools.table1", "--json")
    assert not pipeline.takes_flag("tools.table1", "--ray")
    assert not pipeline.takes_flag("tools.table1", "--js")


HELD_OUT_SETS = {"novel", "wild", "lab", *SCENE_SETS["novel"], *SCENE_SETS["wild"]}


@pytest.mark.parametrize("recipe", sorted((ROOT / "configs").glob("pipeline*.yaml")), ids=str)
def test_no_recipe_trains_on_a_scene_it_judges_the_model_on(
    recipe: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Held-out sets and the generated scenes an evaluation flies never reach a stage that
    pretrains, makes data or trains; the recipe resolves to its commands."""
    monkeypatch.chdir(ROOT)
    stages = load_recipe(recipe).stages
    training = {
        name for stage in stages if stage.kind in ("pretrain", "datagen") for name in stage.scenes
    }
    judged = {name for stage in stages if stage.kind == "evaluate" for name in stage.scenes}
    generated = {stage.name for stage in stages if stage.kind == "scenes"}
    assert not training & HELD_OUT_SETS
    assert not training & judged & generated
    assert pipeline.main(["--out", "runs/never-made", "--config", str(recipe), "--dry-run"]) == 0
    assert "would run" in capsys.readouterr().out
