"""Parameters: the shipped file is Table 1, and bad values are refused by name."""

from pathlib import Path

import pytest

from snake_sim.params import (
    DEFAULT_RANGES,
    ParameterError,
    RobotParams,
    load_params,
    params_from_mapping,
    write_params,
)

CONFIG = Path(__file__).resolve().parents[3] / "config" / "robot.yaml"


def test_shipped_file_is_table_1():
    p = load_params(CONFIG)
    assert p == RobotParams()
    assert (p.m_b, p.mu_tf, p.mu_tb, p.mu_n) == (0.02, 0.3, 0.5, 0.5)
    assert p.zeta_w[2] == p.zeta_w[5] == 1000.0
    assert p.link_inertia == pytest.approx(0.02 * 0.036**2 / 12)


@pytest.mark.parametrize(("values", "expected"), [
    ({"m_b": -0.02}, r"m_b = -0\.02: allowed is a number > 0 kg"),
    ({"k_w": [0.6, 0.8]}, r"k_w = .*allowed is a list of 8 numbers"),
    ({"zeta_w": [0.2] * 7 + [-1]}, r"zeta_w\[7\] = -1: allowed is .*each >= 0 N\*m\*s/rad"),
    ({"shift_percent": 150}, r"shift_percent = 150: allowed is a number \[0, 100\] %"),
    ({"mu_n": "high"}, r"mu_n = 'high'"),
    ({"wheels": 4}, r"unknown key\(s\) \['wheels'\]"),
])
def test_bad_values_are_refused_naming_key_value_and_range(values, expected):
    with pytest.raises(ParameterError, match=expected):
        params_from_mapping(values)


def test_bad_file_names_the_file(tmp_path):
    missing = tmp_path / "nope.yaml"
    with pytest.raises(ParameterError, match=r"cannot read parameter file .*nope\.yaml"):
        load_params(missing)
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot:\n  m_b: 0\n")
    with pytest.raises(ParameterError, match=r"bad.yaml: m_b = 0"):
        load_params(bad)


def test_reverse_friction_swaps_the_tangential_coefficients():
    p = RobotParams().with_reversed_friction()
    assert (p.mu_tf, p.mu_tb) == (0.5, 0.3)


def test_the_axial_file_is_the_robot_file_with_model_axial():
    axial = load_params(Path(__file__).parents[3] / "config" / "robot_axial.yaml")
    assert axial == RobotParams(model="axial")
    assert RobotParams().model == "prb" and RobotParams().segments == 3


@pytest.mark.parametrize(("values", "expected"), [
    ({"model": "rigid"}, ["model = 'rigid'", "prb, axial"]),
    ({"segments": 1}, ["segments = 1", "prb model", "model: axial"]),
    ({"model": "axial", "segments": 12}, ["segments = 12", "[1, 9]"]),
    ({"model": "axial", "segments": 1.5}, ["segments = 1.5", "an integer"]),
    ({"model": "axial", "k_axial": 0.0}, ["k_axial = 0.0", "> 0 N/m"]),
    ({"model": "axial", "segments": 2, "c_k": [0.1] * 6}, ["c_k", "4 numbers", "segments = 2"]),
])
def test_axial_values_are_refused_naming_key_value_and_range(values, expected):
    with pytest.raises(ParameterError) as err:
        params_from_mapping(values)
    assert "\n" not in str(err.value)
    for text in expected:
        assert text in str(err.value)


def test_a_chain_of_other_length_takes_the_robots_pattern(tmp_path):
    one = params_from_mapping({"model": "axial", "segments": 1})
    assert (one.c_k, one.k_w, one.zeta_w) == ((0.1, 0.1), (0.6, 0.8), (0.2, 0.2))
    four = RobotParams().with_segments(4)
    assert four.k_w == (0.6, 0.8, 0.0) * 3 + (0.6, 0.8)
    assert four.zeta_w[8] == 1000.0 and len(four.c_k) == 8
    assert one.with_segments(3) == RobotParams(model="axial")
    write_params(four, DEFAULT_RANGES, tmp_path / "four.yaml")
    assert load_params(tmp_path / "four.yaml") == four
