"""Rules the whole source tree keeps, checked on its syntax trees."""

from __future__ import annotations

import ast
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _python_files() -> list[Path]:
    """The repository's Python files (tracked, or new and not ignored)."""
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "*.py"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    return [ROOT / name for name in listed if (ROOT / name).exists()]


def _unsafe_torch_loads(source: str) -> list[int]:
    """Lines of ``torch.load`` calls without ``weights_only=True`` (which may run code
    from a crafted file)."""
    lines = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Call):
            continue
        func = node.func
        if not (
            isinstance(func, ast.Attribute)
            and func.attr == "load"
            and isinstance(func.value, ast.Name)
            and func.value.id == "torch"
        ):
            continue
        safe = any(
            keyword.arg == "weights_only"
            and isinstance(keyword.value, ast.Constant)
            and keyword.value.value is True
            for keyword in node.keywords
        )
        if not safe:
            lines.append(node.lineno)
    return lines


def test_every_torch_load_is_weights_only() -> None:
    files = _python_files()
    assert any(path.name == "torchfile.py" for path in files)  # the scan sees the package
    unsafe = {
        str(path.relative_to(ROOT)): lines
        for path in files
        if (lines := _unsafe_torch_loads(path.read_text()))
    }
    assert unsafe == {}


def test_the_rule_finds_an_unsafe_load() -> None:
    source = "import torch\ntorch.load(p)\ntorch.load(p, weights_only=False)\n"
    source += "torch.load(p, weights_only=True)\n"
    assert _unsafe_torch_loads(source) == [2, 3]


def _options_without_help(source: str) -> list[int]:
    """Lines of ``add_argument`` calls that give no ``help``."""
    return [
        node.lineno
        for node in ast.walk(ast.parse(source))
        if isinstance(node, ast.Call)
        and isinstance(node.func, ast.Attribute)
        and node.func.attr == "add_argument"
        and not any(keyword.arg == "help" for keyword in node.keywords)
    ]


def test_every_command_line_option_has_help() -> None:
    found = {
        str(path.relative_to(ROOT)): lines
        for path in _python_files()
        if "tests" not in path.parts and (lines := _options_without_help(path.read_text()))
    }
    assert found == {}


def test_the_help_check_finds_an_option_without_help() -> None:
    source = "parser.add_argument('--seed', type=int)\nparser.add_argument('--out', help='x')\n"
    assert _options_without_help(source) == [1]
