"""benchmarks/load.py marks a figure LOADED exactly when the other work's load (the load average
less the benchmark's own share) is above half the cores."""

import math
import os
import time

import pytest

from benchmarks import load


@pytest.mark.parametrize(("load_average", "own", "cpus", "loaded"),
                         [(0.4, 0.0, 2, False), (1.0, 0.0, 2, False), (1.01, 0.0, 2, True),
                          (11.0, 0.0, 2, True), (3.9, 0.0, 8, False), (4.5, 0.0, 8, True),
                          # a quiet 2-core machine running the benchmark on one core
                          (1.05, 0.98, 2, False), (2.1, 1.0, 2, True), (1.9, 1.0, 2, False)])
def test_a_figure_is_marked_loaded_when_the_other_work_is_above_half_the_cores(
        monkeypatch, capsys, load_average, own, cpus, loaded):
    monkeypatch.setattr(os, "getloadavg", lambda: (load_average, 0.0, 0.0))
    monkeypatch.setattr(os, "cpu_count", lambda: cpus)
    monkeypatch.setattr(load, "own_load", lambda: own)
    assert load.is_loaded() is loaded
    assert ("LOADED" in load.mark()) is loaded
    with load.load_reported():
        print("figure")
    start, figure, end = capsys.readouterr().out.splitlines()
    assert figure == "figure"
    for line in (start, end):
        assert f"{load_average:.2f} (1 min) on {cpus} cores" in line
        assert f"about {own:.2f} this benchmark's own" in line
        assert f"{max(load_average - own, 0.0):.2f} other work" in line
        assert ("LOADED" in line) is loaded


@pytest.mark.parametrize(("elapsed", "cpu", "expected"),
                         [(60.0, 60.0, 1.0 - math.exp(-1.0)),   # one core busy for a minute
                          (600.0, 300.0, 0.5 * (1.0 - math.exp(-10.0))),  # half busy, long
                          (1.0, 1.0, 1.0 - math.exp(-1.0 / 60.0)),  # just started
                          (30.0, 0.0, 0.0)])                      # idle
def test_the_benchmarks_own_share_follows_the_load_averages_time_constant(
        monkeypatch, elapsed, cpu, expected):
    """Busy a fraction u since its start, a process adds u (1 - exp(-t / 60 s)) to the 1-minute
    load average; the estimate is that, from the process's CPU time."""
    start_wall, start_cpu = load._START_WALL, load._START_CPU
    monkeypatch.setattr(time, "monotonic", lambda: start_wall + elapsed)
    monkeypatch.setattr(os, "times", lambda: (start_cpu + cpu, 0.0, 0.0, 0.0, 0.0))
    assert load.own_load() == pytest.approx(expected, rel=1e-12)
