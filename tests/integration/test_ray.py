"""The batch commands on a real local Ray (2 CPUs) give what the local process pool gives:
the same data files byte for byte, the same evaluation report, the same view chunks, also
when a flight's worker process is killed mid-flight (the task is retried)."""

from __future__ import annotations

import functools
import json
import os
import signal
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import ray
import torch
from ray import cloudpickle

from flight.types import Observation, Waypoint
from perception import pretrain
from perception.dataset import flight_files
from perception.encoders import CompactEncoder
from tools import datagen, evaluate

ROOT = Path(__file__).resolve().parents[2]
SCENE = str(ROOT / "tests" / "data" / "four_cases.yaml")
EPISODES = 4
WALL_CLOCK_FIELDS = ("elapsed_s", "wall_time_s")  # host time: differs from run to run


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    """A real local Ray with 2 CPUs; this module's functions are sent to its workers by
    value (its workers cannot import a test module)."""
    ray.init(num_cpus=2)
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield
    cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    ray.shutdown()


@pytest.fixture(scope="module")
def encoder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("encoder") / "encoder.pt"
    torch.manual_seed(0)
    torch.save({"encoder": CompactEncoder().state_dict()}, path)
    return path


def generate(out: Path, encoder: Path, ray_address: str | None) -> dict[str, Any]:
    """tests/integration/test_datagen.py's tiny run: two rounds, the second one flown by
    the network trained after the first."""
    return datagen.generate(
        scenes=[SCENE],
        samples_per_scene=12,
        rounds=2,
        views_per_step=1,
        seed=3,
        workers=2,
        out=out,
        encoder=encoder,
        epochs=2,
        batch_episodes=1,
        ray_address=ray_address,
    )


def run_evaluation(path: Path, ray_address: str | None) -> dict[str, Any]:
    return evaluate.evaluate("expert", [SCENE], EPISODES, 0, 2, path, ray_address=ray_address)


def without_wall_clock(report: dict[str, Any]) -> dict[str, Any]:
    """``report`` without the fields that hold host time (:data:`WALL_CLOCK_FIELDS`)."""
    kept = {k: v for k, v in report.items() if k not in WALL_CLOCK_FIELDS}
    kept["episodes_detail"] = [
        {k: v for k, v in row.items() if k not in WALL_CLOCK_FIELDS}
        for row in report["episodes_detail"]
    ]
    return kept


@pytest.fixture(scope="module")
def pool_report(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    path = tmp_path_factory.mktemp("pool-eval") / "e.episodes.jsonl"
    return run_evaluation(path, None)


def test_datagen_on_ray_writes_the_local_pools_files_byte_for_byte(
    local_ray: None, encoder: Path, tmp_path: Path
) -> None:
    pool = generate(tmp_path / "pool", encoder, None)
    on_ray = generate(tmp_path / "ray", encoder, "local")
    pool_files = [p.relative_to(tmp_path / "pool") for p in flight_files(tmp_path / "pool")]
    ray_files = [p.relative_to(tmp_path / "ray") for p in flight_files(tmp_path / "ray")]
    assert {p.parts[0] for p in pool_files} == {"round_0", "round_1"}
    assert ray_files == pool_files
    for name in pool_files:
        assert (tmp_path / "ray" / name).read_bytes() == (tmp_path / "pool" / name).read_bytes()

    def counts(manifest: dict[str, Any]) -> list[dict[str, Any]]:
        return [{k: v for k, v in row.items() if k != "model"} for row in manifest["rounds"]]

    assert counts(on_ray) == counts(pool)


def test_evaluate_on_ray_gives_the_local_pools_report(
    local_ray: None, pool_report: dict[str, Any], tmp_path: Path
) -> None:
    report = run_evaluation(tmp_path / "e.episodes.jsonl", "local")
    assert report["episodes"] == EPISODES
    assert without_wall_clock(report) == without_wall_clock(pool_report)
    assert json.dumps(without_wall_clock(report)) == json.dumps(without_wall_clock(pool_report))


def test_pretrain_views_on_ray_are_the_local_pools_chunk_files(
    local_ray: None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(pretrain, "CHUNK_VIEWS", 2)  # 2 views a chunk: 4 chunks

    def render(out: Path, ray_address: str | None) -> list[Path]:
        return pretrain.render_chunks(out, [SCENE, "room"], 4, 0, 2, 0.5, ray_address)

    pool = render(tmp_path / "pool", None)
    on_ray = render(tmp_path / "ray", "local")
    assert len(pool) == 4 and [p.name for p in on_ray] == [p.name for p in pool]
    assert any("repainted" in p.name for p in pool) and pool[0].parent == tmp_path / "pool/views"
    for ours, theirs in zip(on_ray, pool, strict=True):
        assert ours.read_bytes() == theirs.read_bytes()


class _DyingPolicy:
    """A policy whose process kills itself (SIGKILL) at its second proposal."""

    def __init__(self, policy: Any, marker: Path) -> None:
        self._policy = policy
        self._marker = marker
        self._proposals = 0
        self.name = policy.name
        self.needs_image = policy.needs_image

    def propose(self, observation: Observation) -> Waypoint:
        self._proposals += 1
        if self._proposals == 2:
            self._marker.write_text("killed mid-flight")
            os.kill(os.getpid(), signal.SIGKILL)
        return self._policy.propose(observation)


def _work_dying_once(marker: Path, task: Any) -> Any:
    """tools.evaluate's worker function, except that the first episode to start kills its
    worker process mid-flight (the marker file, created once, tells the later attempts).

    It runs in Ray workers only, where ``evaluate._work`` is the module's own (the test
    replaces it in this process)."""
    try:
        marker.open("x").close()
    except FileExistsError:
        return evaluate._work(task)
    make_policy = evaluate.make_sim_policy
    evaluate.make_sim_policy = lambda *args: _DyingPolicy(make_policy(*args), marker)
    return evaluate._work(task)


def test_a_flight_whose_worker_is_killed_is_retried_and_the_report_is_unchanged(
    local_ray: None,
    pool_report: dict[str, Any],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    marker = tmp_path / "killed"
    monkeypatch.setattr(evaluate, "_work", functools.partial(_work_dying_once, marker))
    report = run_evaluation(tmp_path / "e.episodes.jsonl", "local")
    assert marker.read_text() == "killed mid-flight"
    assert report["episodes"] == EPISODES
    assert without_wall_clock(report) == without_wall_clock(pool_report)


@pytest.mark.parametrize(
    "argv",
    [
        ["tools.datagen", "--out", "data"],
        ["tools.evaluate", "--json", "report.json"],
        ["perception.pretrain", "--out", "views", "--encoder-out", "encoder.pt"],
    ],
)
def test_ray_without_the_cluster_extra_is_one_line_and_exit_2(
    argv: list[str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` fails as if not installed
    command, *flags = argv
    mains = {"tools.datagen": datagen, "tools.evaluate": evaluate, "perception.pretrain": pretrain}
    paths = [str(tmp_path / flag) if not flag.startswith("--") else flag for flag in flags]
    assert mains[command].main([*paths, "--ray", "local"]) == 2
    assert capsys.readouterr().err == (
        'error: --ray needs the cluster extra: pip install -e ".[cluster]"\n'
    )
    assert list(tmp_path.iterdir()) == []
