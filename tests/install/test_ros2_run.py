"""`ros2 run snake_control gait` as ros2 run does it, on the package installed in this venv.

ros2 run looks the package up in the ament index under AMENT_PREFIX_PATH, then runs
PREFIX/lib/snake_control/<executable>. A non-editable `pip install '.[ros,test]'` (what CI does)
lays both out in sys.prefix; `colcon build` lays out the same in install/snake_control.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from snake_msgs_py.contract import TOPIC_PRESSURE_SETPOINTS, TOPIC_VALVE_STATES
from tests.support import rosproc

pytestmark = pytest.mark.ros

MARKER = Path(sys.prefix) / "share/ament_index/resource_index/packages/snake_control"


def installed_prefix() -> Path:
    """sys.prefix, where the package must be installed; skipped if it is not, unless in CI."""
    if not MARKER.exists():
        why = (f"snake_control is not installed in {sys.prefix} (no {MARKER}); "
               "install it non-editably first: pip install '.[ros,test]'")
        if os.environ.get("CI"):
            pytest.fail(why)  # CI installs it: a missing install is a broken CI, not a skip
        pytest.skip(why)
    os.environ["AMENT_PREFIX_PATH"] = rosproc.with_this_prefix(
        os.environ.get("AMENT_PREFIX_PATH", ""))
    from ament_index_python.packages import get_package_prefix

    return Path(get_package_prefix("snake_control"))


def run_and_watch(procs: rosproc.ProcessGroup, probe: rosproc.Probe, argv: list[str]) -> None:
    """Start argv with -p pressure:=0.55; the valves move and the setpoints are 0.55 MPa."""
    from std_msgs.msg import Float64MultiArray, UInt8MultiArray

    from snake_msgs_py.messages import COMMAND_QOS

    valves = probe.record(TOPIC_VALVE_STATES, UInt8MultiArray, COMMAND_QOS)
    pressures = probe.record(TOPIC_PRESSURE_SETPOINTS, Float64MultiArray, COMMAND_QOS)
    # started outside the source tree, so that the installed package is what runs
    proc = procs.argv(argv, "-p", "pressure:=0.55", "-p", "period:=0.4",
                      cwd=procs.env.log_dir)
    probe.wait_for_publishers(TOPIC_VALVE_STATES)
    rosproc.wait_for(lambda: len({bytes(m.data) for m in valves.messages()}) >= 3, 20,
                     "the valve pattern changing")
    probe.wait_for_messages(pressures, 1)
    assert list(pressures.last().data) == [0.55e6] * 3
    assert proc.stop() == 0, proc.output()
    # the process has exited: nothing more comes, so the newest messages must become the safe
    # state (all vented, all zero) once the last ones in flight are delivered
    rosproc.wait_for(lambda: not any(bytes(valves.last().data))
                     and not any(pressures.last().data), 5,
                     "the last valve and pressure messages to be the safe state")


def test_ros2_run_finds_and_runs_the_gait(procs, probe) -> None:
    prefix = installed_prefix()
    assert prefix == Path(sys.prefix)
    exe = prefix / "lib" / "snake_control" / "gait"
    assert exe.is_file() and os.access(exe, os.X_OK), exe
    assert (prefix / "share" / "snake_control" / "package.xml").is_file()
    assert (prefix / "share" / "snake_control" / "config" / "bringup.yaml").is_file()
    run_and_watch(procs, probe, [str(exe)])


def test_console_script_takes_ros_args(procs, probe) -> None:
    installed_prefix()
    script = Path(sys.executable).with_name("snake-gait")
    assert script.is_file(), script
    run_and_watch(procs, probe, [str(script)])
