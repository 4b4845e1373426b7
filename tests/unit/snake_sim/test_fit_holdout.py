"""`--holdout`: the fit predicts conditions it did not see; impossible hold-outs are refused."""

from __future__ import annotations

import pytest

from snake_msgs_py.summary import REQUIRED_COLUMNS
from snake_sim.executor import LocalExecutor
from snake_sim.fit_data import Condition, FitError
from snake_sim.fit_holdout import parse_pressures, predict, split
from snake_sim.fit_solver import fit
from snake_sim.params import DEFAULT_RANGES
from snake_sim.study_plots import plot_fit
from tests.support.figures import assert_drawn_figure
from tests.support.snake_sim_cli import refusal, run
from tests.support.summary_csv import write_summary
from tests.support.synthetic_speeds import NOISE_M_S, TAIL_FIRST, noisy_conditions, summary_rows

COLUMNS = [*REQUIRED_COLUMNS, "duration_s"]


def test_held_out_conditions_are_predicted_within_three_stds(tmp_path):
    """Noisy speeds from parameters the fit is not told; fitted on 0.40 and 0.65 MPa, the model
    predicts 0.50 MPa in both directions."""
    conditions = noisy_conditions((0.40, 0.50, 0.65))
    fitted, held = split(conditions, [0.50], 2)
    with LocalExecutor(2) as executor:
        result = fit(fitted, ["k_A", "k_w_scale"], TAIL_FIRST, dict(DEFAULT_RANGES), executor,
                     progress=False)
        predictions = predict(result, held, conditions, executor)
    assert sorted(c.pressure_MPa for c in result.conditions) == [0.40, 0.40, 0.65, 0.65]
    assert [(p.condition.direction, p.condition.pressure_MPa) for p in predictions] == [
        ("forward", 0.50), ("reverse", 0.50)]
    for p in predictions:
        assert abs(p.error_stds) < 3.0, (p, result.values)
        assert p.sigma_m_s == NOISE_M_S
    # the prediction is the fitted model's speed there, not the measurement's
    assert all(p.model_m_s != p.condition.mean_speed_m_s for p in predictions)
    plot_fit(result, tmp_path / "fit.png", predictions)
    assert_drawn_figure(tmp_path / "fit.png")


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
