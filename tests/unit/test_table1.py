"""The paper's Table 1 from evaluation reports."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tools.table1 import main, markdown, table_row

ROOT = Path(__file__).resolve().parents[2]
REPORT = ROOT / "reports" / "eval-expert-novel.json"


def test_a_report_becomes_one_row_with_its_rates() -> None:
    report = json.loads(REPORT.read_text())
    row = table_row(report)
    assert row["success_rate"] == report["success_rate"] and row["scenes"] == ["novel_0"]
    lines = markdown([row]).splitlines()
    assert len(lines) == 3 and lines[2].startswith("| expert | novel_0 | 200 | 99.5 % |")


def test_the_cli_writes_rows_and_refuses_a_file_that_is_not_a_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "table.json"
    assert main([str(REPORT), "--json", str(out)]) == 0
    assert json.loads(out.read_text())["rows"][0]["policy"] == "expert"
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert main([str(bad)]) == 2
    assert "bad.json" in capsys.readouterr().err


def test_the_filtered_rate_counts_only_the_episodes_the_expert_solves() -> None:
    expert = json.loads(REPORT.read_text())
    learned = json.loads(json.dumps(expert))
    learned["policy"] = "learned"
    solved = [r for r in learned["episodes_detail"] if r["success"]]
    unsolved = [r for r in learned["episodes_detail"] if not r["success"]]
    assert unsolved  # the expert fails somewhere, so filtering changes the count
    for record in solved[:10]:
        record["success"] = False
    for record in unsolved:
        record["success"] = True  # successes where the expert fails do not count
    row = table_row(learned, expert)
    assert row["filtered"] == {
        "episodes": len(solved),
        "success_rate": (len(solved) - 10) / len(solved),
    }
    assert f"{100 * (len(solved) - 10) / len(solved):.1f} % of {len(solved)}" in markdown([row])
    other = json.loads(json.dumps(learned))
    other["episodes_detail"] = other["episodes_detail"][:-1]  # not the same episodes
    assert table_row(other, expert)["filtered"] is None
