"""What the commands share: bad input is one line on stderr (exit 2); reports are JSON."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

from flight.atomic_write import atomic_write


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """The description as written (a module's docstring), and each option's default after
    its help unless the help already says it or there is none to say."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        unsaid = action.default is None or action.default is False or "default" in text
        if not action.option_strings or unsaid or action.default is argparse.SUPPRESS:
            return text
        return f"{text} (default: %(default)s)"


class ArgumentParser(argparse.ArgumentParser):
    """argparse whose errors are one line, ``PROG: error: MESSAGE`` (usage is in --help),
    and whose help shows every option's default (:class:`HelpFormatter`)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def at_least(minimum: int) -> Callable[[str], int]:
    """An argument type: an integer of at least ``minimum`` (argparse names a non-integer
    as it does for ``type=int``)."""

    def parse(text: str) -> int:
        value = int(text)
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {value}")
        return value

    parse.__name__ = "int"
    return parse


def fraction(*, closed: bool = True) -> Callable[[str], float]:
    """An argument type: a number in [0, 1], or strictly between 0 and 1 unless ``closed``."""
    interval = "[0, 1]" if closed else "(0, 1)"

    def parse(text: str) -> float:
        value = float(text)
        inside = 0.0 <= value <= 1.0 if closed else 0.0 < value < 1.0
        if not inside:
            raise argparse.ArgumentTypeError(f"must lie in {interval}, got {value}")
        return value

    parse.__name__ = "float"
    return parse


def write_json(path: Path, report: Any) -> None:
    """Write a command's report to ``path`` (its folder made if need be) as indented JSON."""
    with atomic_write(path) as partial:
        partial.write_text(json.dumps(report, indent=2) + "\n")
