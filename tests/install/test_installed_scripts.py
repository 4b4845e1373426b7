"""The installed console scripts, run as a user runs them after scripts/setup.

Every process here is the venv's own console script (`.venv/bin/snake-*`), started in a
directory outside the source tree, with AMENT_PREFIX_PATH and PYTHONPATH unset: what runs is the
package pip installed, and it finds its files (config/*.yaml, the firmware) by
snake_control.resources alone. The hardware runs go through `snake-virtual-uno`, the compiled
firmware in simavr on a pseudo-terminal.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import pytest

from snake_msgs_py.contract import (
    TOPIC_APPLIED_PRESSURES,
    TOPIC_APPLIED_VALVES,
    TOPIC_DIAGNOSTICS,
    TOPIC_PRESSURE_SETPOINTS,
    TOPIC_VALVE_STATES,
)
from snake_sim.params import RobotParams
from snake_sim.simulate import run_valves
from tests.support import rosproc

pytestmark = pytest.mark.ros

BIN = Path(sys.executable).parent
SHARE = Path(sys.prefix) / "share" / "snake_control"
SOURCE_ROOT = Path(__file__).resolve().parents[2]
MARKER = Path(sys.prefix) / "share/ament_index/resource_index/packages/snake_control"
#: Generous: the simulation node compiles its model (numba) at its first start on a loaded box.
START_TIMEOUT_S = 180.0
#: SIGINT to exit, before the SIGKILL that would fail the test (a bound, not a measurement).
STOP_TIMEOUT_S = 60.0


def script(name: str) -> Path:
    """The installed console script `name`; a skip (a failure under CI) if it is not there."""
    path = BIN / name
    if not (MARKER.exists() and path.is_file() and os.access(path, os.X_OK)):
        why = (f"{path} is not installed (or {MARKER} is missing): "
               "install the package non-editably first: pip install '.[ros,test]'")
        if os.environ.get("CI"):
            pytest.fail(why)
        pytest.skip(why)
    return path


@dataclass
class UserEnv(rosproc.RosEnv):
    """The isolated ROS environment without the test helpers' AMENT_PREFIX_PATH, PYTHONPATH."""

    def environ(self, extra: Mapping[str, str] | None = None) -> dict[str, str]:
        env = super().environ(extra)
        env.pop("AMENT_PREFIX_PATH", None)
        env.pop("PYTHONPATH", None)
        return env


@pytest.fixture
def user(ros_env: rosproc.RosEnv, tmp_path: Path) -> Iterator[tuple[rosproc.ProcessGroup, Path]]:
    """(process group with the user's environment, a working directory outside the tree)."""
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    assert SOURCE_ROOT not in cwd.parents
    group = rosproc.ProcessGroup(UserEnv(ros_env.domain_id, ros_env.log_dir))
    yield group, cwd
    group.stop_all()


@pytest.fixture
def uprobe(ros_env: rosproc.RosEnv, user: tuple[rosproc.ProcessGroup, Path]
           ) -> Iterator[rosproc.Probe]:
    """A probe in the test's domain, closed before the user's processes stop."""
    node = rosproc.Probe(ros_env.domain_id)
    yield node
    node.close()


def run(group: rosproc.ProcessGroup, cwd: Path, name: str, *args: str,
        ros_args: tuple[str, ...] = ()) -> rosproc.NodeProcess:
    """Start installed script `name` with `args`, then `--ros-args ros_args` if any."""
    return group.argv([str(script(name)), *args], *ros_args, label=name, cwd=cwd)


def start_virtual_uno(group: rosproc.ProcessGroup, cwd: Path, *args: str
                      ) -> tuple[rosproc.NodeProcess, str]:
    """snake-virtual-uno and the pseudo-terminal path it prints alone on its first line."""
    uno = run(group, cwd, "snake-virtual-uno", *args)

    def first_line() -> bool:
        if not uno.alive():
            raise AssertionError(f"snake-virtual-uno exited early:\n{uno.output()}")
        return "\n" in uno.stdout()

    rosproc.wait_for(first_line, START_TIMEOUT_S, "snake-virtual-uno's pty path")
    pty = uno.stdout().splitlines()[0]
    assert pty.startswith("/") and Path(pty).exists(), uno.output()
    return uno, pty


def test_gait(user, uprobe) -> None:
    from std_msgs.msg import Float64MultiArray, UInt8MultiArray

    from snake_msgs_py.messages import COMMAND_QOS

    group, cwd = user
    valves = uprobe.record(TOPIC_VALVE_STATES, UInt8MultiArray, COMMAND_QOS)
    pressures = uprobe.record(TOPIC_PRESSURE_SETPOINTS, Float64MultiArray, COMMAND_QOS)
    gait = run(group, cwd, "snake-gait", ros_args=("-p", "pressure:=0.55", "-p", "period:=0.4"))
    rosproc.wait_for(lambda: len({bytes(m.data) for m in valves.messages()}) >= 3,
                     START_TIMEOUT_S, "the gait's valve pattern changing")
    assert list(pressures.last().data) == [0.55e6] * 3
    assert gait.stop(STOP_TIMEOUT_S) == 0, gait.output()


def _commander(probe: rosproc.Probe) -> tuple[object, object]:
    from std_msgs.msg import Float64MultiArray, UInt8MultiArray

    from snake_msgs_py.messages import COMMAND_QOS

    v = probe.publisher(TOPIC_VALVE_STATES, UInt8MultiArray, COMMAND_QOS)
    p = probe.publisher(TOPIC_PRESSURE_SETPOINTS, Float64MultiArray, COMMAND_QOS)
    probe.wait_for_matched(v, timeout=START_TIMEOUT_S)
    probe.wait_for_matched(p, timeout=START_TIMEOUT_S)
    return v, p


def _follow(probe: rosproc.Probe, valves_pub, pressures_pub, applied, valves, what: str) -> None:
    """Publish `valves` at 0.55 MPa at 20 Hz until applied/valve_states shows them."""
    from snake_msgs_py.messages import pressures_to_msg, valves_to_msg

    def shown() -> bool:
        valves_pub.publish(valves_to_msg(valves))
        pressures_pub.publish(pressures_to_msg([0.55e6] * 3))
        last = applied.last()
        return last is not None and tuple(last.data) == tuple(valves)

    rosproc.wait_for(shown, START_TIMEOUT_S, what, poll_s=0.05)


@pytest.mark.slow
def test_sim_node(user, uprobe) -> None:
    from std_msgs.msg import UInt8MultiArray

    from snake_msgs_py.messages import COMMAND_QOS

    group, cwd = user
    applied = uprobe.record(TOPIC_APPLIED_VALVES, UInt8MultiArray, COMMAND_QOS)
    sim = run(group, cwd, "snake-sim-node")
    v, p = _commander(uprobe)
    _follow(uprobe, v, p, applied, (1, 0, 0, 1, 1, 0), "the sim applying a command")
    assert sim.stop(STOP_TIMEOUT_S) == 0, sim.output()


def test_bridge_with_the_virtual_uno(user, uprobe) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64MultiArray, UInt8MultiArray

    from snake_msgs_py.messages import COMMAND_QOS, DIAGNOSTICS_QOS

    group, cwd = user
    applied = uprobe.record(TOPIC_APPLIED_VALVES, UInt8MultiArray, COMMAND_QOS)
    measured = uprobe.record(TOPIC_APPLIED_PRESSURES, Float64MultiArray, COMMAND_QOS)
    diags = uprobe.record(TOPIC_DIAGNOSTICS, DiagnosticArray, DIAGNOSTICS_QOS)
    uno, pty = start_virtual_uno(group, cwd)
    bridge = run(group, cwd, "snake-bridge", ros_args=("-p", f"port:={pty}"))
    v, p = _commander(uprobe)
    _follow(uprobe, v, p, applied, (0, 1, 1, 0, 0, 1), "the firmware applying a command")
    rosproc.wait_for(lambda: diags.last() is not None
                     and dict((kv.key, kv.value) for kv in diags.last().status[0].values)
                     .get("link") == "up", 30, "/diagnostics saying link up")
    assert len(measured) > 0
    assert bridge.stop(STOP_TIMEOUT_S) == 0, bridge.output()
    assert uno.stop(STOP_TIMEOUT_S) == 0, uno.output()
    # the bridge read the installed default profile, not a source tree's
    assert f"profile {SHARE / 'config' / 'hardware_itv2050.yaml'}" in bridge.stderr(), \
        bridge.output()


def _console_scripts() -> list[str]:
    """Every console script the package installs (its entry points)."""
    from importlib.metadata import entry_points

    return sorted({ep.name for ep in entry_points(group="console_scripts")
                   if ep.value.startswith(("snake_control.", "snake_sim."))})


@pytest.mark.parametrize("name", _console_scripts())
def test_every_console_script_answers_help_without_starting(user, name: str) -> None:
    """`--help` prints a usage line and exits 0: a node does not start (the bridge would open
    the robot's port), a command runs nothing."""
    group, cwd = user
    proc = run(group, cwd, name, "--help")
    assert proc.wait(START_TIMEOUT_S) == 0, proc.output()
    assert "usage:" in proc.stdout(), proc.output()


@pytest.mark.parametrize("name", ["snake-gait", "snake-bridge", "snake-sim-node", "snake-tracker"])
def test_a_node_refuses_an_unknown_ros_argument_in_one_line(user, name: str) -> None:
    """`--help` after `--ros-args` is not a ROS argument: one line saying so, exit 2, nothing
    started (rclpy.init raised before any node existed)."""
    group, cwd = user
    proc = run(group, cwd, name, ros_args=("--help",))
    assert proc.wait(START_TIMEOUT_S) == 2, proc.output()
    lines = [line for line in proc.stderr().splitlines() if line.strip()]
    assert len(lines) == 1, proc.output()
    assert lines[0].startswith(f"error: {name}: unknown ROS arguments ['--help'] after "
                               "--ros-args"), proc.output()
    assert f"{name} --help" in lines[0], proc.output()


def test_bridge_missing_profile_is_one_line(user, tmp_path) -> None:
    group, cwd = user
    missing = tmp_path / "no_such_profile.yaml"
    bridge = run(group, cwd, "snake-bridge", ros_args=("-p", f"hardware_profile:={missing}"))
    assert bridge.wait(START_TIMEOUT_S) == 2, bridge.output()
    lines = [line for line in bridge.stderr().splitlines() if line.strip()]
    assert lines == [f"error: hardware profile {missing}: cannot read: No such file or "
                     "directory; pass another with -p hardware_profile:=FILE"], bridge.output()


@pytest.mark.slow
def test_bringup_simulation(user) -> None:
    group, cwd = user
    bringup = run(group, cwd, "snake-bringup", "--duration", "4", "--startup-timeout",
                  str(START_TIMEOUT_S), ros_args=("-p", "period:=1.0"))
    assert bringup.wait(3 * START_TIMEOUT_S) == 0, bringup.output()
    out = bringup.stdout()
    assert f"with {SHARE / 'config' / 'bringup.yaml'}" in out, bringup.output()
    assert "sim (pid" in out and "gait (pid" in out and "gait started at t =" in out
    assert out.count("exited with code 0") == 2, bringup.output()
    # the forward gait moves head first, near the offline model's speed for the same gait
    # (a generous factor: bringup runs the sim in real time, not in lockstep)
    found = re.search(r"undulation speed (-?[0-9.]+) cm/s", out)
    assert found, bringup.output()
    offline = run_valves(0.55, 4.0, params=RobotParams().replace(period=1.0)).speed_m_s
    assert 0.5 * offline < float(found.group(1)) / 100 < 2 * offline, (found.group(0), offline)


@pytest.mark.slow
def test_bringup_hardware_with_the_virtual_uno(user) -> None:
    group, cwd = user
    uno, pty = start_virtual_uno(group, cwd)
    bringup = run(group, cwd, "snake-bringup", "--hardware", "--duration", "4",
                  "--startup-timeout", str(START_TIMEOUT_S), ros_args=("-p", f"port:={pty}"))
    assert bringup.wait(3 * START_TIMEOUT_S) == 0, bringup.output()
    out = bringup.stdout()
    assert f"with {SHARE / 'config' / 'bringup.yaml'}" in out, bringup.output()
    assert "bridge (pid" in out and "gait (pid" in out and "gait started at t =" in out
    assert out.count("exited with code 0") == 2, bringup.output()
    assert uno.alive(), uno.output()
    assert uno.stop(STOP_TIMEOUT_S) == 0, uno.output()


def test_snake_track_runs_installed_with_the_packages_setup(user) -> None:
    """`snake-track` from outside the tree finds the installed config/tracking.yaml (the
    refusal names the video, not a missing setup) and refuses a non-video in one line."""
    pytest.importorskip("cv2", reason="snake-track needs OpenCV ('.[vision]')")
    group, cwd = user
    (cwd / "notes.avi").write_text("not a video\n", encoding="utf-8")
    proc = run(group, cwd, "snake-track", "notes.avi", "--out", "out")
    assert proc.wait(120) == 2, proc.output()
    lines = proc.stderr().strip().splitlines()
    assert len(lines) == 1 and "notes.avi': cannot be read as a video" in lines[0], \
        proc.output()
    assert (SHARE / "config" / "tracking.yaml").is_file()
