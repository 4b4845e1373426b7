"""The bringup entry point: gait + simulation from the parameter file, a timed run, Ctrl-C."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from snake_control.stack.child import ORPHANED
from snake_msgs_py.contract import TOPIC_PRESSURE_SETPOINTS, TOPIC_VALVE_STATES
from snake_sim.simulate import run_valves
from tests.support import rosproc
from tests.support.figures import assert_drawn_figure

pytestmark = pytest.mark.ros


def child_pids(output: str) -> list[int]:
    """The children's pids from bringup's `started sim (pid N), gait (pid M)` line."""
    started = next(line for line in output.splitlines() if line.startswith("started "))
    return [int(p) for p in re.findall(r"\(pid (\d+)\)", started)]


def gone(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return True
    return stat.rsplit(")", 1)[1].split()[0] == "Z"  # a zombie has exited


def exit_codes(output: str) -> dict[str, int]:
    """Each child's exit code as bringup reports it: `gait (pid N) exited with code C`."""
    return {name: int(code) for name, code in
            re.findall(r"^(\w+) \(pid \d+\) exited with code (-?\d+)$", output, re.M)}


#: Not the parameter file's 0.55: only forwarding makes the gait run this.
PRESSURE_MPA = 0.45
DURATION_S = 8.0
#: A failure bound, not a measurement: the probe takes messages late on a loaded machine.
SAFE_STATE_TIMEOUT_S = 60.0


@pytest.mark.slow
def test_timed_run_prints_the_speed_and_writes_the_plot(procs, tmp_path) -> None:
    plot, csv = tmp_path / "path.png", tmp_path / "path.csv"
    proc = procs.argv([*rosproc.executable_argv("bringup"), "--duration", f"{DURATION_S:g}",
                       "--plot", str(plot), "--csv", str(csv)],
                      "-p", f"pressure:={PRESSURE_MPA}", label="bringup")
    assert proc.wait(180) == 0, proc.output()
    out = proc.stdout()
    # --ros-args reached the gait: bringup read it back, and the gait logged it on start
    assert f"gait parameters: pressure {PRESSURE_MPA:g} MPa" in out, proc.output()
    assert re.search(rf"gait running: undulation forward, {PRESSURE_MPA:g} MPa",
                     proc.stderr()), proc.output()
    match = re.search(r"undulation speed (-?[0-9.]+) cm/s", out)
    assert match, proc.output()
    speed = float(match.group(1)) / 100
    expected = run_valves(PRESSURE_MPA, DURATION_S).speed_m_s
    assert expected > 0
    assert speed > 0 and speed == pytest.approx(expected, rel=0.2), (speed, expected)
    assert_drawn_figure(plot)
    assert csv.read_text().startswith("t_s,com_x_m,com_y_m")
    rows = csv.read_text().splitlines()[1:]
    assert float(rows[-1].split(",")[0]) == pytest.approx(DURATION_S, abs=0.05)
    pids = child_pids(out)
    assert len(pids) == 2, out
    rosproc.wait_for(lambda: all(gone(p) for p in pids), 10, "the children to exit")
    assert exit_codes(out) == {"gait": 0, "sim": 0}, proc.output()
    # the gait's stop is no fault: its safe state came last, so the sim's watchdog is quiet
    # from the stop on (earlier, a gait stalled by a loaded machine may rightly trip it)
    err = proc.stderr()
    assert "gait stopped" in err, err
    assert "watchdog vented" not in err[err.rindex("gait stopped"):], err


def _bringup_opening_valves(procs, probe) -> tuple[Any, Any, Any, list[int]]:
    """Bringup started with the probe recording its commands, once the gait opens valves: the
    process, the valve and setpoint recordings and the children's pids."""
    from std_msgs.msg import Float64MultiArray, UInt8MultiArray

    from snake_msgs_py.messages import COMMAND_QOS

    valves = probe.record(TOPIC_VALVE_STATES, UInt8MultiArray, COMMAND_QOS)
    pressures = probe.record(TOPIC_PRESSURE_SETPOINTS, Float64MultiArray, COMMAND_QOS)
    proc = procs.argv(rosproc.executable_argv("bringup"), label="bringup")
    rosproc.wait_for(lambda: "gait started" in proc.stdout(), 60, "the gait to start")
    rosproc.wait_for(lambda: any(any(bytes(m.data)) for m in valves.messages()), 30,
                     "the gait opening valves")
    return proc, valves, pressures, child_pids(proc.stdout())


def _wait_for_safe_state_last(valves: Any, pressures: Any) -> None:
    """Until the newest valve and setpoint messages are the safe state. The gait has exited,
    and it exits only once its safe state is acknowledged (or after EXIT_ACK_TIMEOUT_S): those
    messages are in the probe's reader queue, and only the probe's spin, which a loaded machine
    may delay, stands between them and the recordings. So a condition with a failure bound,
    not a window: a failure shows what the probe got last."""
    def safe_last() -> bool:
        return (valves.last() is not None and pressures.last() is not None
                and not any(bytes(valves.last().data)) and not any(pressures.last().data))

    try:
        rosproc.wait_for(safe_last, SAFE_STATE_TIMEOUT_S,
                         "the last valve and pressure messages to be the safe state")
    except TimeoutError as exc:
        last = [bytes(m.data).hex() for m in valves.messages()[-5:]]
        raise AssertionError(f"{exc}: the last of {len(valves)} valve messages {last}, the "
                             f"last setpoints {list(pressures.last().data)}") from None


def test_ctrl_c_stops_everything(procs, probe) -> None:
    proc, valves, pressures, pids = _bringup_opening_valves(procs, probe)
    assert proc.stop() == 0, proc.output()
    # the run so far is reported (the gait ran, so there is odometry since its start): the
    # distance, and the speed or why it cannot be measured over so short a run
    assert re.search(r"^ran [0-9.]+ s: centre of mass moved [0-9.]+ cm; undulation speed "
                     r"([-0-9.]+ cm/s|not measurable \(.+\))$", proc.stdout(), re.M), \
        proc.output()
    assert "no speed" not in proc.stderr(), proc.output()
    rosproc.wait_for(lambda: all(gone(p) for p in pids), 10, "the children to exit")
    assert os.getpid() not in pids
    # the gait went first, cleanly, and its last messages are the safe state; nothing comes
    # after the processes exited, so the newest messages must settle on it
    assert exit_codes(proc.stdout()) == {"gait": 0, "sim": 0}, proc.output()
    _wait_for_safe_state_last(valves, pressures)


def test_a_child_that_exits_early_is_reported_at_once(procs) -> None:
    """The sim refuses its start values: bringup says so with its exit code and stderr, long
    before the (here very long) discovery timeout."""
    proc = procs.argv([*rosproc.executable_argv("bringup"), "--startup-timeout", "900"],
                      "-p", "step_s:=0.5", label="bringup")
    assert proc.wait(120) == 1, proc.output()
    err = proc.stderr()
    assert re.search(r"sim \(pid \d+\) exited with code 2; the end of its stderr:", err), err
    assert "step_s" in err.split("the end of its stderr:", 1)[1], err
    assert exit_codes(proc.stdout())["sim"] == 2, proc.output()


def test_a_namespace_moves_the_whole_stack(procs, probe) -> None:
    """`-r __ns:=/snake`: topics and the enable service move; bringup still finds the gait."""
    from std_msgs.msg import UInt8MultiArray

    from snake_msgs_py.messages import COMMAND_QOS

    valves = probe.record("/snake/" + TOPIC_VALVE_STATES, UInt8MultiArray, COMMAND_QOS)
    proc = procs.argv([*rosproc.executable_argv("bringup"), "--duration", "3"],
                      "-r", "__ns:=/snake", label="bringup")
    assert proc.wait(180) == 0, proc.output()
    assert "gait started" in proc.stdout(), proc.output()
    assert len({bytes(m.data) for m in valves.messages()}) >= 2, "no gait on /snake/valve_states"


def test_sigkill_of_bringup_ends_its_children(procs, probe) -> None:
    """Bringup killed outright (no handler runs): the kernel's parent-death signal stops each
    child, and the gait's SIGTERM stop still sends the safe state."""
    proc, valves, pressures, pids = _bringup_opening_valves(procs, probe)
    assert len(pids) == 2 and not any(gone(p) for p in pids), proc.output()
    os.kill(proc.pid, signal.SIGKILL)
    assert proc.wait(30) == -signal.SIGKILL
    try:
        rosproc.wait_for(lambda: all(gone(p) for p in pids), 30,
                         "the orphaned children to exit")
    finally:  # a failed run must not leave them running: stop each by its pid
        for pid in pids:
            if not gone(pid):
                os.kill(pid, signal.SIGKILL)
    _wait_for_safe_state_last(valves, pressures)


def test_a_child_whose_parent_is_gone_does_not_start() -> None:
    """The parent-death signal is armed after exec; a child that finds another parent by then
    (its program died before it was armed) exits at once instead of running unsupervised."""
    not_our_pid = 1 if os.getpid() != 1 else 2
    done = subprocess.run([sys.executable, "-m", "snake_control.stack.child",
                           str(not_our_pid), "gait"], capture_output=True, text=True,
                          timeout=60, cwd=rosproc.SOURCE_ROOT, check=False)
    assert done.returncode == ORPHANED, done
    assert f"its parent (pid {not_our_pid}) is gone" in done.stderr
