"""Parameters: the shipped file is Table 1, and bad values are refused by name."""

from pathlib import Path

import pytest

from snake_sim.params import ParameterError, RobotParams, load_params, params_from_mapping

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
