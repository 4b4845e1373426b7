"""`--holdout`: the fit predicts conditions it did not see; impossible hold-outs are refused."""

from __future__ import annotations

import math

import pytest

from snake_msgs_py.summary import REQUIRED_COLUMNS
from snake_sim.executor import LocalExecutor
from snake_sim.fit_data import Condition, FitError
from snake_sim.fit_holdout import Prediction, held_sigma, parse_pressures, predict, split
from snake_sim.fit_solver import fit
from snake_sim.params import DEFAULT_RANGES
from snake_sim.study_plots import fit_series, plot_fit
from tests.support.figures import assert_drawn_figure
from tests.support.snake_sim_cli import refusal, run
from tests.support.summary_csv import write_summary
from tests.support.synthetic_speeds import NOISE_M_S, TAIL_FIRST, noisy_conditions, summary_rows

COLUMNS = [*REQUIRED_COLUMNS, "duration_s"]


@pytest.mark.parametrize("held_out", [0.50, 0.65], ids=["interior", "end"])
def test_held_out_conditions_are_predicted_within_three_stds(tmp_path, held_out):
    """Noisy speeds from parameters the fit is not told; fitted on the other pressures, the model
    predicts the held-out one in both directions: an interior pressure (interpolation) and the
    highest (extrapolation, 0.15 MPa beyond the fitted). Judged in trial stds (the issue's 3) and
    in standard errors of the measured mean (std / sqrt(3)): the model is off by less than 3 of
    what the mean's own noise allows."""
    conditions = noisy_conditions((0.40, 0.50, 0.65))
    fitted, held = split(conditions, [held_out], 2)
    with LocalExecutor(2) as executor:
        result = fit(fitted, ["k_A", "k_w_scale"], TAIL_FIRST, dict(DEFAULT_RANGES), executor,
                     progress=False)
        predictions = predict(result, held, executor)
    others = sorted({0.40, 0.50, 0.65} - {held_out})
    assert sorted(c.pressure_MPa for c in result.conditions) == sorted(others * 2)
    assert [(p.condition.direction, p.condition.pressure_MPa) for p in predictions] == [
        ("forward", held_out), ("reverse", held_out)]
    for p in predictions:
        assert p.sigma_m_s == NOISE_M_S
        assert p.sem_m_s == pytest.approx(NOISE_M_S / math.sqrt(3))
        assert abs(p.error_stds) < 3.0, (p, result.values)
        assert abs(p.error_sems) < 3.0, (p, result.values)
    # the prediction is the fitted model's speed there, not the measurement's
    assert all(p.model_m_s != p.condition.mean_speed_m_s for p in predictions)
    # the figure's data: the held-out points apart from the fitted, the line through both
    series = fit_series(result, predictions)
    assert [s.direction for s in series] == ["forward", "reverse"]
    for line, prediction in zip(series, predictions, strict=True):  # both forward, reverse
        assert [h[0] for h in line.held] == [held_out]
        assert line.held[0][1:] == (prediction.condition.mean_speed_m_s, NOISE_M_S,
                                    prediction.model_m_s)
        assert [f[0] for f in line.fitted] == others
        assert [x for x, _ in line.line] == sorted([*others, held_out])
        assert dict(line.line)[held_out] == prediction.model_m_s
    plot_fit(result, tmp_path / "fit.png", predictions)
    assert_drawn_figure(tmp_path / "fit.png")


def test_a_held_out_row_without_a_spread_gets_the_fits_fill():
    """n = 1 (or std 0): the median std of the fitted conditions, as the fit weighs its own; not
    of the whole file (the other held-out rows are no part of the fit)."""
    fitted = [Condition("forward", p, 3, 0.01, s) for p, s in ((0.4, 1e-4), (0.5, 2e-4),
                                                               (0.6, 3e-4))]
    alone = Condition("reverse", 0.7, 1, -0.01, math.nan)
    assert held_sigma(alone, fitted) == 2e-4
    assert held_sigma(Condition("reverse", 0.7, 3, -0.01, 9e-4), fitted) == 9e-4
    assert math.isnan(held_sigma(alone, [Condition("forward", 0.4, 1, 0.01, math.nan)] * 2))
    prediction = Prediction(alone, 2e-4, -0.0104)
    assert prediction.sem_m_s == 2e-4 and prediction.error_sems == pytest.approx(-2.0)
    assert prediction.to_json()["error_stds"] == pytest.approx(-2.0)


def test_the_printed_report_lists_each_held_out_condition(tmp_path):
    conditions = [Condition(d, p, 3, 0.004 if d == "forward" else -0.003, 4e-4, 6.0)
                  for d in ("forward", "reverse") for p in (0.40, 0.55)]
    summary = write_summary(tmp_path / "summary.csv", summary_rows(conditions), COLUMNS)
    out = run("fit", str(summary), "--fit", "k_A", "--holdout", "0.55", "--max-evaluations",
              "1", "--jobs", "1", "--plot", "fit.png", "--quiet", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    report = out.stdout.splitlines()
    start = report.index("held out, predicted by the fit (2 conditions):")
    rows = report[start + 2:start + 4]
    assert [r.split()[:3] for r in rows] == [["forward", "0.55", "MPa"],
                                             ["reverse", "0.55", "MPa"]]
    assert report[start + 4].startswith("  largest error: ")
    assert_drawn_figure(tmp_path / "fit.png")


def test_a_split_sets_aside_every_condition_at_the_pressures():
    conditions = [Condition(d, p, 3, 0.01, 0.001) for d in ("forward", "reverse")
                  for p in (0.40, 0.45, 0.50)]
    fitted, held = split(conditions, [0.45], 2)
    assert [(c.direction, c.pressure_MPa) for c in held] == [("forward", 0.45),
                                                            ("reverse", 0.45)]
    assert len(fitted) == 4 and not set(fitted) & set(held)
    assert parse_pressures("0.45, 0.5") == [0.45, 0.5]
    with pytest.raises(FitError, match="'x' is not a pressure"):
        parse_pressures("0.45,x")


@pytest.mark.parametrize(("holdout", "fit", "words"), [
    ("0.47", "k_A", ["--holdout 0.47 MPa", "no condition at that pressure", "0.4, 0.55"]),
    ("0.4,0.55", "k_A", ["leaves 0 condition(s)", "1 parameter(s)"]),
    ("0.55", "k_A,mu_tb,mu_n", ["leaves 2 condition(s)", "3 parameter(s)"]),
    ("0.55,fast", "k_A", ["'fast' is not a pressure"]),
])
def test_impossible_hold_outs_are_refused_in_one_line(tmp_path, holdout, fit, words):
    rows = [[d, p, 3, 0.01, 0.001] for d in ("forward", "reverse") for p in (0.40, 0.55)]
    summary = write_summary(tmp_path / "summary.csv", rows)
    out = run("fit", str(summary), "--fit", fit, "--holdout", holdout)
    line = refusal(out)
    for word in words:
        assert word in line
