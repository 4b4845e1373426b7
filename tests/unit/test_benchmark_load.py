"""benchmarks/load.py marks a figure LOADED exactly when the load is above half the cores."""

import os

import pytest

from benchmarks import load


@pytest.mark.parametrize(("load_average", "cpus", "loaded"),
                         [(0.4, 2, False), (1.0, 2, False), (1.01, 2, True), (11.0, 2, True),
                          (3.9, 8, False), (4.5, 8, True)])
def test_a_figure_is_marked_loaded_above_half_the_cores(monkeypatch, capsys, load_average, cpus,
                                                        loaded):
    monkeypatch.setattr(os, "getloadavg", lambda: (load_average, 0.0, 0.0))
    monkeypatch.setattr(os, "cpu_count", lambda: cpus)
    assert load.is_loaded() is loaded
    assert ("LOADED" in load.mark()) is loaded
    with load.load_reported():
        print("figure")
    start, figure, end = capsys.readouterr().out.splitlines()
    assert figure == "figure"
    for line in (start, end):
        assert f"{load_average:.2f} (1 min) on {cpus} cores" in line
        assert ("LOADED" in line) is loaded
