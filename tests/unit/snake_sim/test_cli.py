"""`snake-sim` through its installed console script, as a user runs it."""

import csv
import json

import pytest

from snake_sim.axial_snake import AXIAL_DEFAULT_DT
from snake_sim.params import RobotParams
from snake_sim.simulate import run_tanh, run_valves
from tests.support.figures import assert_drawn_figure
from tests.support.snake_sim_cli import run


def test_run_writes_csv_plot_and_json(tmp_path):
    out = run("run", "--amplitude", "20", "--duration", "6", "--direction", "forward",
              "--csv", str(tmp_path / "run.csv"), "--plot", str(tmp_path / "run.png"), "--json")
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["speed_m_s"] == pytest.approx(run_tanh(20.0, 6.0).speed_m_s, rel=1e-12)
    with open(tmp_path / "run.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t", "com_x", "com_y"] + [f"theta_{i}" for i in range(1, 10)]
    assert len(rows) == 1 + 601 and rows[1][0] == "0.00" and rows[-1][0] == "6.00"
    assert float(rows[-1][1]) == pytest.approx(summary["com_final"][0], rel=1e-8)
    assert_drawn_figure(tmp_path / "run.png")


@pytest.mark.slow
def test_valve_drive_through_the_command_line():
    out = run("run", "--drive", "valves", "--pressure", "0.55", "--duration", "8",
              "--direction", "reverse-signals", "--json")
    assert out.returncode == 0, out.stderr
    expected = run_valves(0.55, 8.0, "reverse-signals").speed_m_s
    assert json.loads(out.stdout)["speed_m_s"] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(("args", "names"), [
    (["run", "--direction", "sideways"], ["--direction", "'sideways'", "reverse-signals"]),
    (["run", "--amplitude", "-3"], ["--amplitude", "-3", ">= 0 N"]),
    (["run", "--pressure", "2", "--drive", "valves"], ["pressure = 2.0 MPa", "0 to 0.9 MPa"]),
    (["run", "--duration", "abc"], ["--duration", "'abc'", "> 0 s"]),
    (["sweep", "--jobs", "0"], ["--jobs = 0", ">= 1"]),
    (["run", "--params", "/nonexistent/robot.yaml"], ["/nonexistent/robot.yaml"]),
])
def test_bad_arguments_give_one_line_and_exit_2(args, names):
    out = run(*args)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    for name in names:
        assert name in lines[0]


def test_sweep_writes_csv_and_plot(tmp_path):
    out = run("sweep", "--amplitudes", "10", "20", "--duration", "6", "--jobs", "2",
              "--csv", "s.csv", "--plot", "s.png", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "[4/4]" in out.stderr  # progress
    with open(tmp_path / "s.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["direction"], r["amplitude_N"]) for r in rows] == [
        ("forward", "10"), ("forward", "20"), ("reverse-friction", "10"),
        ("reverse-friction", "20")]
    assert float(rows[1]["speed_m_s"]) == pytest.approx(run_tanh(20.0, 6.0).speed_m_s)
    assert_drawn_figure(tmp_path / "s.png")


SECTION_3_2 = ("run", "--model", "axial", "--segments", "1", "--mode", "peristaltic",
               "--drive", "valves", "--pressure", "0.55", "--duration", "60", "--json")


@pytest.mark.slow
def test_the_papers_section_3_2_test_one_actuator_in_peristalsis(tmp_path):
    """One actuator, both chambers filled and vented together: head first with the scales
    (mu_tf < mu_tb), less than a tenth of that with isotropic tangential friction, tail first
    with the scales reversed."""
    iso = tmp_path / "iso.yaml"
    iso.write_text("mu_tf: 0.5\nmu_tb: 0.5\n", encoding="utf-8")
    speeds = {}
    for name, extra in (("scales", []), ("isotropic", ["--params", str(iso)]),
                        ("reversed", ["--direction", "reverse-friction"])):
        out = run(*SECTION_3_2, *extra)
        assert out.returncode == 0, out.stderr
        summary = json.loads(out.stdout)
        assert (summary["model"], summary["segments"], summary["mode"]) == (
            "axial", 1, "peristaltic")
        speeds[name] = summary["speed_m_s"]
    assert speeds["scales"] > 0
    assert abs(speeds["isotropic"]) < 0.1 * speeds["scales"]
    assert speeds["reversed"] < 0


def test_segments_other_than_three_are_refused_for_the_prb_model():
    out = run("run", "--segments", "1", "--duration", "6")
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1
    assert "segments = 1" in out.stderr and "model: axial" in out.stderr


def test_each_model_takes_its_own_default_step_and_dt_overrides_it():
    """The axial model's default (error-controlled steps up to 2.5 ms) reaches the run (the
    same speed as run_valves's default); --dt sets a fixed step; the prb model keeps 1 ms."""
    args = ("run", "--model", "axial", "--drive", "valves", "--pressure", "0.55",
            "--duration", "6", "--json")
    axial = json.loads(run(*args).stdout)
    told = json.loads(run(*args, "--dt", "0.001").stdout)
    prb = json.loads(run("run", "--duration", "6", "--json").stdout)
    assert (axial["dt_s"], told["dt_s"], prb["dt_s"]) == (AXIAL_DEFAULT_DT, 1e-3, 1e-3)
    assert (axial["dt_controlled"], told["dt_controlled"], prb["dt_controlled"]) == (
        True, False, False)
    params = RobotParams(model="axial")
    assert axial["speed_m_s"] == pytest.approx(
        run_valves(0.55, 6.0, params=params).speed_m_s, rel=1e-12)
    assert told["speed_m_s"] == pytest.approx(
        run_valves(0.55, 6.0, params=params, dt=1e-3).speed_m_s, rel=1e-12)
    assert axial["speed_m_s"] != told["speed_m_s"]
