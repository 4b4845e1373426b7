"""`--starts N`: further local fits from a Sobol design; the report lists the distinct optima."""

from __future__ import annotations

import json

import pytest

from snake_msgs_py.summary import DURATION_COLUMN, REQUIRED_COLUMNS
from snake_sim.fit_data import FitError
from snake_sim.fit_solver import Scaled
from snake_sim.fit_starts import sobol_starts
from snake_sim.params import DEFAULT_RANGES, RobotParams, write_params
from snake_sim.runs import RunSpec, run_speed
from tests.support.snake_sim_cli import refusal, run
from tests.support.summary_csv import write_summary
from tests.support.synthetic_speeds import TAIL_FIRST, TRUE, noisy_conditions, summary_rows


def test_the_starts_spread_over_the_ranges_in_the_scaled_variables():
    starts = sobol_starts(["k_A", "k_w_scale"], DEFAULT_RANGES, 8, seed=3)
    assert len(starts) == 8 and starts != sobol_starts(["k_A", "k_w_scale"], DEFAULT_RANGES, 8)
    for name in ("k_A", "k_w_scale"):
        z = sorted(Scaled(name, DEFAULT_RANGES[name]).to_z(s[name]) for s in starts)
        # a Sobol design of 8 points puts one in each eighth of every variable's range
        assert [int(x * 8) for x in z] == list(range(8)), (name, z)


def test_fits_from_every_start_find_the_one_optimum(tmp_path):
    """k_A alone is identifiable from forward and reverse speeds: every fit ends at the truth."""
    true = RobotParams(k_A=70.0)
    rows = [[d, p, 3, repr(run_speed(RunSpec("valves", p, s, 6.0, true))), 2e-4, 6]
            for d, s in (("forward", "forward"), ("reverse", "reverse-signals"))
            for p in (0.40, 0.60)]
    summary = write_summary(tmp_path / "summary.csv", rows,
                            [*REQUIRED_COLUMNS, DURATION_COLUMN])
    out = run("fit", str(summary), "--fit", "k_A", "--starts", "2", "--json", "--jobs", "2",
              "--quiet", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["params"]["k_A"] == pytest.approx(70.0, rel=5e-3)
    [optimum] = result["optima"]
    assert optimum["found_by"] == 3 and optimum["from_file"]
    assert optimum["params"]["k_A"] == pytest.approx(70.0, rel=5e-3)
    text = run("fit", str(summary), "--fit", "k_A", "--starts", "1", "--max-evaluations", "1",
               "--jobs", "1", "--quiet", cwd=tmp_path)
    assert text.returncode == 0, text.stderr
    assert "distinct optima of 2 local fits (the file's values and 1 Sobol starts)" in text.stdout


@pytest.mark.slow
def test_a_start_finds_the_optimum_the_fit_from_a_far_file_misses(tmp_path):
    """Found by looking (docs/studies.md): from a parameter file with k_A at the top of its range
    (120 N/MPa), the fit of k_A and k_w_scale to the tests' synthetic tail-first speeds stops
    where it started, chi^2 in the thousands; the first Sobol start (seed 1) ends at the truth,
    and the result is that optimum, the file's listed as the worse."""
    summary = write_summary(tmp_path / "summary.csv", summary_rows(noisy_conditions((0.40, 0.65))),
                            [*REQUIRED_COLUMNS, DURATION_COLUMN])
    write_params(TAIL_FIRST.replace(k_A=120.0), DEFAULT_RANGES, tmp_path / "far.yaml")
    out = run("fit", str(summary), "--fit", "k_A,k_w_scale", "--params", "far.yaml",
              "--starts", "1", "--json", "--jobs", "2", "--quiet", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    best, worse = result["optima"]
    assert worse["from_file"] and not best["from_file"]
    assert worse["params"]["k_A"] > 100.0 and worse["chi2"] > 100 * best["chi2"]
    assert result["params"] == best["params"]
    assert best["params"]["k_A"] == pytest.approx(TRUE["k_A"], rel=0.05)
    assert best["params"]["k_w_scale"] == pytest.approx(TRUE["k_w_scale"], rel=0.05)


@pytest.mark.parametrize("starts", ["0", "-3"])
def test_no_starts_or_fewer_are_refused_in_one_line(tmp_path, starts):
    summary = write_summary(tmp_path / "summary.csv", [["forward", 0.4, 3, 0.01, 0.001]])
    out = run("fit", str(summary), "--fit", "k_A", "--starts", starts)
    line = refusal(out)
    assert f"--starts = {starts}: allowed is a whole number >= 1" in line
    with pytest.raises(FitError, match="--starts"):
        sobol_starts(["k_A"], DEFAULT_RANGES, int(starts))
