"""The printed fit: every strongly correlated pair named in one line, the matrix, the optima."""

from __future__ import annotations

import numpy as np

from snake_sim.fit_data import Condition
from snake_sim.fit_report import correlation_line, format_optima, format_result
from snake_sim.fit_solver import FitResult
from snake_sim.fit_starts import Optimum
from snake_sim.params import DEFAULT_RANGES, RobotParams

NAMES = ["k_A", "k_w_scale", "mu_n"]


def result(correlation: np.ndarray, chi2_offset: float = 0.0) -> FitResult:
    conditions = [Condition("forward", p, 3, 0.01, 0.001) for p in (0.4, 0.5, 0.6, 0.65)]
    after = [0.01 + 0.001 * chi2_offset] * 4
    return FitResult(NAMES, {"k_A": 45.0, "k_w_scale": 1.8, "mu_n": 0.9},
                     {n: 1.0 for n in NAMES}, correlation, {"k_A": 40.0, "k_w_scale": 1.0,
                                                            "mu_n": 0.5},
                     {n: DEFAULT_RANGES[n] for n in NAMES}, conditions, [0.001] * 4, True,
                     [0.02] * 4, after, RobotParams(), 40, 1.0, "converged")


def test_every_pair_above_0_9_is_named_in_one_line():
    r = np.array([[1.0, 0.97, -0.93], [0.97, 1.0, -0.5], [-0.93, -0.5, 1.0]])
    line = correlation_line(result(r))
    assert "\n" not in line
    assert line.startswith("k_A and k_w_scale move together (+0.97); "
                           "k_A and mu_n move opposite (-0.93): the data fix one combination")
    assert "k_w_scale and mu_n" not in line
    weak = np.array([[1.0, 0.5, 0.0], [0.5, 1.0, 0.89], [0.0, 0.89, 1.0]])
    assert correlation_line(result(weak)).startswith("no pair correlated above 0.9")
    text = format_result(result(r), {"k_A": "N/MPa"}).splitlines()
    row = next(line for line in text if line.strip().startswith("k_w_scale") and "+" in line
               and "=" not in line)
    assert row.split()[1:] == ["+0.97", "+1.00", "-0.50"]


def test_the_optima_are_listed_lowest_first_and_a_worse_file_optimum_is_said():
    r = np.eye(3)
    low, high = result(r, 0.0), result(r, 2.0)
    text = format_optima([Optimum(low, 2, False), Optimum(high, 1, True)], 2).splitlines()
    assert text[0] == "distinct optima of 3 local fits (the file's values and 2 Sobol starts): 2"
    assert text[1].startswith("  1. chi2 0, RMS 0.000 mm/s") and "ended 2 of 3 fits)" in text[1]
    assert "including the file's" in text[2]
    assert "ended in a worse optimum" in text[3]
