"""`snake-sim sensitivity`: indices that separate parameters that matter from ones that cannot."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from snake_sim.executor import LocalExecutor
from snake_sim.params import DEFAULT_RANGES, RobotParams, with_study_values
from snake_sim.runs import RunSpec, run_speed
from snake_sim.sensitivity import (
    SensitivityError,
    SensitivityResult,
    build_problem,
    output_names,
    run_study,
    trend_lines,
)
from tests.support.figures import assert_drawn_figure
from tests.support.snake_sim_cli import run


def test_morris_through_the_command_line(tmp_path):
    """Under the tanh drive k_A (a valve-drive parameter) cannot move the speed; mu_tb does."""
    out = run("sensitivity", "--drive", "tanh", "--levels", "20", "30", "--directions",
              "forward", "reverse-friction", "--vary", "mu_tb,k_A", "--trajectories", "2",
              "--duration", "6", "--csv", "s.csv", "--plot", "s.png", "--json", "--jobs", "2",
              cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["samples"] == 2 * 3 and result["runs"] == 6 * 4
    speeds = "forward 20 N"
    assert result["indices"][speeds]["k_A"]["mu_star"] == 0.0
    assert result["indices"][speeds]["mu_tb"]["mu_star"] > 1e-4
    assert set(result["indices"]) == {
        "forward 20 N", "forward 30 N", "reverse-friction 20 N", "reverse-friction 30 N",
        "rise forward 20-30 N", "rise reverse-friction 20-30 N",
        "gap forward-reverse-friction 20 N", "gap forward-reverse-friction 30 N"}
    with open(tmp_path / "s.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 6
    first = rows[0]
    params = with_study_values(RobotParams(), {"mu_tb": float(first["mu_tb"]),
                                               "k_A": float(first["k_A"])})
    direct = run_speed(RunSpec("tanh", 30.0, "reverse-friction", 6.0, params))
    assert float(first["reverse-friction 30 N"]) == pytest.approx(direct, rel=1e-7, abs=1e-9)
    gap = float(first["forward 30 N"]) - float(first["reverse-friction 30 N"])
    assert float(first["gap forward-reverse-friction 30 N"]) == pytest.approx(gap, abs=1e-8)
    assert_drawn_figure(tmp_path / "s.png")


def test_sobol_indices_of_a_parameter_that_does_nothing_are_zero():
    with LocalExecutor(2) as executor:
        result = run_study("tanh", [20.0], ["forward"], ["chamber_lag", "k_w_scale"],
                           DEFAULT_RANGES, RobotParams(), executor, method="sobol",
                           samples=4, duration=6.0, progress=False)
    assert result.runs == 4 * (2 + 2)
    table = result.indices["forward 20 N"]
    assert table["chamber_lag"]["ST"] == pytest.approx(0.0, abs=1e-12)
    assert table["k_w_scale"]["ST"] > 0.1


def test_log_ranges_are_sampled_in_log10():
    problem = build_problem(["v_s", "k_A"], DEFAULT_RANGES)
    assert problem["bounds"] == [[-4.0, -2.0], [10.0, 120.0]]


@pytest.mark.parametrize(("names", "message"), [
    (["k_A", "wheels"], "unknown parameter 'wheels'"),
    (["k_A"], "at least two"),
    (["k_A", "period"], "'period' has no physical range"),
])
def test_bad_variables_are_refused(names, message):
    with pytest.raises(SensitivityError, match=message):
        build_problem(names, DEFAULT_RANGES)


def test_outputs_name_each_speed_rise_and_gap():
    names = [n for n, _ in output_names(
        [("forward", 0.4), ("forward", 0.55), ("forward", 0.65), ("reverse-signals", 0.4)],
        "MPa")]
    assert names == ["forward 0.4 MPa", "forward 0.55 MPa", "forward 0.65 MPa",
                     "reverse-signals 0.4 MPa", "rise forward 0.4-0.55 MPa",
                     "rise forward 0.55-0.65 MPa", "rise forward 0.4-0.65 MPa",
                     "gap forward-reverse-signals 0.4 MPa"]


def test_bad_command_lines_give_one_line(tmp_path):
    for args, word in ((["--vary", "k_A,nope"], "'nope'"),
                       (["--range", "k_A=5"], "--range 'k_A=5'"),
                       (["--range", "k_A=80:20"], "low < high"),
                       (["--method", "sobol", "--samples", "6"], "power of 2")):
        out = run("sensitivity", *args)
        assert out.returncode == 2, (args, out.stderr)
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1 and word in lines[0], (args, out.stderr)


def test_the_trend_is_counted_in_both_readings_of_the_reverse():
    """Tail first: reverse < 0 with |reverse| rising below forward; head first: reverse > 0."""
    conditions = [("forward", 0.4), ("forward", 0.65), ("reverse-signals", 0.4),
                  ("reverse-signals", 0.65)]
    outs = output_names(conditions, "MPa")
    speeds = np.array([[0.010, 0.014, -0.009, -0.012],   # tail first, forward slightly ahead
                       [0.010, 0.014, 0.009, 0.012],     # head first, forward slightly ahead
                       [0.010, 0.014, -0.003, -0.004],   # tail first, forward far ahead
                       [0.010, 0.014, -0.012, -0.011],   # tail first, |reverse| falls
                       [0.010, 0.009, -0.005, -0.006],   # forward falls
                       [-0.002, 0.004, -0.001, -0.002],  # forward tail first at 0.4 MPa
                       [0.010, 0.014, 0.011, 0.012]])    # head first, reverse ahead at 0.4
    values = np.column_stack([speeds[:, how[1]] if how[0] == "speed"
                              else speeds[:, how[1]] - speeds[:, how[2]] for _, how in outs])
    result = SensitivityResult("morris", "valves", ["k_A", "mu_n"], {}, conditions,
                               [n for n, _ in outs], np.arange(14.0).reshape(7, 2), values, {},
                               28, 0.0)
    assert result.trends() == {"reverse-signals": {"tail-first": 2, "head-first": 1}}
    assert result.trends(0.5) == {"reverse-signals": {"tail-first": 1, "head-first": 1}}
    assert result.to_json()["with_the_wave"] == {"reverse-signals": "tail-first"}
    lines = trend_lines(result)
    assert len(lines) == 4  # each reading, and the span of its samples
    assert "read tail-first" in lines[0] and "2 of 7 samples" in lines[0]
    assert lines[1] == "  those samples span: k_A 0-4, mu_n 1-5"  # rows 1 and 3
    assert "with its wave" in lines[0] and "with its wave" not in lines[2]
    assert "read head-first" in lines[2] and lines[3] == "  those samples span: k_A 2-2, mu_n 3-3"
    assert result.to_json()["trend_both_with_the_wave"] == 0  # one reverse direction only


def test_both_claims_at_once_need_each_reverse_with_its_wave():
    """Fig. 4 (reverse-friction head first) and Fig. 12 (reverse-signals tail first) together."""
    conditions = [("forward", 20.0), ("forward", 40.0), ("reverse-friction", 20.0),
                  ("reverse-friction", 40.0), ("reverse-signals", 20.0),
                  ("reverse-signals", 40.0)]
    outs = output_names(conditions, "N")
    speeds = np.array([[0.010, 0.014, 0.004, 0.006, -0.008, -0.012],  # both claims
                       [0.010, 0.014, -0.004, -0.006, -0.008, -0.012],  # Fig. 12 only
                       [0.010, 0.014, 0.004, 0.006, 0.008, 0.012]])  # Fig. 4 only
    values = np.column_stack([speeds[:, how[1]] if how[0] == "speed"
                              else speeds[:, how[1]] - speeds[:, how[2]] for _, how in outs])
    result = SensitivityResult("morris", "tanh", ["mu_n", "k_w_scale"], {}, conditions,
                               [n for n, _ in outs], np.array([[1.0, 2.0], [0.5, 1.0],
                                                               [0.8, 3.0]]), values, {}, 18, 0.0)
    assert list(result.both_with_the_wave()) == [True, False, False]
    assert result.trends()["reverse-friction"] == {"tail-first": 1, "head-first": 2}
    assert trend_lines(result)[-1] == "  those samples span: mu_n 1-1, k_w_scale 2-2"
