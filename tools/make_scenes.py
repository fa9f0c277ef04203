"""``python -m tools.make_scenes``: regenerate the named scene sets' YAML files.

Writes ``configs/scenes/<name>.yaml`` for every scene of every set in
:data:`sim.scene.SCENE_SETS`, each from its fixed seed and its set's style
(:func:`sim.scene_gen.named_scene_params`).
"""

from __future__ import annotations

import argparse

from sim.scene import SCENE_SETS, SCENES_DIR
from sim.scene_gen import generated_yaml, named_scene_params


def main(argv: list[str] | None = None) -> int:
    """Write every named scene's file and report which changed."""
    parser = argparse.ArgumentParser(prog="python -m tools.make_scenes", description=__doc__)
    parser.parse_args(argv)
    for names in SCENE_SETS.values():
        for name in names:
            seed, style = named_scene_params(name)
            text = generated_yaml(seed, style, name)
            path = SCENES_DIR / f"{name}.yaml"
            changed = not path.exists() or path.read_text() != text
            path.write_text(text)
            print(f"{path}: {'written' if changed else 'unchanged'} (seed {seed}, style {style})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
