"""Data generation throughput: samples per CPU second, this tree against a baseline revision.

The same ``python -m tools.datagen`` runs, one worker each, in this working tree and in a
``git worktree`` of the baseline revision (made in a temporary folder, removed after),
alternately, ``repeats`` times. Two runs per tree and repeat: a round flown by the expert
(``--network-alpha 1.0``) and one flown by the shipped network, both labelled by the
expert, the two kinds of flights a DAgger pipeline makes; both name the shipped network
(``--network``), so neither trains a model after its round (training is measured by
``python -m tools.bench train``). A run's figure is its samples over the CPU seconds of
its whole process tree (driver and worker: user plus system), which another load on the
machine barely changes; beside it are its samples over its wall seconds and its marginal
rate: with the samples and CPU seconds of a one-episode run of the same tree and kind
taken away (start-up: imports, maps, the worker, its first flights), the rate a long run
such as a pipeline's tends to. Every run has a cache folder of its own that shares only
the scenes' maps and textures (warmed first), so no run voxelises a scene and each draws
its episodes itself, as a new pipeline does.
"""

from __future__ import annotations

import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from flight.sim_profile import DEFAULT_PROFILE, load_sim_profile
from perception.dataset import read_manifest
from perception.files import SHIPPED_MODEL
from sim.expert_maps import maps_dir, profile_maps
from sim.scene_files import load_scene, scene_names
from tools.worktree import checked_out

ROOT = Path(__file__).resolve().parents[1]
_ROUND = ["--rounds", "1", "--network", str(SHIPPED_MODEL)]
KINDS = {"expert": [*_ROUND, "--network-alpha", "1.0"], "network": _ROUND}
"""A round with a given network trains no model: only the flights are measured."""


def run(
    baseline: str = "53eb444",
    current: str = "",
    samples: str = "1000",
    repeats: str = "1",
    scenes: str = "train_0",
) -> dict[str, float]:
    """Samples per CPU second of the working tree and of ``baseline`` (medians), and ratios.

    Args:
        baseline: a git revision of this repository.
        current: a revision to measure instead of the working tree (checked out beside it).
        samples: samples per scene of each run (a run flies whole batches of 25 episodes,
            each both ways: some 1,500 samples).
        repeats: runs of each kind per tree.
        scenes: the scene set or scene flown (``tools.datagen --scenes``).
    """
    profile = load_sim_profile(DEFAULT_PROFILE)
    for name in scene_names(scenes):
        profile_maps(profile, load_scene(name))  # the map cache, shared by both trees
    figures: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="bench-datagen-") as folder:
        revisions = {"baseline": baseline, **({"current": current} if current else {})}
        with checked_out(revisions, Path(folder)) as checkouts:
            trees = {"current": ROOT} | checkouts
            runs: dict[tuple[str, str], list[dict[str, float]]] = {}
            for repeat in range(int(repeats)):
                for kind, flags in KINDS.items():
                    for tree_name, tree in trees.items():
                        out = Path(folder) / f"{tree_name}-{kind}-{repeat}"
                        big = _measure([*_datagen(scenes, samples, out), *flags], tree, out)
                        out = out.with_name(out.name + "-startup")
                        small = _measure([*_datagen(scenes, "1", out, 1), *flags], tree, out)
                        runs.setdefault((tree_name, kind), []).append(_rates(big, small))
            for (tree_name, kind), rows in runs.items():
                for figure in rows[0]:
                    name = f"{tree_name}_{kind}_{figure}"
                    figures[name] = statistics.median(row[figure] for row in rows)
    for figure in ("samples_per_cpu_s", "marginal_samples_per_cpu_s"):
        for kind in KINDS:
            figures[f"{kind}_{figure}_ratio"] = (
                figures[f"current_{kind}_{figure}"] / figures[f"baseline_{kind}_{figure}"]
            )
        figures[f"{figure}_ratio_geometric_mean"] = statistics.geometric_mean(
            figures[f"{kind}_{figure}_ratio"] for kind in KINDS
        )
    return figures


def _rates(big: tuple[int, float, float], small: tuple[int, float, float]) -> dict[str, float]:
    """A run's samples per CPU and per wall second, and those beyond the start-up (its
    imports, maps, worker and first flights: a one-episode run's samples and seconds
    taken away), the rate a long run tends to."""
    (count, cpu_s, wall_s), (small_count, small_cpu_s, _) = big, small
    return {
        "samples_per_cpu_s": count / cpu_s,
        "samples_per_wall_s": count / wall_s,
        "marginal_samples_per_cpu_s": (count - small_count) / (cpu_s - small_cpu_s),
        "startup_cpu_s": small_cpu_s,
    }


def _datagen(scenes: str, samples: str, out: Path, batch_episodes: int = 25) -> list[str]:
    return [
        sys.executable,
        "-m",
        "tools.datagen",
        "--scenes",
        scenes,
        "--samples",
        samples,
        "--workers",
        "1",
        "--seed",
        "0",
        "--batch-episodes",
        str(batch_episodes),
        "--out",
        str(out),
    ]


def _measure(command: list[str], tree: Path, out: Path) -> tuple[int, float, float]:
    """Run ``command`` in ``tree``: its samples, CPU seconds and wall seconds."""
    cache = out.with_name(out.name + "-cache")
    (cache / "maps").mkdir(parents=True)
    for map_file in maps_dir().glob("*.npz"):
        (cache / "maps" / map_file.name).symlink_to(map_file)
    textures = maps_dir().parent / "textures"
    if textures.is_dir():
        (cache / "textures").symlink_to(textures)
    environment = {**os.environ, "CF_NAV_CACHE": str(cache)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started_s = time.monotonic()
    subprocess.run(command, cwd=tree, env=environment, check=True, capture_output=True)
    wall_s = time.monotonic() - started_s
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu_s = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    count = sum(row["samples"] for row in read_manifest(out)["rounds"])
    return count, cpu_s, wall_s
