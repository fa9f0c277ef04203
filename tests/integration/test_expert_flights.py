"""Episodes and the expert in a small scene with one obstacle of each category."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flight.sim_profile import load_sim_profile
from planning.astar import astar
from planning.fields import geodesic_distance
from sim.episode_sampler import CATEGORIES, Episode, classify, sample_episodes
from sim.expert_maps import profile_maps
from sim.scene_files import load_scene
from tools.evaluate import evaluate, fly_episode

ROOT = Path(__file__).resolve().parents[2]
SCENE = str(ROOT / "tests" / "data" / "four_cases.yaml")
REPORT_KEYS = {
    "policy",
    "episodes",
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "ci95",
    "by_category",
    "by_scene",
    "episodes_detail",
}
DETAIL_KEYS = {"scene", "seed", "category", "start", "goal", "success", "collided", "time_s"}


@pytest.fixture(scope="module")
def drawn() -> list[Episode]:
    scene = load_scene(SCENE)
    maps, raw = profile_maps(load_sim_profile(), scene)
    return sample_episodes(scene, maps, raw, 8, seed=3)


def test_flights_in_one_scene_share_its_maps_but_not_their_goal_fields() -> None:
    scene = load_scene(SCENE)
    profile = load_sim_profile()
    first, raw = profile_maps(profile, scene)
    again, raw_again = profile_maps(profile, scene)
    assert first.planning_grid is again.planning_grid and raw is raw_again
    assert first.obstacle_distance is again.obstacle_distance
    assert first.goal_fields is not again.goal_fields
    first.goal_fields.get(first.planning_grid.free_points()[0])
    assert len(first.goal_fields) == 1 and len(again.goal_fields) == 0
    wider_expert = replace(profile.expert, min_clearance_m=0.3, preferred_clearance_m=None)
    wider = replace(profile, expert=wider_expert)
    inflated, _ = profile_maps(wider, scene)
    assert inflated.planning_grid.occupied.sum() > first.planning_grid.occupied.sum()
    assert not first.planning_grid.occupied.flags.writeable


def test_the_same_seed_draws_the_same_episodes(drawn: list[Episode]) -> None:
    scene = load_scene(SCENE)
    maps, raw = profile_maps(load_sim_profile(), scene)
    assert sample_episodes(scene, maps, raw, 8, seed=3) == drawn
    assert sample_episodes(scene, maps, raw, 4, seed=4) != drawn[:4]


def test_every_category_is_drawn_and_holds_for_the_geometry(drawn: list[Episode]) -> None:
    assert Counter(e.category for e in drawn) == dict.fromkeys(CATEGORIES, 2)
    scene = load_scene(SCENE)
    maps, raw = profile_maps(load_sim_profile(), scene)
    for episode in drawn:
        start, goal = np.array(episode.start_m), np.array(episode.goal_m)
        # The geodesic path as the sampler finds it (ties between equal paths matter).
        if episode.category in ("over", "under"):
            path = astar(maps.planning_grid, start, goal)
        else:
            field = geodesic_distance(maps.planning_grid, start)
            path = astar(maps.planning_grid, goal, start, heuristic=field)[::-1]
        assert classify(raw, maps.planning_grid, scene, path) == episode.category
        ends_z = path[[0, -1], 2]
        if episode.category == "over":
            assert path[:, 2].max() > ends_z.max() + 0.25
        if episode.category == "under":
            assert path[:, 2].min() < ends_z.min() - 0.15
        if episode.category == "doorway":
            assert scene.room_of(start) != scene.room_of(goal)


def test_the_coarse_sampler_draws_every_category_on_its_descent_paths() -> None:
    scene = load_scene(SCENE)
    maps, raw = profile_maps(load_sim_profile(), scene)
    coarse = sample_episodes(scene, maps, raw, 8, seed=3, coarse=True)
    assert Counter(e.category for e in coarse) == dict.fromkeys(CATEGORIES, 2)
    assert sample_episodes(scene, maps, raw, 8, seed=3, coarse=True) == coarse
    for episode in coarse:
        start, goal = np.array(episode.start_m), np.array(episode.goal_m)
        assert not maps.planning_grid.is_occupied(np.array([start, goal])).any()
        # The geodesic length against the exact field's, to a few percent.
        exact_m = geodesic_distance(maps.planning_grid, start).sample(goal)[0]
        assert episode.geodesic_m == pytest.approx(exact_m, rel=0.1)


@pytest.mark.parametrize("category", CATEGORIES)
def test_the_expert_flies_each_category(drawn: list[Episode], category: str) -> None:
    episode = next(e for e in drawn if e.category == category)
    record = fly_episode(load_sim_profile(), load_scene(SCENE), episode, "expert")
    assert record["success"], record
    assert record["min_clearance_m"] > 0.05


def test_evaluate_writes_the_table_as_json(tmp_path: Path) -> None:
    out = tmp_path / "report.json"
    command = [
        sys.executable,
        "-m",
        "tools.evaluate",
        "--policy",
        "expert",
        "--scenes",
        SCENE,
        "--episodes",
        "4",
        "--seed",
        "3",
        "--workers",
        "2",
        "--json",
        str(out),
    ]
    completed = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr
    report = json.loads(out.read_text())
    assert set(report) >= REPORT_KEYS
    assert report["episodes"] == 4 and report["success_rate"] == 1.0
    assert report["ci95"][0] < 1.0 <= report["ci95"][1]
    assert set(report["by_category"]) == set(CATEGORIES)
    assert all(set(row) >= DETAIL_KEYS for row in report["episodes_detail"])
    assert "success%" in completed.stdout
    rerun = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0  # resumes: every episode is already in the results file
    assert "resuming" not in completed.stderr and "resuming: 4 of 4 episodes" in rerun.stderr
    assert json.loads(out.read_text())["episodes_detail"] == report["episodes_detail"]


def test_an_edited_scene_is_flown_again_not_resumed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("CF_NAV_CACHE", str(tmp_path / "cache"))
    scene = tmp_path / "four_cases.yaml"
    scene.write_text(Path(SCENE).read_text())
    results = tmp_path / "report.episodes.jsonl"
    evaluate("expert", [str(scene)], 2, 3, 1, results)
    evaluate("expert", [str(scene)], 2, 3, 1, results)
    assert "resuming: 2 of 2 episodes" in capsys.readouterr().err
    scene.write_text(scene.read_text().replace("name: four_cases", "name: four_cases_edited"))
    evaluate("expert", [str(scene)], 2, 3, 1, results)
    assert "resuming" not in capsys.readouterr().err
    keys = [json.loads(line)["scene_sha256"] for line in results.read_text().splitlines()]
    assert len(keys) == 4 and len(set(keys)) == 2  # the old records kept, not reused


def test_episodes_flown_through_another_camera_model_are_flown_again(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("CF_NAV_CACHE", str(tmp_path / "cache"))
    results = tmp_path / "report.episodes.jsonl"
    ideal = evaluate("expert", [SCENE], 1, 3, 1, results)
    deck = evaluate("expert", [SCENE], 1, 3, 1, results, camera_model="aideck-mono")
    assert "resuming" not in capsys.readouterr().err
    assert (ideal["camera_model"], deck["camera_model"]) == ("ideal", "aideck-mono")
    evaluate("expert", [SCENE], 1, 3, 1, results, camera_model="aideck-mono")
    assert "resuming: 1 of 1 episodes" in capsys.readouterr().err
    rows = [json.loads(line) for line in results.read_text().splitlines()]
    assert [row["camera_model"] for row in rows] == ["ideal", "aideck-mono"]
