"""The executor: local processes and a real Dask cluster give the same numbers, in order."""

from __future__ import annotations

import csv
import io

import pytest

from snake_sim.executor import DaskExecutor, ExecutorError, LocalExecutor, Progress
from snake_sim.params import RobotParams
from snake_sim.runs import RunSpec, run_speed
from snake_sim.sweep import sweep
from tests.support.snake_sim_cli import run

SPECS = [RunSpec("tanh", a, d, 6.0, RobotParams()) for d in ("forward", "reverse-signals")
         for a in (10.0, 25.0)] + [RunSpec("valves", 0.5, "reverse-friction", 6.0,
                                           RobotParams(k_A=60.0))]


def _square(x: int) -> int:
    return x * x


def _fail_on_three(x: int) -> int:
    if x == 3:
        raise ValueError("three")
    return x


def test_local_processes_return_results_in_order_and_report_each():
    seen: list[tuple[int, int, int]] = []
    with LocalExecutor(2, prepare=None) as ex:
        assert ex.map(_square, list(range(20)),
                      lambda n, total, i, r: seen.append((n, total, r))) == [
            x * x for x in range(20)]
    assert [n for n, _, _ in seen] == list(range(1, 21))
    assert sorted(r for _, _, r in seen) == sorted(x * x for x in range(20))


def test_a_failing_run_raises_its_error():
    with LocalExecutor(2, prepare=None) as ex, pytest.raises(ValueError, match="three"):
        ex.map(_fail_on_three, list(range(8)))


def test_progress_says_runs_done_and_time_left():
    out = io.StringIO()
    progress = Progress("study", stream=out, every_s=0.0)
    for n in range(1, 4):
        progress(n, 3, n - 1, None)
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("[1/3] study") and "left" in lines[0]
    assert lines[-1].startswith("[3/3] study")


def test_no_scheduler_at_the_address_is_one_clear_error():
    from tests.support.dask_cluster import free_port

    with pytest.raises(ExecutorError, match=r"--scheduler 'tcp://127\.0\.0\.1:\d+': no Dask"):
        DaskExecutor(f"tcp://127.0.0.1:{free_port()}", timeout_s=2.0)


def test_a_dask_cluster_gives_the_local_numbers(tmp_path):
    """A scheduler and two workers from the dask command line, on 127.0.0.1 and a free port."""
    from tests.support.dask_cluster import local_cluster

    with LocalExecutor(2) as local:
        expected = local.map(run_speed, SPECS)
    sweep_local = sweep([10.0, 30.0], ["forward", "reverse-friction"], 6.0, jobs=2)
    cli_local = run("sweep", "--amplitudes", "10", "30", "--duration", "6", "--jobs", "2",
                    "--csv", "local.csv", "--plot", "local.png", cwd=tmp_path)
    assert cli_local.returncode == 0, cli_local.stderr
    with local_cluster(2, tmp_path / "cluster") as address:
        with DaskExecutor(address) as dask:
            assert dask.workers == 2
            seen: list[int] = []
            assert dask.map(run_speed, SPECS, lambda n, t, i, r: seen.append(n)) == expected
            assert seen == list(range(1, len(SPECS) + 1))
            assert sweep([10.0, 30.0], ["forward", "reverse-friction"], 6.0,
                         executor=dask) == sweep_local
        cli_dask = run("sweep", "--amplitudes", "10", "30", "--duration", "6", "--scheduler",
                       address, "--csv", "dask.csv", "--plot", "dask.png", cwd=tmp_path)
        assert cli_dask.returncode == 0, cli_dask.stderr
        assert "[4/4]" in cli_dask.stderr
    with open(tmp_path / "local.csv") as a, open(tmp_path / "dask.csv") as b:
        assert list(csv.reader(a)) == list(csv.reader(b))


def test_a_malformed_scheduler_address_is_refused_in_one_line():
    out = run("sweep", "--scheduler", "nonsense", "--amplitudes", "10", "--duration", "6")
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "--scheduler 'nonsense'" in lines[0] and "host:port" in lines[0]
