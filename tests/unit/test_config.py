"""The YAML config loader: strict keys, types and error messages naming file and key."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import pytest

from flight.config import ConfigError, load_config
from flight.sim_profile import DEFAULT_PROFILE, load_sim_profile
from sim.scene_files import load_scene


@dataclass(frozen=True)
class Inner:
    rate_hz: float
    mode: Literal["hover", "land"] = "hover"


@dataclass(frozen=True)
class Outer:
    name: str
    inner: Inner
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    limit: int | None = None


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "c.yaml"
    path.write_text(text)
    return path


def test_valid_file_loads_into_nested_frozen_dataclasses(tmp_path: Path) -> None:
    path = write(tmp_path, "version: 1\nname: a\ninner: {rate_hz: 100}\noffset_m: [1, 2, 3]\n")
    config = load_config(path, Outer)
    assert config == Outer("a", Inner(100.0), (1.0, 2.0, 3.0), None)
    assert isinstance(config.inner.rate_hz, float)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name: a\ninner: {rate_hz: 1}\n", "key 'version' must be 1"),
        ("version: 1\nname: a\ninner: {rate_hz: 1, rate: 2}\n", "unknown key 'inner.rate'"),
        ("version: 1\nname: a\n", "missing key 'inner'"),
        ("version: 1\nname: a\ninner: {rate_hz: fast}\n", "key 'inner.rate_hz' must be a number"),
        (
            "version: 1\nname: a\ninner: {rate_hz: 1, mode: fly}\n",
            "must be one of ['hover', 'land']",
        ),
        ("version: 1\nname: a\ninner: {rate_hz: 1}\noffset_m: [1, 2]\n", "list of 3 values"),
        ("version: 1\nname: a\ninner: {rate_hz: 1}\nlimit: true\n", "key 'limit'"),
        ("version: 1\n: [\n", "not valid YAML"),
    ],
)
def test_bad_files_name_the_file_and_key(tmp_path: Path, text: str, message: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as error:
        load_config(path, Outer)
    assert str(path) in str(error.value)
    assert message in str(error.value)


def test_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="file not found"):
        load_config(tmp_path / "nope.yaml", Outer)


def test_shipped_profile_and_scenes_load() -> None:
    profile = load_sim_profile(DEFAULT_PROFILE)
    assert profile.navigation.setpoint_rate_hz == 100.0
    assert load_scene("empty").obstacles() == ()
    assert len(load_scene("room").obstacles()) == 4 + 4


def test_view_cone_wider_than_the_camera_is_refused(tmp_path: Path) -> None:
    text = DEFAULT_PROFILE.read_text().replace(
        "    horizontal_fov_deg: 88.0", "    horizontal_fov_deg: 120.0"
    )
    with pytest.raises(ConfigError, match=r"must not exceed camera\.horizontal_fov_deg"):
        load_sim_profile(write(tmp_path, text))


def test_unknown_scene_lists_the_known_ones() -> None:
    with pytest.raises(ConfigError, match=r"known: .*empty.*room"):
        load_scene("attic")
