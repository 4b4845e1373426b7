"""The fit's reader: summary.csv's conditions and their weights; bad files refused in one line."""

from __future__ import annotations

import math

import pytest

from snake_msgs_py.summary import REQUIRED_COLUMNS
from snake_sim.fit_data import Condition, FitError, read_measurements, sigmas
from tests.support.snake_sim_cli import refusal, run
from tests.support.summary_csv import write_summary

COLUMNS = list(REQUIRED_COLUMNS)


@pytest.mark.parametrize(("columns", "rows", "names"), [
    (["direction", "pressure_MPa", "n", "mean_speed_m_s"], [["forward", 0.4, 3, 0.01]],
     ["missing column(s) std_speed_m_s"]),
    (["dir", "P"], [["forward", 0.4]], ["direction, pressure_MPa, n, mean_speed_m_s"]),
    (COLUMNS, [["sideways", 0.4, 3, 0.01, 0.001]], ["line 2", "direction = 'sideways'"]),
    (COLUMNS, [["forward", 1.5, 3, 0.01, 0.001]], ["line 2", "pressure_MPa = '1.5'", "0.9 MPa"]),
    (COLUMNS, [["forward", 0.4, 0, 0.01, 0.001]], ["n = '0'", ">= 1"]),
    ([*COLUMNS, "duration_s"], [["forward", 0.4, 3, 0.01, 0.001, 4]],
     ["duration_s = 4 s", "at least 6 s"]),
    (COLUMNS, [], ["no conditions"]),
])
def test_bad_measurement_files_are_refused_in_one_line(tmp_path, columns, rows, names):
    summary = write_summary(tmp_path / "summary.csv", rows, columns)
    out = run("fit", str(summary), "--fit", "k_A")
    line = refusal(out)
    for name in names:
        assert name in line


def test_a_missing_measurement_file_is_named(tmp_path):
    out = run("fit", str(tmp_path / "nope.csv"), "--fit", "k_A")
    assert out.returncode == 2 and "nope.csv" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_reading_defaults_duration_maps_reverse_and_ignores_other_columns(tmp_path):
    path = write_summary(tmp_path / "s.csv", [
        ["forward", 0.55, 3, 0.0123, 0.001, "", 0.02],
        ["reverse", 0.40, 1, 0.0050, "", 30, 0.01]],
        [*COLUMNS, "duration_s", "model_speed_m_s"])
    forward, reverse = read_measurements(path)
    assert forward == Condition("forward", 0.55, 3, 0.0123, 0.001, 60.0)
    assert reverse.sim_direction == "reverse-signals" and reverse.duration_s == 30.0
    assert math.isnan(reverse.std_speed_m_s)
    with pytest.raises(FitError, match="std_speed_m_s"):
        read_measurements(write_summary(tmp_path / "t.csv", [["forward", 0.4, 3, 0.01, ""]]))


def test_conditions_without_a_spread_get_the_median_std():
    conditions = [Condition("forward", 0.4, 3, 0.01, 0.001), Condition("forward", 0.5, 3, 0.01,
                  0.003), Condition("forward", 0.6, 3, 0.01, 0.002),
                  Condition("reverse", 0.4, 1, 0.01, math.nan),
                  Condition("reverse", 0.5, 3, 0.01, 0.0)]
    sigma, weighted = sigmas(conditions)
    assert weighted and list(sigma) == [0.001, 0.003, 0.002, 0.002, 0.002]
    sigma, weighted = sigmas([Condition("forward", 0.4, 1, 0.01, math.nan)])
    assert not weighted and list(sigma) == [1.0]
