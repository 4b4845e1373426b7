"""`--holdout`: the fit predicts conditions it did not see; impossible hold-outs are refused."""

from __future__ import annotations

import json

import pytest

from snake_msgs_py.summary import REQUIRED_COLUMNS
from snake_sim.fit_data import Condition, FitError
from snake_sim.fit_holdout import parse_pressures, split
from tests.support.figures import assert_drawn_figure
from tests.support.snake_sim_cli import refusal, run
from tests.support.summary_csv import write_summary
from tests.support.synthetic_speeds import TAIL_FIRST, noisy_conditions, summary_rows

COLUMNS = [*REQUIRED_COLUMNS, "duration_s"]


def test_held_out_conditions_are_predicted_within_three_stds(tmp_path):
    """Noisy speeds from parameters the fit is not told; fitted on 0.40, 0.50 and 0.65 MPa,
    the model predicts 0.45 and 0.55 MPa in both directions."""
    summary = write_summary(tmp_path / "summary.csv",
                            summary_rows(noisy_conditions((0.40, 0.45, 0.50, 0.55, 0.65))),
                            COLUMNS)
    (tmp_path / "base.yaml").write_text(f"robot:\n  mu_n: {TAIL_FIRST.mu_n}\n"
                                        f"  mu_tf: {TAIL_FIRST.mu_tf}\n")
    out = run("fit", str(summary), "--fit", "k_A,k_w_scale", "--params", "base.yaml",
              "--holdout", "0.45,0.55", "--plot", "fit.png", "--json", "--jobs", "2",
              "--quiet", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert sorted({c["pressure_MPa"] for c in result["conditions"]}) == [0.40, 0.50, 0.65]
    held = result["holdout"]
    assert sorted((h["direction"], h["pressure_MPa"]) for h in held) == [
        ("forward", 0.45), ("forward", 0.55), ("reverse", 0.45), ("reverse", 0.55)]
    for h in held:
        assert abs(h["error_stds"]) < 3.0, h
        assert h["error_stds"] == pytest.approx(
            (h["model_m_s"] - h["measured_m_s"]) / h["sigma_m_s"])
    assert_drawn_figure(tmp_path / "fit.png")


def test_the_printed_report_lists_each_held_out_condition(tmp_path):
    conditions = [Condition(d, p, 3, 0.004 if d == "forward" else -0.003, 4e-4, 6.0)
                  for d in ("forward", "reverse") for p in (0.40, 0.55)]
    summary = write_summary(tmp_path / "summary.csv", summary_rows(conditions), COLUMNS)
    out = run("fit", str(summary), "--fit", "k_A", "--holdout", "0.55", "--max-evaluations",
              "2", "--jobs", "1", "--quiet", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    report = out.stdout.splitlines()
    start = report.index("held out, predicted by the fit (2 conditions):")
    rows = report[start + 2:start + 4]
    assert [r.split()[:3] for r in rows] == [["forward", "0.55", "MPa"],
                                             ["reverse", "0.55", "MPa"]]
    assert report[start + 4].startswith("  largest error: ")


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
