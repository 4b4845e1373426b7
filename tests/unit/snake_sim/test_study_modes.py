"""The gait's mode in the studies: fit and sensitivity run the valve drive in peristalsis when
asked (`--mode`), as `snake-sim run` does; the tanh drive (sweep, and sensitivity --drive
tanh) only undulates and refuses it."""

from __future__ import annotations

import csv
import json

import pytest

from snake_msgs_py.summary import DURATION_COLUMN, REQUIRED_COLUMNS
from snake_sim.params import RobotParams, with_study_values
from snake_sim.runs import RunSpec, run_speed
from snake_sim.simulate import run_valves
from tests.support.snake_sim_cli import run
from tests.support.summary_csv import write_summary

ONE_ACTUATOR = RobotParams(model="axial").with_segments(1).replace(period=4.0)
AXIAL_ONE = ("--model", "axial", "--segments", "1", "--period", "4")
#: How close two controlled axial runs of parameters a few bits apart agree (the peristaltic
#: speeds of two conditions here differ by far more).
CONTROLLED_REL = 1e-4


def test_a_run_spec_runs_the_mode_it_names():
    spec = RunSpec("valves", 0.55, "forward", 20.0, ONE_ACTUATOR, mode="peristaltic")
    peristalsis = run_speed(spec)
    assert peristalsis == run_valves(0.55, 20.0, "forward", ONE_ACTUATOR,
                                     mode="peristaltic").speed_m_s
    assert peristalsis > 0
    assert abs(peristalsis - run_speed(RunSpec("valves", 0.55, "forward", 20.0,
                                               ONE_ACTUATOR))) > 1e-6


@pytest.mark.parametrize(("kwargs", "names"), [
    ({"drive": "tanh", "mode": "peristaltic"}, ["'peristaltic'", "tanh", "'undulation'"]),
    ({"drive": "valves", "mode": "crawl"}, ["'crawl'", "undulation, peristaltic"]),
])
def test_a_mode_the_drive_cannot_run_is_refused(kwargs, names):
    with pytest.raises(ValueError) as err:
        RunSpec(level=20.0, direction="forward", duration=6.0, params=RobotParams(), **kwargs)
    for name in names:
        assert name in str(err.value)


def test_sensitivity_in_peristalsis(tmp_path):
    out = run("sensitivity", *AXIAL_ONE, "--mode", "peristaltic", "--levels", "0.55",
              "--directions", "forward", "--vary", "k_axial,zeta_axial", "--trajectories", "2",
              "--duration", "12", "--csv", "s.csv", "--json", "--jobs", "1", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["mode"] == "peristaltic"
    with open(tmp_path / "s.csv", newline="") as f:
        first = next(csv.DictReader(f))
    params = with_study_values(ONE_ACTUATOR, {"k_axial": float(first["k_axial"]),
                                              "zeta_axial": float(first["zeta_axial"])})
    direct = run_valves(0.55, 12.0, "forward", params, mode="peristaltic").speed_m_s
    # the axial model's controlled steps: a parameter read back from the CSV a bit off can
    # flip a step's acceptance, which moves the speed by the controller's tolerance
    assert float(first["forward 0.55 MPa"]) == pytest.approx(direct, rel=CONTROLLED_REL)


def test_fit_runs_every_condition_in_the_mode_asked(tmp_path):
    rows = [["forward", p, 3, 1e-4, 1e-5, 20] for p in (0.40, 0.65)]
    summary = write_summary(tmp_path / "summary.csv", rows,
                            [*REQUIRED_COLUMNS, DURATION_COLUMN])
    out = run("fit", str(summary), *AXIAL_ONE, "--mode", "peristaltic", "--fit",
              "k_A,k_axial", "--max-evaluations", "1", "--json", "--jobs", "1", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    conditions = json.loads(out.stdout)["conditions"]
    assert [c["mode"] for c in conditions] == ["peristaltic"] * 2
    for c in conditions:
        expected = run_valves(c["pressure_MPa"], 20.0, "forward", ONE_ACTUATOR,
                              mode="peristaltic").speed_m_s
        assert c["model_before_m_s"] == pytest.approx(expected, rel=CONTROLLED_REL)


@pytest.mark.parametrize("args", [
    ["sensitivity", "--drive", "tanh", "--mode", "peristaltic"],
    ["sweep", "--mode", "peristaltic"],
])
def test_the_tanh_drive_refuses_peristalsis_in_one_line(args):
    out = run(*args)
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1
    assert "--mode = peristaltic" in out.stderr and "only undulates" in out.stderr
