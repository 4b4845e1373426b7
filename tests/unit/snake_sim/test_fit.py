"""`snake-sim fit`: parameters behind simulated measurements are recovered; bad input is refused."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from snake_sim.fit import Condition, FitError, read_measurements, sigmas
from snake_sim.params import RobotParams, load_params, load_ranges
from snake_sim.runs import RunSpec, run_speed
from tests.support.figures import assert_drawn_figure
from tests.support.snake_sim_cli import run

COLUMNS = ["direction", "pressure_MPa", "n", "mean_speed_m_s", "std_speed_m_s"]


def write_summary(path: Path, rows: list[list[object]], columns: list[str] = COLUMNS) -> Path:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(columns)
        w.writerows(rows)
    return path


def test_fit_recovers_the_parameters_that_made_the_speeds(tmp_path):
    """Speeds simulated with k_A = 48 and mu_tb = 0.44 are fitted from Table 1 (40, 0.5)."""
    true = RobotParams(k_A=48.0, mu_tb=0.44)
    rows: list[list[object]] = []
    for measured, simulated in (("forward", "forward"), ("reverse", "reverse-signals")):
        for pressure in (0.40, 0.65):
            speed = run_speed(RunSpec("valves", pressure, simulated, 20.0, true))
            rows.append([measured, pressure, 3, repr(speed), 5e-4, 20, "ignored"])
    summary = write_summary(tmp_path / "summary.csv", rows,
                            [*COLUMNS, "duration_s", "model_speed_m_s"])
    out = run("fit", str(summary), "--fit", "k_A,mu_tb", "--out", "fitted.yaml", "--plot",
              "fit.png", "--json", "--jobs", "2", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert set(result) >= {"params", "ci95", "rms_residual_m_s"}
    assert result["params"]["k_A"] == pytest.approx(48.0, rel=5e-3)
    assert result["params"]["mu_tb"] == pytest.approx(0.44, rel=5e-3)
    assert result["rms_residual_before_m_s"] > 1e-3
    assert result["rms_residual_m_s"] < 2e-5
    assert all(math.isfinite(v) and v >= 0 for v in result["ci95"].values())
    assert [c["residual_m_s"] for c in result["conditions"]] == pytest.approx([0] * 4, abs=5e-5)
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
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    for name in names:
        assert name in lines[0]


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
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    for name in names:
        assert name in lines[0]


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
