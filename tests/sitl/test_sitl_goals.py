"""``python -m tools.sitl_goals``: seeded goals flown one by one through sim.sitl."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from flight.hardware_profile import SITL_PROFILE
from sim.sitl.launch import ROOT

GOALS = [sys.executable, "-m", "tools.sitl_goals"]


def own_ports_profile(folder: Path) -> Path:
    """configs/sitl.yaml with radio, mocap and camera ports of its own."""
    text = SITL_PROFILE.read_text()
    for old, new in (
        ("udp://127.0.0.1:19850", "udp://127.0.0.1:19861"),
        ("port_command: 1510 ", "port_command: 15540 "),
        ("tcp://127.0.0.1:5000", "tcp://127.0.0.1:15050"),
    ):
        assert old in text, old
        text = text.replace(old, new)
    path = folder / "sitl.yaml"
    path.write_text(text)
    return path


def test_flies_a_seeded_goal_records_it_and_resumes(tmp_path: Path) -> None:
    config = own_ports_profile(tmp_path)
    out = tmp_path / "goals.json"
    args = [*GOALS, "--config", str(config), "--sitl-port", "19960", "--out", str(out)]
    first = subprocess.run(
        [*args, "--goals", "1", "--policy", "direct"],
        cwd=ROOT, capture_output=True, text=True, timeout=400,
    )  # fmt: skip
    assert first.returncode == 0, first.stdout + first.stderr
    report = json.loads(out.read_text())
    assert report["goals"] == report["flown"] == 1
    assert report["settings"]["camera"] == {"width_px": 162, "height_px": 162, "sensor": "mono"}
    (flight,) = report["flights"]
    assert flight["reached"] == (flight["outcome"] == "reached") == (flight["exit_code"] == 0)
    assert report["reached"] == int(flight["reached"])
    assert 5.0 < flight["seconds"] < 400.0  # a sim.sitl start and one flight
    assert report["collided"] == int(flight["collided"])
    touched = flight["contact"] is not None
    assert flight["collided"] + flight["contact_in_landing"] == touched  # one or the other
    if touched:
        assert set(flight["contact"]) == {"time_s", "position_m", "body"}
    assert (Path(flight["folder"]) / "flight.mcap").stat().st_size > 0
    assert f"{report['reached']} of 1 reached" in first.stdout

    again = subprocess.run(
        [*args, "--goals", "1", "--policy", "direct"], cwd=ROOT, capture_output=True, text=True
    )
    assert again.returncode == 0 and again.stdout == "", again.stdout  # nothing left to fly
    assert json.loads(out.read_text()) == report

    other = subprocess.run(
        [*args, "--goals", "1", "--policy", "direct", "--seed", "1"],
        cwd=ROOT, capture_output=True, text=True,
    )  # fmt: skip
    assert other.returncode == 2, other.stderr
    assert other.stderr.strip().splitlines()[-1].startswith(f"error: --out {out}"), other.stderr


def test_refuses_an_unknown_scene_in_one_line(tmp_path: Path) -> None:
    result = subprocess.run(
        [*GOALS, "--scene", "no_such_scene", "--out", str(tmp_path / "g.json")],
        cwd=ROOT, capture_output=True, text=True,
    )  # fmt: skip
    assert result.returncode == 2
    last = result.stderr.strip().splitlines()[-1]  # below pybullet's banner
    assert last.startswith("error: unknown scene 'no_such_scene'"), result.stderr
    assert not (tmp_path / "g.json").exists()
