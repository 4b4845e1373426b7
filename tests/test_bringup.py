"""The bringup entry point: gait + simulation from the parameter file, a timed run, Ctrl-C."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from tests import rosproc

pytestmark = pytest.mark.ros


def child_pids(output: str) -> list[int]:
    return [int(p) for p in re.findall(r"\(pid (\d+)\)", output)]


def gone(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return True
    return stat.rsplit(")", 1)[1].split()[0] == "Z"  # a zombie has exited


def test_timed_run_prints_the_speed_and_writes_the_plot(procs, tmp_path) -> None:
    plot, csv = tmp_path / "path.png", tmp_path / "path.csv"
    proc = procs.argv([*rosproc.executable_argv("bringup"), "--duration", "8",
                       "--plot", str(plot), "--csv", str(csv)],
                      "-p", "pressure:=0.55", label="bringup")
    assert proc.wait(120) == 0, proc.output()
    out = proc.stdout()
    assert re.search(r"undulation speed [0-9.]+ cm/s", out), proc.output()
    assert plot.stat().st_size > 10_000 and csv.read_text().startswith("t_s,com_x_m,com_y_m")
    rows = csv.read_text().splitlines()[1:]
    assert float(rows[-1].split(",")[0]) == pytest.approx(8.0, abs=0.05)
    pids = child_pids(out)
    assert len(pids) == 2, out
    rosproc.wait_for(lambda: all(gone(p) for p in pids), 10, "the children to exit")


def test_ctrl_c_stops_everything(procs) -> None:
    proc = procs.argv(rosproc.executable_argv("bringup"), label="bringup")
    rosproc.wait_for(lambda: "gait started" in proc.stdout(), 60, "the gait to start")
    pids = child_pids(proc.stdout())
    assert proc.stop() == 0, proc.output()
    assert "speed" in proc.stdout() or "no speed" in proc.stderr(), proc.output()
    rosproc.wait_for(lambda: all(gone(p) for p in pids), 10, "the children to exit")
    assert os.getpid() not in pids
