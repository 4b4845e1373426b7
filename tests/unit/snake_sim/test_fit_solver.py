"""The local fit: parameters behind simulated speeds come back, with intervals that cover them
and correlations that name the pair the speeds cannot tell apart; bad requests are refused."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from snake_msgs_py.summary import REQUIRED_COLUMNS, SIMULATOR_DIRECTION
from snake_sim import fit_solver
from snake_sim.executor import LocalExecutor
from snake_sim.fit_data import Condition
from snake_sim.fit_solver import condition_specs, correlation, fit, search_conditions
from snake_sim.params import DEFAULT_RANGES, RobotParams, load_params, load_ranges
from snake_sim.runs import RunSpec, run_speed
from tests.support.figures import assert_drawn_figure
from tests.support.snake_sim_cli import refusal, run
from tests.support.summary_csv import write_summary
from tests.support.synthetic_speeds import TAIL_FIRST, TRUE, noisy_conditions


@pytest.mark.slow
def test_fit_recovers_the_parameters_that_made_the_speeds(tmp_path):
    """Speeds simulated with k_A = 48 and mu_tb = 0.44 are fitted from Table 1 (40, 0.5)."""
    true = RobotParams(k_A=48.0, mu_tb=0.44)
    rows: list[list[object]] = []
    for measured, simulated in SIMULATOR_DIRECTION.items():
        for pressure in (0.40, 0.65):
            speed = run_speed(RunSpec("valves", pressure, simulated, 20.0, true))
            rows.append([measured, pressure, 3, repr(speed), 5e-4, 20, "ignored"])
    summary = write_summary(tmp_path / "summary.csv", rows,
                            [*REQUIRED_COLUMNS, "duration_s", "model_speed_m_s"])
    out = run("fit", str(summary), "--fit", "k_A,mu_tb", "--out", "fitted.yaml", "--plot",
              "fit.png", "--json", "--jobs", "2", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["params"]["k_A"] == pytest.approx(48.0, rel=5e-3)
    assert result["params"]["mu_tb"] == pytest.approx(0.44, rel=5e-3)
    assert result["rms_residual_before_m_s"] > 1e-3
    assert result["rms_residual_m_s"] < 2e-5
    assert [c["residual_m_s"] for c in result["conditions"]] == pytest.approx([0] * 4, abs=5e-5)
    matrix = np.array(result["correlation"]["matrix"])
    assert result["correlation"]["names"] == ["k_A", "mu_tb"]
    assert np.diag(matrix) == pytest.approx([1.0, 1.0])
    assert matrix == pytest.approx(matrix.T)
    assert result["optima"] == [] and result["holdout"] == []
    # the fit reports each iterate on stderr; the progress line itself depends on wall time
    # (at most once a second) and is tested in test_executor
    assert "RMS" in out.stderr
    # the written file is complete: it loads as parameters (as --params and robot_params do)
    fitted = load_params(tmp_path / "fitted.yaml")
    assert fitted == RobotParams(k_A=result["params"]["k_A"], mu_tb=result["params"]["mu_tb"])
    assert load_ranges(tmp_path / "fitted.yaml") == load_ranges(None)
    assert_drawn_figure(tmp_path / "fit.png")
    again = run("run", "--drive", "valves", "--pressure", "0.65", "--duration", "20",
                "--params", "fitted.yaml", "--json", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)["speed_m_s"] == pytest.approx(
        float(str(rows[1][3])), abs=5e-5)


@pytest.mark.slow
def test_the_interval_covers_the_truth_and_k_A_and_k_w_are_named_correlated():
    """Noisy speeds from k_A 55, k_w x 1.7, fitted from 40 and x 1: the speeds see the bending
    k_A * P achieves against the joint springs, so the two move together.

    A 95 % interval misses the truth in one noise draw of twenty, more where the speeds are
    rough in the parameters (at 0.65 MPa a difference quotient over 0.1 of k_A varies by about
    5 %), so one draw cannot hold it: of five draws (seeds 1 to 5) at most one may miss, and
    none by more than twice the interval (measured: three of seeds 1 to 8 miss, by 1.03 to
    1.38 times)."""
    misses = 0
    with LocalExecutor(2) as executor:
        results = [fit(noisy_conditions((0.40, 0.50, 0.65), seed=seed), ["k_A", "k_w_scale"],
                       TAIL_FIRST, dict(DEFAULT_RANGES), executor, progress=False)
                   for seed in range(1, 6)]
    for seed, result in enumerate(results, start=1):
        for name, value in TRUE.items():
            off = abs(result.values[name] - value) / result.ci95[name]
            assert off <= 2.0, (seed, name, result.values, result.ci95)
            assert result.ci95[name] < 0.5 * value  # an interval that says something
        misses += any(abs(result.values[n] - v) > result.ci95[n] for n, v in TRUE.items())
    assert misses <= 1
    r = result.correlation[0, 1]
    assert r > 0.9, result.correlation
    [(a, b, named)] = result.correlated_pairs()
    assert (a, b) == ("k_A", "k_w_scale") and named == pytest.approx(r)


def test_correlation_of_a_covariance_and_of_a_variable_without_variance():
    cov = np.array([[4.0, 1.8, 0.0], [1.8, 1.0, 0.0], [0.0, 0.0, 9.0]])
    assert correlation(cov) == pytest.approx(np.array([[1, 0.9, 0], [0.9, 1, 0], [0, 0, 1]]))
    singular = correlation(np.full((2, 2), math.inf))
    assert np.isnan(singular).all()


def good_rows() -> list[list[object]]:
    return [["forward", 0.40, 3, 0.01, 0.001], ["reverse", 0.40, 3, 0.008, 0.002]]


@pytest.mark.parametrize(("args", "names"), [
    (["--fit", "k_A,wheels"], ["--fit", "'wheels'", "k_A"]),
    (["--fit", "k_w"], ["--fit", "'k_w'", "k_w_scale"]),
    (["--fit", "k_A,mu_tb,mu_n"], ["2 condition(s)", "3 fitted parameter(s)"]),
    (["--fit", "period"], ["'period'", "no physical range"]),
    (["--fit", "k_A,k_A"], ["k_A named more than once"]),
])
def test_bad_fit_requests_are_refused_in_one_line(tmp_path, args, names):
    summary = write_summary(tmp_path / "summary.csv", good_rows())
    out = run("fit", str(summary), *args)
    line = refusal(out)
    for name in names:
        assert name in line


def _k_a_conditions(duration: float) -> list[Condition]:
    """Forward and reverse at 0.40 and 0.60 MPa, made by the model at k_A = 70 N/MPa, with
    the noise of a 3-trial mean (seeded) so that the intervals mean something."""
    true = RobotParams(k_A=70.0)
    noise = np.random.default_rng(3).normal(0.0, 2e-4 / math.sqrt(3), 4)
    cells = [(d, s, p) for d, s in (("forward", "forward"), ("reverse", "reverse-signals"))
             for p in (0.40, 0.60)]
    return [Condition(d, p, 3, run_speed(RunSpec("valves", p, s, duration, true)) + float(e),
                      2e-4, duration) for (d, s, p), e in zip(cells, noise, strict=True)]


@pytest.mark.slow
def test_the_search_with_short_runs_ends_where_the_own_durations_do():
    """12 s conditions: the search runs 8 s (2 warm-up periods and 2 more), and its answer is
    checked, and reported, at 12 s: the same values as a fit with 12 s runs throughout."""
    conditions = _k_a_conditions(12.0)
    with LocalExecutor(2) as executor:
        searched = fit(conditions, ["k_A"], RobotParams(), dict(DEFAULT_RANGES), executor,
                       progress=False)
        throughout = fit(conditions, ["k_A"], RobotParams(), dict(DEFAULT_RANGES), executor,
                         progress=False, search=False)
    assert searched.search_s == 8.0 and throughout.search_s is None
    assert "searched with 8 s runs" in searched.message
    assert abs(searched.values["k_A"] - 70.0) <= searched.ci95["k_A"] < 5.0
    assert abs(searched.values["k_A"] - throughout.values["k_A"]) < 0.1 * searched.ci95["k_A"]
    assert searched.ci95["k_A"] == pytest.approx(throughout.ci95["k_A"], rel=0.1)
    # what it reports is the model at the conditions' own duration, run afresh
    again = [run_speed(spec) for spec in condition_specs(conditions, searched.params)]
    assert searched.model_after == pytest.approx(again, abs=1e-12)
    before = [run_speed(spec) for spec in condition_specs(conditions, RobotParams())]
    assert searched.model_before == pytest.approx(before, abs=1e-12)


def test_a_search_the_own_durations_disagree_with_is_continued_with_them(monkeypatch):
    """If the own durations' speeds differed from the short runs' (here: a tolerance below
    zero makes every difference too large), the fit goes on with the own durations."""
    monkeypatch.setattr(fit_solver, "SAME_SPEEDS", -1.0)
    with LocalExecutor(2) as executor:
        result = fit(_k_a_conditions(12.0), ["k_A"], RobotParams(), dict(DEFAULT_RANGES),
                     executor, progress=False)
    assert "searched with" not in result.message
    assert abs(result.values["k_A"] - 70.0) <= result.ci95["k_A"]


def test_conditions_no_longer_than_the_search_are_fitted_without_one():
    assert search_conditions(_k_a_conditions(8.0), RobotParams().period) is None
    short = search_conditions(_k_a_conditions(12.0), RobotParams().period)
    assert short is not None and [c.duration_s for c in short] == [8.0] * 4
