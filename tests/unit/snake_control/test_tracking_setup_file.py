"""The tracking setup file: the shipped one loads, every bad key is refused in one line."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from snake_control.tracking.setup_file import SetupError, load_setup, parse_setup

CONFIG = Path(__file__).resolve().parents[3] / "config" / "tracking.yaml"


def _good() -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load(CONFIG.read_text(encoding="utf-8"))
    return data


def test_the_shipped_setup_loads() -> None:
    s = load_setup(CONFIG)
    assert (s.dictionary, s.head_id, s.tail_id) == ("DICT_4X4_50", 0, 1)
    assert s.bed_markers[12] == (1.2, 0.6)
    assert s.robot_marker_size_m == 0.04 and s.camera is None


@pytest.mark.parametrize(("key", "value", "says"), [
    ("dictionary", "DICT_4X4_51", "DICT_{4X4"),
    ("dictionary", 7, "allowed is an OpenCV ArUco dictionary"),
    ("robot_markers", {"head": 0}, "{head: ID, tail: ID}"),
    ("robot_markers", {"head": 0, "tail": 0}, "two different ids"),
    ("robot_markers", {"head": 50, "tail": 1}, "robot_markers.head = 50: allowed is a whole "
                                               "number 0 to 49"),
    ("robot_markers", {"head": 10, "tail": 1}, "robot_markers.head = 10: allowed is an id "
                                               "that is not one of bed_markers"),
    ("robot_marker_size_m", 0.0, "> 0"),
    ("robot_marker_size_m", "4 cm", "a number of m"),
    ("robot_marker_height_m", -0.01, "0 to 0.5"),
    ("bed_markers", {10: [0, 0], 11: [1, 0], 12: [1, 1]}, "at least 4"),
    ("bed_markers", {10: [0, 0], 11: [1, 0], 12: [2, 0], 13: [3, 0]}, "not all on one line"),
    ("bed_markers", {10: [0, 0], 11: [1, 0], 12: [1, 1], 13: [1, "a"]},
     "bed_markers.13 = [1, 'a']: allowed is [x_m, y_m]"),
    ("bed_markers", {10: [0, 0], 11: [1, 0], 12: [1, 1], 13: [1, 1]}, "distinct"),
    ("bed_marker_size_m", 2.0, "<= 1"),
    ("camera", "no-such-cam.yaml", "no such file"),
    ("colour", "red", "unknown key"),
])
def test_a_bad_value_is_refused_naming_key_value_and_what_is_allowed(
        key: str, value: object, says: str, tmp_path: Path) -> None:
    data = _good()
    data[key] = value
    with pytest.raises(SetupError) as err:
        parse_setup(data, "t.yaml", tmp_path)
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(key)
    assert says in message
    assert "allowed" in message


def test_a_missing_key_and_a_bad_file_are_refused(tmp_path: Path) -> None:
    data = _good()
    del data["bed_marker_size_m"]
    with pytest.raises(SetupError, match="bed_marker_size_m is missing"):
        parse_setup(data)
    bad = tmp_path / "bad.yaml"
    bad.write_text("dictionary: [unclosed\n", encoding="utf-8")
    with pytest.raises(SetupError, match="not YAML"):
        load_setup(bad)
    with pytest.raises(SetupError, match="cannot be read"):
        load_setup(tmp_path / "absent.yaml")


def test_a_relative_camera_file_is_found_beside_the_setup(tmp_path: Path) -> None:
    (tmp_path / "cam.yaml").write_text("x: 1\n", encoding="utf-8")
    data = {**_good(), "camera": "cam.yaml"}
    (tmp_path / "tracking.yaml").write_text(yaml.safe_dump(data), encoding="utf-8")
    assert load_setup(tmp_path / "tracking.yaml").camera == tmp_path / "cam.yaml"
