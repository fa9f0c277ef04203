"""The learning pipeline's recipe: a YAML file of named stages, loaded into frozen dataclasses.

A recipe (``configs/pipeline.yaml``) has a ``version:`` key and ``stages:``, an ordered list
of mappings, each with a ``name`` (its folder under the run's ``--out``), a ``kind`` and
that kind's settings: the flags of its command, spelt with underscores (``views_per_step``
for ``--views-per-step``). A setting left out is left to the command's default, except
``seed`` (0) and the sim profile ``config`` (``configs/sim.yaml``), which are always
passed. Settings that take files may name an earlier stage of the kind they read
(``scenes``: a ``scenes`` stage, ``encoder``: ``pretrain``, ``network`` and ``model``:
``train``, ``data``: ``datagen``, ``reports``: ``evaluate``), which stands for what it
made; any other value is a path (for ``scenes`` also a scene set or name) and must exist.
Relative paths are relative to the current folder (the repository root).
:func:`resolve` turns a recipe into :class:`Step` s: the command of each stage, what it
reads and what it writes.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

from flight.config import ConfigError, parse, read_yaml
from flight.sim_profile import CameraModel

RECIPE_VERSION = 1
SIM_PROFILE = "configs/sim.yaml"
NAME_PATTERN = re.compile(r"[A-Za-z0-9_-]+")


@dataclass(frozen=True)
class Stage:
    """What every stage has: its name; a kind's class adds its settings and command."""

    name: str
    kind: str
    module: ClassVar[str]
    refers: ClassVar[dict[str, str]] = {}  # setting -> the kind of stage it may name
    positional: ClassVar[tuple[str, ...]] = ()  # settings given without a flag
    takes_ray: ClassVar[bool] = False

    def out_arguments(self, folder: Path) -> list[str]:
        """The flags that put the command's outputs in ``folder``."""
        return ["--out", str(folder)]

    def products(self, folder: Path) -> tuple[Path, ...]:
        """What a later stage naming this one is given."""
        return (folder,)

    def outputs(self, folder: Path) -> tuple[Path, ...]:
        """The files (or folders) whose SHA-256 says whether the stage is still done."""
        return self.products(folder)


@dataclass(frozen=True)
class ScenesStage(Stage):
    """``tools.make_scenes --extra FIRST LAST``: generated training scenes."""

    kind: Literal["scenes"]
    extra: tuple[int, int]
    style: Literal["train", "enfilade", "varied"] | None = None
    module: ClassVar[str] = "tools.make_scenes"

    def __post_init__(self) -> None:
        first, last = self.extra
        if not 4 <= first <= last:
            raise ValueError(
                f"extra must be [FIRST, LAST] with 4 <= FIRST <= LAST, got {first, last}"
            )

    def products(self, folder: Path) -> tuple[Path, ...]:
        prefix = "extra" if self.style in (None, "train") else self.style
        first, last = self.extra
        return tuple(folder / f"{prefix}_{i}.yaml" for i in range(first, last + 1))


@dataclass(frozen=True)
class PretrainStage(Stage):
    """``perception.pretrain``: the compact encoder, pretrained on surface normals."""

    kind: Literal["pretrain"]
    scenes: tuple[str, ...] = ("train",)
    views: int | None = None
    epochs: int | None = None
    repaint: float | None = None
    camera: CameraModel | tuple[CameraModel, ...] | None = None
    seed: int = 0
    workers: int | None = None
    module: ClassVar[str] = "perception.pretrain"
    refers: ClassVar[dict[str, str]] = {"scenes": "scenes"}
    takes_ray: ClassVar[bool] = True

    def out_arguments(self, folder: Path) -> list[str]:
        return ["--out", str(folder / "work"), "--encoder-out", str(folder / "encoder.pt")]

    def products(self, folder: Path) -> tuple[Path, ...]:
        return (folder / "encoder.pt",)

    def outputs(self, folder: Path) -> tuple[Path, ...]:
        return tuple(folder / f"encoder.{suffix}" for suffix in ("pt", "csv", "png"))


@dataclass(frozen=True)
class DatagenStage(Stage):
    """``tools.datagen``: a DAgger data folder (its models included)."""

    kind: Literal["datagen"]
    scenes: tuple[str, ...]
    samples: int | None = None
    rounds: int | None = None
    on_policy_rounds: int | None = None
    views_per_step: int | None = None
    network: str | None = None
    network_alpha: float | None = None
    encoder: str | None = None
    epochs: int | None = None
    batch_episodes: int | None = None
    repaint: float | None = None
    repaint_kinds: tuple[str, ...] | None = None
    relight: float | None = None
    camera_jitter: float | None = None
    camera: CameraModel | tuple[CameraModel, ...] | None = None
    seed: int = 0
    workers: int | None = None
    config: str = SIM_PROFILE
    module: ClassVar[str] = "tools.datagen"
    refers: ClassVar[dict[str, str]] = {
        "scenes": "scenes",
        "network": "train",
        "encoder": "pretrain",
    }
    takes_ray: ClassVar[bool] = True

    def out_arguments(self, folder: Path) -> list[str]:
        """The data folder, without a model after the last round: no stage reads it (a
        ``train`` stage trains on the folders)."""
        return ["--out", str(folder), "--no-final-model"]


@dataclass(frozen=True)
class TrainStage(Stage):
    """``perception.train``: the waypoint network trained on data folders."""

    kind: Literal["train"]
    data: tuple[str, ...]
    encoder_kind: Literal["compact", "taskonomy_normals"] | None = None
    encoder: str | None = None
    epochs: int | None = None
    seed: int = 0
    val_fraction: float | None = None
    colour_copies: int | None = None
    module: ClassVar[str] = "perception.train"
    refers: ClassVar[dict[str, str]] = {"data": "datagen", "encoder": "pretrain"}

    def out_arguments(self, folder: Path) -> list[str]:
        return ["--out", str(folder / "model.pt")]

    def products(self, folder: Path) -> tuple[Path, ...]:
        return (folder / "model.pt",)

    def outputs(self, folder: Path) -> tuple[Path, ...]:
        return tuple(folder / f"model.{suffix}" for suffix in ("pt", "json", "csv", "png"))


@dataclass(frozen=True)
class EvaluateStage(Stage):
    """``tools.evaluate``: a policy flown on seeded episodes, its report."""

    kind: Literal["evaluate"]
    policy: Literal["direct", "expert", "learned"]
    scenes: tuple[str, ...]
    episodes: int | None = None
    seed: int = 0
    workers: int | None = None
    config: str = SIM_PROFILE
    model: str | None = None
    camera: CameraModel | None = None
    module: ClassVar[str] = "tools.evaluate"
    refers: ClassVar[dict[str, str]] = {"scenes": "scenes", "model": "train"}
    takes_ray: ClassVar[bool] = True

    def out_arguments(self, folder: Path) -> list[str]:
        return ["--json", str(folder / "report.json")]

    def products(self, folder: Path) -> tuple[Path, ...]:
        return (folder / "report.json",)

    def outputs(self, folder: Path) -> tuple[Path, ...]:
        return (folder / "report.json", folder / "report.episodes.jsonl")


@dataclass(frozen=True)
class TableStage(Stage):
    """``tools.table1``: evaluation reports as the paper's Table 1."""

    kind: Literal["table"]
    reports: tuple[str, ...]
    module: ClassVar[str] = "tools.table1"
    refers: ClassVar[dict[str, str]] = {"reports": "evaluate"}
    positional: ClassVar[tuple[str, ...]] = ("reports",)

    def out_arguments(self, folder: Path) -> list[str]:
        return ["--json", str(folder / "table1.json")]

    def products(self, folder: Path) -> tuple[Path, ...]:
        return (folder / "table1.json",)


KINDS: dict[str, type[Stage]] = {
    "scenes": ScenesStage,
    "pretrain": PretrainStage,
    "datagen": DatagenStage,
    "train": TrainStage,
    "evaluate": EvaluateStage,
    "table": TableStage,
}


@dataclass(frozen=True)
class Recipe:
    """A loaded recipe: its file and its stages in order."""

    path: Path
    version: int
    stages: tuple[Stage, ...]

    def with_seed_offset(self, offset: int) -> Recipe:
        """The recipe with ``offset`` added to every stage's seed."""
        return dataclasses.replace(
            self, stages=tuple(_seed_offset(stage, offset) for stage in self.stages)
        )

    def sha256(self) -> str:
        """Digest of the stages' settings (what a run folder was made with); settings left
        out do not count, so a setting added to a kind later keeps old runs' digests."""
        settings = [
            {key: value for key, value in dataclasses.asdict(stage).items() if value is not None}
            for stage in self.stages
        ]
        text = json.dumps({"version": self.version, "stages": settings}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


def _seed_offset(stage: Stage, offset: int) -> Stage:
    """``stage`` with ``offset`` added to its seed, if it has one."""
    seed = getattr(stage, "seed", None)
    changes: dict[str, Any] = {} if seed is None else {"seed": seed + offset}
    return dataclasses.replace(stage, **changes)


@dataclass(frozen=True)
class Step:
    """One stage made concrete: its command, what it reads, what it writes, where."""

    stage: Stage
    index: int
    folder: Path
    argv: tuple[str, ...]
    inputs: tuple[Path, ...]
    outputs: tuple[Path, ...]
    needs: tuple[str, ...]  # the earlier stages it reads

    @property
    def name(self) -> str:
        """The stage's name."""
        return self.stage.name


def load_recipe(path: Path) -> Recipe:
    """Load and validate a recipe file.

    Raises:
        ConfigError: the file is missing or invalid (the message names file, stage and key).
    """
    raw = read_yaml(path)
    if not isinstance(raw, dict) or set(raw) != {"version", "stages"}:
        raise ConfigError(f"{path}: expected the keys 'version' and 'stages' and no others")
    if raw["version"] != RECIPE_VERSION:
        raise ConfigError(f"{path}: key 'version' must be {RECIPE_VERSION}, got {raw['version']!r}")
    if not isinstance(raw["stages"], list) or not raw["stages"]:
        raise ConfigError(f"{path}: key 'stages' must be a list of stages")
    stages = tuple(_load_stage(item, i, str(path)) for i, item in enumerate(raw["stages"]))
    names = [stage.name for stage in stages]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise ConfigError(f"{path}: stage name '{twice[0]}' is used twice")
    return Recipe(path, RECIPE_VERSION, stages)


def _load_stage(item: Any, index: int, source: str) -> Stage:
    where = f"stages[{index}]"
    if not isinstance(item, dict):
        raise ConfigError(f"{source}: key '{where}' must be a mapping, got {item!r}")
    name = item.get("name")
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        raise ConfigError(
            f"{source}: key '{where}.name' must be letters, digits, '_' or '-', got {name!r}"
        )
    kind = item.get("kind")
    if kind not in KINDS:
        raise ConfigError(
            f"{source}: key 'stages.{name}.kind': unknown stage kind {kind!r} "
            f"(kinds: {', '.join(KINDS)})"
        )
    stage: Stage = parse(item, KINDS[kind], source, f"stages.{name}")
    return stage


def resolve(recipe: Recipe, out: Path, ray_address: str | None = None) -> tuple[Step, ...]:
    """Every stage's :class:`Step`, its outputs under ``out/NAME``; ``ray_address`` goes to
    the commands that take ``--ray``.

    Raises:
        ConfigError: a setting names a later or unknown stage, a stage of another kind, or
            a file that does not exist.
    """
    kinds = {stage.name: stage.kind for stage in recipe.stages}
    steps: dict[str, Step] = {}
    for index, stage in enumerate(recipe.stages):
        context = _Context(str(recipe.path), stage, kinds, steps)
        folder = out / stage.name
        argv = [sys.executable, "-m", stage.module]
        inputs: list[Path] = []
        needs: list[str] = []
        for field in dataclasses.fields(stage):
            if field.name in ("name", "kind"):
                continue
            words, read, named = context.setting(field.name, getattr(stage, field.name))
            argv += words
            inputs += read
            needs += named
        argv += stage.out_arguments(folder)
        if ray_address is not None and stage.takes_ray:
            argv += ["--ray", ray_address]
        steps[stage.name] = Step(
            stage,
            index,
            folder,
            tuple(argv),
            tuple(dict.fromkeys(inputs)),
            stage.outputs(folder),
            tuple(dict.fromkeys(needs)),
        )
    return tuple(steps.values())


@dataclass(frozen=True)
class _Context:
    """What resolving one stage's settings needs to know."""

    source: str
    stage: Stage
    kinds: dict[str, str]  # every stage's kind by name
    earlier: dict[str, Step]

    def setting(self, key: str, value: Any) -> tuple[list[str], list[Path], list[str]]:
        """A setting's command words, the files it reads and the stages it names."""
        if value is None:
            return [], [], []
        items = [str(item) for item in (value if isinstance(value, tuple) else [value])]
        words: list[str] = []
        read: list[Path] = []
        for item in items:
            item_words, item_read = self._value(key, item)
            words += item_words
            read += item_read
        named = [item for item in items if self._names_stage(key, item)]
        flag = [] if key in self.stage.positional else ["--" + key.replace("_", "-")]
        return flag + words, read, named

    def _names_stage(self, key: str, value: str) -> bool:
        return key in self.stage.refers and self.kinds.get(value) == self.stage.refers[key]

    def _value(self, key: str, value: str) -> tuple[list[str], list[Path]]:
        """A value's command words and the files it reads: an earlier stage's products, a
        file, or a scene set, name or path."""
        where = f"{self.source}: key 'stages.{self.stage.name}.{key}'"
        if self._names_stage(key, value):
            if value not in self.earlier:
                raise ConfigError(
                    f"{where}: stage '{value}' comes later (a stage reads earlier stages only)"
                )
            step = self.earlier[value]
            products = list(step.stage.products(step.folder))
            return [str(path) for path in products], products
        if key not in self.stage.refers and key != "config":
            return [value], []
        files = _scene_files(value) if key == "scenes" else _existing(Path(value))
        if not files:
            kind = self.kinds.get(value)
            what = f"a stage of kind {kind}" if kind else "no stage of the recipe"
            wanted = (
                f" (it takes {self.stage.refers[key]} stages)" if key in self.stage.refers else ""
            )
            thing = "scene" if key == "scenes" else "file"
            raise ConfigError(f"{where}: '{value}' is {what}{wanted} and no existing {thing}")
        return [value], files


def _existing(path: Path) -> list[Path]:
    """``[path]`` if it exists, else none."""
    return [path] if path.exists() else []


def _scene_files(token: str) -> list[Path]:
    """The YAML files of a scene set, scene name or scene path; none if one is missing."""
    from sim.scene_files import SCENES_DIR, scene_names

    paths = [
        Path(name) if Path(name).suffix in (".yaml", ".yml") else SCENES_DIR / f"{name}.yaml"
        for name in scene_names(token)
    ]
    return paths if all(path.exists() for path in paths) else []
