"""``python -m tools.make_scenes``: regenerate the named scene sets' YAML files.

Writes ``configs/scenes/<name>.yaml`` for every scene of every set in
:data:`sim.scene_files.SCENE_SETS`, each from its fixed seed and its set's style
(:func:`sim.scene_gen.named_scene_params`), or for the ``wild`` set its template
(:data:`sim.scene_gen_wild.WILD_SCENES`). With ``--extra FIRST LAST --out DIR`` it
writes more training scenes instead, ``DIR/extra_I.yaml`` from seed ``100 + I`` for
each I from FIRST to LAST (more scene variety for ``tools.datagen``), in the train style
or, with ``--style enfilade`` or ``--style varied``, as ``DIR/STYLE_I.yaml`` in that style.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from pathlib import Path

from flight.cli import ArgumentParser
from sim.scene_files import SCENE_SETS, SCENES_DIR
from sim.scene_gen import generated_yaml, named_scene_params
from sim.scene_gen_wild import WILD_SCENES, wild_yaml

EXTRA_SEED_BASE = 100
"""``extra_I`` is generated from seed ``EXTRA_SEED_BASE + I`` (the train set uses 100-103)."""
EXTRA_STYLES = ("train", "enfilade", "varied")


def main(argv: list[str] | None = None) -> int:
    """Write the scene files and report which changed."""
    parser = ArgumentParser(prog="python -m tools.make_scenes", description=__doc__)
    parser.add_argument(
        "--extra",
        nargs=2,
        type=int,
        metavar=("FIRST", "LAST"),
        help="write the extra training scenes FIRST to LAST (into --out) instead",
    )
    parser.add_argument("--out", type=Path, help="folder of the --extra scenes")
    parser.add_argument(
        "--style",
        choices=EXTRA_STYLES,
        default="train",
        help="style of the --extra scenes (never the held-out novel style)",
    )
    args = parser.parse_args(argv)
    jobs: list[tuple[Path, str, Callable[[], str]]] = []
    if args.extra is None:
        for name in (name for names in SCENE_SETS.values() for name in names):
            path = SCENES_DIR / f"{name}.yaml"
            if name in WILD_SCENES:
                template, seed = WILD_SCENES[name]
                jobs.append((path, f"seed {seed}, template {template}", partial(wild_yaml, name)))
            else:
                seed, style = named_scene_params(name)
                make = partial(generated_yaml, seed, style, name)
                jobs.append((path, f"seed {seed}, style {style}", make))
    else:
        first, last = args.extra
        if args.out is None or not 4 <= first <= last:
            parser.error("--extra FIRST LAST needs --out DIR and 4 <= FIRST <= LAST")
        args.out.mkdir(parents=True, exist_ok=True)
        prefix = "extra" if args.style == "train" else args.style
        for i in range(first, last + 1):
            seed, name = EXTRA_SEED_BASE + i, f"{prefix}_{i}"
            make = partial(generated_yaml, seed, args.style, name)
            jobs.append((args.out / f"{name}.yaml", f"seed {seed}, style {args.style}", make))
    for path, how, write in jobs:
        text = write()
        changed = not path.exists() or path.read_text() != text
        path.write_text(text)
        print(f"{path}: {'written' if changed else 'unchanged'} ({how})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
