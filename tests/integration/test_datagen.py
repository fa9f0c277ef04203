"""DAgger data generation end to end in a small scene: rounds, labels, models, resuming,
and labelling a folder again offline (``tools.relabel``)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
import torch

from flight.sim_profile import DEFAULT_PROFILE
from perception.dataset import (
    EXTRA_VIEW,
    FLOWN_BY_EXPERT,
    FLOWN_BY_NETWORK,
    flight_files,
    read_flight,
    read_manifest,
    write_flight,
)
from perception.encoders import CompactEncoder
from perception.model import load_model
from tools import relabel
from tools.datagen import alpha, generate, main

ROOT = Path(__file__).resolve().parents[2]
SCENE = str(ROOT / "tests" / "data" / "four_cases.yaml")


def run(out: Path, encoder: Path, **overrides: object) -> dict[str, object]:
    settings: dict[str, object] = {
        "scenes": [SCENE],
        "samples_per_scene": 12,
        "rounds": 2,
        "views_per_step": 1,
        "seed": 3,
        "workers": 1,
        "out": out,
        "encoder": encoder,
        "epochs": 2,
        "batch_episodes": 1,
        **overrides,
    }
    return generate(**settings)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def generated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict[str, object]]:
    root = tmp_path_factory.mktemp("datagen")
    encoder = root / "encoder.pt"
    torch.manual_seed(0)
    torch.save({"encoder": CompactEncoder().state_dict()}, encoder)
    out = root / "data"
    return out, encoder, run(out, encoder)


def test_alpha_decays_from_one_to_zero_over_the_rounds() -> None:
    assert [alpha(r, 4) for r in range(4)] == pytest.approx([1.0, 2 / 3, 1 / 3, 0.0])
    assert alpha(0, 1) == 1.0


def test_rounds_are_flown_by_the_mixture_and_labelled_by_the_expert(
    generated: tuple[Path, Path, dict[str, object]],
) -> None:
    out, _, manifest = generated
    rounds = manifest["rounds"]
    assert isinstance(rounds, list) and [r["round"] for r in rounds] == [0, 1]
    for round_index, allowed in (
        (0, {FLOWN_BY_EXPERT, EXTRA_VIEW}),
        (1, {FLOWN_BY_NETWORK, EXTRA_VIEW}),
    ):
        files = sorted((out / f"round_{round_index}").glob("*/*.npz"))
        flights = [read_flight(path) for path in files]
        assert sum(len(f["step"]) for f in flights) >= 6  # the round's share of 12 samples
        by = np.concatenate([f["flown_by"] for f in flights])
        assert (
            set(by.tolist()) <= allowed and FLOWN_BY_EXPERT not in by.tolist()
        ) or round_index == 0
        assert (by == EXTRA_VIEW).any() and (by != EXTRA_VIEW).any()
        for flight in flights:
            assert flight["image"].shape[1:] == (128, 128, 3) and flight["image"].dtype == np.uint8
            assert np.isfinite(flight["expert_waypoint"]).all()
            assert flight["round"] == round_index and flight["scene"] == "four_cases"
            assert np.linalg.norm(flight["expert_waypoint"][:, :3], axis=1).max() < 2.0
        assert (out / "models" / f"round_{round_index}.pt").exists()
    assert rounds[1]["flown_by_network"] > 0
    model = load_model(out / "models" / "round_1.pt")
    assert model.metadata["data"]["flights"] == len(flight_files(out))


def test_a_finished_run_is_not_redone_and_other_settings_are_refused(
    generated: tuple[Path, Path, dict[str, object]],
) -> None:
    out, encoder, manifest = generated
    stamps = {path: path.stat().st_mtime_ns for path in flight_files(out)}
    again = run(out, encoder)
    assert {path: path.stat().st_mtime_ns for path in flight_files(out)} == stamps
    assert again["rounds"] == manifest["rounds"]
    with pytest.raises(ValueError, match="other settings"):
        run(out, encoder, views_per_step=0)


def test_an_interrupted_round_resumes_with_the_same_flights(
    generated: tuple[Path, Path, dict[str, object]], tmp_path: Path
) -> None:
    out, encoder, _ = generated
    copy = tmp_path / "data"
    shutil.copytree(out, copy)
    round_1 = sorted((copy / "round_1").glob("*/*.npz"))
    originals = {path.name: read_flight(path) for path in round_1}
    for path in round_1:
        path.unlink()
    (copy / "models" / "round_1.pt").unlink()
    manifest = read_manifest(copy)
    manifest["rounds"] = manifest["rounds"][:1]
    run(copy, encoder)
    for path in sorted((copy / "round_1").glob("*/*.npz")):
        redone = read_flight(path)
        assert np.array_equal(redone["expert_waypoint"], originals[path.name]["expert_waypoint"])
        assert np.array_equal(redone["image"], originals[path.name]["image"])


def test_on_policy_rounds_extend_a_finished_run(
    generated: tuple[Path, Path, dict[str, object]], tmp_path: Path
) -> None:
    out, encoder, manifest = generated
    copy = tmp_path / "data"
    shutil.copytree(out, copy)
    before = set(flight_files(copy))
    extended = run(copy, encoder, on_policy_rounds=1)
    rounds = extended["rounds"]
    assert isinstance(rounds, list) and [r["round"] for r in rounds] == [0, 1, 2]

    def counts(row: dict) -> dict:
        return {key: value for key, value in row.items() if key != "model"}  # paths differ

    assert [counts(r) for r in rounds[:2]] == [counts(r) for r in manifest["rounds"]]
    assert rounds[2]["alpha"] == 0.0
    assert rounds[2]["flown_by_network"] > 0 and rounds[2]["samples"] >= 6
    assert before < set(flight_files(copy))  # the old flights kept, new ones added
    assert (copy / "models" / "round_2.pt").exists()
    assert alpha(2, 2) == 0.0 and alpha(5, 2) == 0.0


def test_without_a_final_model_the_last_round_trains_none_until_a_round_needs_it(
    generated: tuple[Path, Path, dict[str, object]], tmp_path: Path
) -> None:
    out, encoder, _ = generated
    copy = tmp_path / "data"
    shutil.copytree(out, copy)
    (copy / "models" / "round_1.pt").unlink()
    again = run(copy, encoder, final_model=False)
    rounds = again["rounds"]
    assert isinstance(rounds, list) and "model" not in rounds[1]
    assert not (copy / "models" / "round_1.pt").exists()
    assert (copy / "models" / "round_0.pt").exists()  # round 1 flew it
    extended = run(copy, encoder, on_policy_rounds=1, final_model=False)
    assert isinstance(extended["rounds"], list) and len(extended["rounds"]) == 3
    assert (copy / "models" / "round_1.pt").exists()  # round 2 needed it
    assert not (copy / "models" / "round_2.pt").exists()


def test_a_folder_made_in_a_scene_since_edited_does_not_resume(tmp_path: Path) -> None:
    scene = tmp_path / "four_cases.yaml"
    scene.write_text(Path(SCENE).read_text())
    out, encoder = tmp_path / "data", tmp_path / "encoder.pt"
    torch.save({"encoder": CompactEncoder().state_dict()}, encoder)
    run(out, encoder, scenes=[str(scene)], rounds=1, final_model=False)
    settings = read_manifest(out)["settings"]
    assert list(settings["scenes_sha256"]) == [str(scene)]
    scene.write_text(scene.read_text().replace("name: four_cases", "name: four_cases_2"))
    with pytest.raises(ValueError, match="other settings"):
        run(out, encoder, scenes=[str(scene)], rounds=1, final_model=False)


@pytest.mark.parametrize("network_alpha", [0.0, 0.5])
def test_a_given_network_flies_every_round_with_the_expert_at_its_alpha_and_none_is_trained(
    generated: tuple[Path, Path, dict[str, object]], tmp_path: Path, network_alpha: float
) -> None:
    out, encoder, _ = generated
    network = out / "models" / "round_1.pt"
    fresh = tmp_path / "iteration"
    manifest = run(fresh, encoder, rounds=1, network=network, network_alpha=network_alpha)
    (row,) = manifest["rounds"]  # type: ignore[misc]
    assert row["alpha"] == network_alpha and row["model"] == str(network)
    assert row["flown_by_network"] > 0 and row["samples"] >= 12
    by = np.concatenate([read_flight(path)["flown_by"] for path in flight_files(fresh)])
    assert (FLOWN_BY_EXPERT in by.tolist()) == (network_alpha > 0)
    assert not (fresh / "models").exists()
    settings = manifest["settings"]
    assert isinstance(settings, dict) and settings["network"] == str(network)
    assert settings.get("network_alpha") == (network_alpha or None)  # recorded only when set
    with pytest.raises(ValueError, match="other settings"):
        run(fresh, encoder, rounds=1, network=out / "models" / "round_0.pt")


def test_several_camera_models_are_drawn_per_flight_and_recorded(
    generated: tuple[Path, Path, dict[str, object]], tmp_path: Path
) -> None:
    _, encoder, _ = generated
    cameras = ["ideal", "aideck-mono-half"]
    manifest = run(tmp_path / "data", encoder, rounds=1, samples_per_scene=40, camera_model=cameras)
    assert manifest["settings"]["camera_model"] == cameras  # type: ignore[index]
    drawn = set()
    for path in flight_files(tmp_path / "data"):
        flight = read_flight(path)
        images = flight["image"]
        grey = bool((images[..., 0] == images[..., 2]).all())
        assert grey == (flight["camera_model"] == "aideck-mono-half")
        drawn.add(flight["camera_model"])
    assert drawn == set(cameras)  # both drawn among the flights


@pytest.mark.parametrize(
    ("flags", "named"),
    [
        (["--samples", "0"], "--samples"),
        (["--views-per-step", "-1"], "--views-per-step"),
        (["--repaint", "1.5"], "--repaint"),
        (["--repaint-kinds", "checker", "bricks"], "--repaint-kinds"),  # held out
        (["--network", "no-such-model.pt"], "--network no-such-model.pt"),
        (["--network-alpha", "0.5"], "--network-alpha needs --network"),
        (["--network-alpha", "2"], "--network-alpha"),
        (["--scenes", "no_such_scene"], "no_such_scene"),
    ],
)
def test_bad_flags_are_named_and_nothing_is_written(
    flags: list[str], named: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        code = main(["--out", str(tmp_path / "data"), *flags])
    except SystemExit as parser_exit:  # argparse's one-line error
        code = parser_exit.code
    assert code == 2
    assert named in capsys.readouterr().err
    assert not (tmp_path / "data").exists()


def test_relabelling_with_the_recording_expert_gives_back_every_label(
    generated: tuple[Path, Path, dict[str, object]], tmp_path: Path
) -> None:
    out, _, _ = generated
    copy = tmp_path / "same"
    assert relabel.main(["--data", str(out), "--out", str(copy), "--workers", "1"]) == 0
    assert [p.relative_to(copy) for p in flight_files(copy)] == [
        p.relative_to(out) for p in flight_files(out)
    ]
    for path in flight_files(out):
        original, again = read_flight(path), read_flight(copy / path.relative_to(out))
        assert set(again) == set(original)
        for key, value in original.items():
            if key == "expert_waypoint":
                np.testing.assert_allclose(again[key], value, atol=1e-5)
            else:
                assert np.array_equal(again[key], value), key
    cached = sorted((out / "features").rglob("*.npy"))
    assert cached  # the rounds' trainings cached features
    for path in cached:
        assert (copy / path.relative_to(out)).samefile(path)  # the same images' features
    stamps = {path: path.stat().st_mtime_ns for path in flight_files(copy)}
    assert relabel.relabel(out, copy, DEFAULT_PROFILE, workers=1) == 0  # resumed: all done
    assert {path: path.stat().st_mtime_ns for path in flight_files(copy)} == stamps


def test_another_expert_changes_the_labels_and_nothing_else(
    generated: tuple[Path, Path, dict[str, object]], tmp_path: Path
) -> None:
    out, _, _ = generated
    profile = tmp_path / "near.yaml"
    text = DEFAULT_PROFILE.read_text()
    for line in ("  lookahead_m: [0.5, 0.9, 1.3]", "  sample_spread_m: 0.25"):
        assert line in text
    text = text.replace("  lookahead_m: [0.5, 0.9, 1.3]", "  lookahead_m: [0.3]")
    profile.write_text(text.replace("  sample_spread_m: 0.25", "  sample_spread_m: 0.05"))
    near = tmp_path / "near"
    assert relabel.relabel(out, near, profile, workers=1) == len(flight_files(out))
    recorded_m, near_m = [], []
    for path in flight_files(out):
        original, again = read_flight(path), read_flight(near / path.relative_to(out))
        assert np.array_equal(again["image"], original["image"])
        assert np.array_equal(again["goal_heading_m"], original["goal_heading_m"])
        recorded_m.append(np.linalg.norm(original["expert_waypoint"][:, :3], axis=1))
        near_m.append(np.linalg.norm(again["expert_waypoint"][:, :3], axis=1))
    recorded, nearer = np.concatenate(recorded_m), np.concatenate(near_m)
    moving = (recorded > 0.1) & (nearer > 0.1)  # not braking or turning on the spot
    assert moving.sum() >= 10
    assert np.median(nearer[moving]) < np.median(recorded[moving]) - 0.4
    assert read_manifest(near)["relabelled"] == {"from": str(out), "config": str(profile)}


def test_flights_without_a_recorded_state_are_refused_by_name(
    generated: tuple[Path, Path, dict[str, object]],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    out, _, _ = generated
    old = tmp_path / "old"
    path = flight_files(out)[0]
    flight = read_flight(path)
    arrays = {k: v for k, v in flight.items() if isinstance(v, np.ndarray)}
    meta = {k: v for k, v in flight.items() if k not in arrays}
    arrays = {k: v for k, v in arrays.items() if k not in relabel.RECORDED_STATE}
    old_path = old / path.relative_to(out)
    write_flight(old_path, arrays, meta)
    code = relabel.main(["--data", str(old), "--out", str(tmp_path / "new"), "--workers", "1"])
    assert code == 2
    error = capsys.readouterr().err
    assert str(old_path) in error and "plan_start" in error
    assert not (tmp_path / "new").exists()


def test_relabelling_links_the_feature_cache_but_not_partial_files(tmp_path: Path) -> None:
    cache = tmp_path / "data" / "features" / "enc" / "round_0" / "s"
    cache.mkdir(parents=True)
    np.save(cache / "000-0000-0.npy", np.ones((2, 4), dtype=np.float16))
    np.save(cache / "000-0001-0.123.tmp.npy", np.ones((1, 4), dtype=np.float16))
    relabel.share_features(tmp_path / "data", tmp_path / "out")
    linked = tmp_path / "out" / "features" / "enc" / "round_0" / "s"
    assert [p.name for p in linked.iterdir()] == ["000-0000-0.npy"]
    assert (linked / "000-0000-0.npy").samefile(cache / "000-0000-0.npy")


def test_the_driver_and_an_expert_only_worker_do_not_import_torch() -> None:
    """torch costs seconds of start-up per process: only workers that fly a network and
    rounds that train load it."""
    script = (
        "import sys; from tools import datagen; from flight.sim_profile import DEFAULT_PROFILE; "
        "datagen._init_worker(str(DEFAULT_PROFILE), 'ideal', {}); "
        "datagen._fly(datagen.Flight(0, 0, 1.0, datagen._draw((sys.argv[1], 1, 0))[0], "
        "False, None, 1, sys.argv[2])); print('torch' in sys.modules)"
    )
    with tempfile.TemporaryDirectory() as folder:
        result = subprocess.run(
            [sys.executable, "-c", script, SCENE, folder],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        )
    assert result.stdout.split()[-1] == "False"
