"""Physical ranges in the parameter file, study variables, and complete files written back."""

from pathlib import Path

import pytest

from snake_sim.params import (
    DEFAULT_RANGES,
    ParameterError,
    Range,
    RobotParams,
    load_params,
    load_ranges,
    study_value,
    with_study_values,
    write_params,
)

CONFIG = Path(__file__).resolve().parents[3] / "config" / "robot.yaml"


def test_the_shipped_file_carries_the_default_ranges():
    assert load_ranges(CONFIG) == DEFAULT_RANGES
    assert load_ranges(None) == DEFAULT_RANGES
    assert DEFAULT_RANGES["v_s"] == Range(1e-4, 1e-2, log=True)
    for name, rng in DEFAULT_RANGES.items():
        value = study_value(RobotParams(), name)
        assert rng.low <= value <= rng.high, name  # Table 1 lies inside its ranges


@pytest.mark.parametrize(("ranges", "message"), [
    ("  k_A: [80, 20]", r"ranges\.k_A = \[80, 20\]: allowed is \[low, high\]"),
    ("  wheels: [1, 2]", r"ranges\.wheels: unknown parameter"),
    ("  mu_n: [-1, 2]", r"ranges\.mu_n\[0\] = -1\.0: allowed is a number >= 0"),
    ("  v_s: [0, 0.01, log]", r"a log range needs low > 0"),
    ("  k_w_scale: [0, 2]", r"factor range with low > 0"),
    ("  k_A: [10, 20, linear]", r"\[low, high, log\]"),
])
def test_bad_ranges_are_refused_by_name(tmp_path, ranges, message):
    path = tmp_path / "r.yaml"
    path.write_text(f"robot:\n  k_A: 40\nranges:\n{ranges}\n")
    with pytest.raises(ParameterError, match=message):
        load_params(path)  # the whole file is refused, as the simulation node would
    with pytest.raises(ParameterError, match=message):
        load_ranges(path)


def test_a_file_overrides_some_ranges_and_keeps_the_rest(tmp_path):
    path = tmp_path / "r.yaml"
    path.write_text("robot:\n  k_A: 40\nranges:\n  k_A: [20, 60]\n")
    ranges = load_ranges(path)
    assert ranges["k_A"] == Range(20.0, 60.0) and ranges["mu_n"] == DEFAULT_RANGES["mu_n"]
    assert load_params(path) == RobotParams()


def test_list_parameters_vary_as_one_factor():
    p = with_study_values(RobotParams(), {"k_w_scale": 2.0, "k_A": 55.0})
    assert p.k_w == (1.2, 1.6, 0.0, 1.2, 1.6, 0.0, 1.2, 1.6) and p.k_A == 55.0
    # a scale's current value is 1 (the file's list as it is), and scales compose
    assert study_value(p, "k_w_scale") == 1.0
    halved = with_study_values(p, {"k_w_scale": 0.5})
    assert halved.k_w == (0.6, 0.8, 0.0, 0.6, 0.8, 0.0, 0.6, 0.8)
    with pytest.raises(ParameterError, match="unknown parameter 'k_w'"):
        with_study_values(RobotParams(), {"k_w": 2.0})


def test_a_written_file_loads_back_exactly(tmp_path):
    params = RobotParams(k_A=51.234567890123, v_s=1e-05, mu_tb=0.4, c_k=(0.3,) * 6)
    ranges = {**DEFAULT_RANGES, "k_A": Range(5.0, 99.5)}
    write_params(params, ranges, tmp_path / "p.yaml", "fitted\nby a test")
    text = (tmp_path / "p.yaml").read_text()
    assert text.startswith("# fitted\n# by a test\nrobot:\n")
    assert load_params(tmp_path / "p.yaml") == params
    assert load_ranges(tmp_path / "p.yaml") == ranges
