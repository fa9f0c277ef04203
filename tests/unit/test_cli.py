"""The argument types the commands share."""

from __future__ import annotations

import argparse
import re

import pytest

from flight.cli import at_least, fraction


def test_a_closed_fraction_takes_its_ends_and_an_open_one_refuses_them() -> None:
    closed, open_ = fraction(), fraction(closed=False)
    assert [closed("0"), closed("1"), open_("0.25")] == [0.0, 1.0, 0.25]
    for parse, text, interval in [
        (open_, "0", "(0, 1)"),
        (open_, "1", "(0, 1)"),
        (closed, "1.5", "[0, 1]"),
        (closed, "-0.1", "[0, 1]"),
    ]:
        with pytest.raises(argparse.ArgumentTypeError, match=re.escape(f"must lie in {interval}")):
            parse(text)


def test_argparse_names_a_non_number_as_it_does_for_float_and_int(
    capsys: pytest.CaptureFixture[str],
) -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--share", type=fraction())
    parser.add_argument("--count", type=at_least(1))
    assert parser.parse_args(["--share", "0.5", "--count", "3"]).count == 3
    with pytest.raises(SystemExit):
        parser.parse_args(["--share", "half"])
    assert "--share: invalid float value: 'half'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parser.parse_args(["--count", "three"])
    assert "--count: invalid int value: 'three'" in capsys.readouterr().err
    with pytest.raises(argparse.ArgumentTypeError, match="at least 1"):
        at_least(1)("0")
