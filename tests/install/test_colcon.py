"""The colcon path of a lab with ROS 2 from apt, walked for real: `colcon build` of a workspace
holding this repository, `source install/setup.bash`, then the four installed executables.

The venv stands in for /opt/ros/jazzy: the ROS 2 wheels, colcon, ament_package and the
project's runtime dependencies (pip, as rosdep would bring them), but not this project, which
only the workspace provides. It is built once per test session, in the session's temp dir.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from snake_msgs_py.contract import TOPIC_ODOM, TOPIC_PRESSURE_SETPOINTS, TOPIC_VALVE_STATES
from tests.support import rosproc

# One worker builds the venv and the workspace for all of them, first: it is the longest chain.
pytestmark = [pytest.mark.ros, pytest.mark.colcon, pytest.mark.slow,
              pytest.mark.xdist_group("colcon")]

PACKAGE = "snake_control"
EXECUTABLES = ("gait", "sim", "bridge", "bringup", "campaign", "tracker")
#: What the lab's ROS 2 provides (the `ros` extra), colcon, and the runtime dependencies.
VENV_PACKAGES = ["ros-jazzy-rclpy[fastrtps]", "ros-jazzy-common-interfaces",
                 "colcon-common-extensions", "ros-jazzy-ament-package",
                 # Ubuntu 24.04's python3-setuptools (Jazzy's); newer Pythons' venvs have none
                 "setuptools~=68.1",
                 "numpy", "numba", "scipy", "pyyaml", "matplotlib", "pyserial", "rosbags"]
#: Variables of this test's own environment that must not leak into the lab's.
LEAKING = ("PYTHONPATH", "VIRTUAL_ENV", "AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH",
           "CMAKE_PREFIX_PATH", "PYTHONHOME")


def unavailable(why: str) -> None:
    """Fail in CI (which must run this), skip elsewhere (e.g. a machine without PyPI)."""
    if os.environ.get("CI"):
        pytest.fail(why)
    pytest.skip(why)


def lab_environ(venv: Path) -> dict[str, str]:
    """This environment without the project's venv, with `venv` first on PATH."""
    env = {k: v for k, v in os.environ.items() if k not in LEAKING}
    ours = str(Path(sys.executable).parent)
    path = [p for p in env.get("PATH", "").split(os.pathsep) if p and p != ours]
    env["PATH"] = os.pathsep.join([str(venv / "bin"), *path])
    env["AMENT_PREFIX_PATH"] = str(venv)  # the underlay, as /opt/ros/jazzy/setup.bash sets it
    return env


@pytest.fixture(scope="session")
def lab_venv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    venv = tmp_path_factory.mktemp("colcon-venv") / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    # --no-compile: byte-compiling every module of these packages costs 60 % more CPU than
    # installing them (13 s on 20 s here); Python compiles what the lab imports when it does
    pip = subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q",
                          "--no-compile", *VENV_PACKAGES], capture_output=True, text=True,
                         timeout=900, env=lab_environ(venv), check=False)
    if pip.returncode != 0:
        unavailable(f"cannot install the lab's venv: {pip.stderr.strip().splitlines()[-1:]}")
    return venv


def copy_sources(dest: Path) -> None:
    """The repository's files as a clone has them (tracked and new, not ignored or built)."""
    root = rosproc.SOURCE_ROOT
    git = shutil.which("git")
    if git and (root / ".git").exists():
        out = subprocess.run([git, "ls-files", "-z", "--cached", "--others",
                              "--exclude-standard"], cwd=root, capture_output=True,
                             check=True, timeout=60).stdout.decode()
        for name in filter(None, out.split("\0")):
            if (root / name).is_file():
                (dest / name).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(root / name, dest / name)
    else:
        shutil.copytree(root, dest, dirs_exist_ok=True, ignore=shutil.ignore_patterns(
            ".git", ".venv", "build", "install", "log", "__pycache__", "*.egg-info", ".*cache"))


@pytest.fixture(scope="module")
def workspace(lab_venv: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A colcon workspace with this repository in src/, built."""
    env = lab_environ(lab_venv)
    here = subprocess.run([str(lab_venv / "bin" / "python"), "-c", f"import {PACKAGE}"],
                          capture_output=True, env=env, cwd=lab_venv, timeout=60, check=False)
    assert here.returncode != 0, "the lab's venv must not hold this project"
    ws = tmp_path_factory.mktemp("colcon-ws")
    copy_sources(ws / "src" / "soft-snake")
    build = subprocess.run(["colcon", "build"], cwd=ws, env=env, capture_output=True,
                           text=True, timeout=600, check=False)
    assert build.returncode == 0, build.stdout + build.stderr
    assert "1 package finished" in build.stdout, build.stdout
    return ws


def start(procs: rosproc.ProcessGroup, ws: Path, venv: Path, exe: str, *args: str,
          ros_args: tuple[str, ...] = ()) -> rosproc.NodeProcess:
    """install/snake_control/lib/snake_control/EXE after `source install/setup.bash`, started
    outside the source tree, in the test's ROS domain."""
    script = 'unset PYTHONPATH VIRTUAL_ENV; source "$0/install/setup.bash" && exec "$@"'
    argv = ["bash", "-c", script, str(ws), str(ws / "install" / PACKAGE / "lib" / PACKAGE / exe),
            *args]
    env = lab_environ(venv)
    extra = {k: env[k] for k in ("PATH", "AMENT_PREFIX_PATH")}
    proc = rosproc.NodeProcess(procs.env, argv, ros_args=ros_args, label=exe,
                               cwd=procs.env.log_dir, extra_env=extra)
    procs.procs.append(proc)
    return proc


def test_the_install_holds_the_executables_and_the_config_files(workspace: Path) -> None:
    share = workspace / "install" / PACKAGE / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()
    assert (share / PACKAGE / "package.xml").read_bytes() == \
        (rosproc.SOURCE_ROOT / "package.xml").read_bytes()
    sources = sorted((rosproc.SOURCE_ROOT / "config").glob("*.yaml"))
    assert {p.name for p in sources} >= {"bringup.yaml", "robot.yaml", "hardware_itv2050.yaml"}
    installed = share / PACKAGE / "config"
    assert sorted(p.name for p in installed.glob("*.yaml")) == [p.name for p in sources]
    for src in sources:
        assert (installed / src.name).read_bytes() == src.read_bytes(), src.name
    lib = workspace / "install" / PACKAGE / "lib" / PACKAGE
    for exe in EXECUTABLES:
        assert (lib / exe).is_file() and os.access(lib / exe, os.X_OK), exe


def test_gait_runs_until_ctrl_c(workspace, lab_venv, procs, probe) -> None:
    from std_msgs.msg import Float64MultiArray, UInt8MultiArray

    from snake_msgs_py.messages import COMMAND_QOS

    valves = probe.record(TOPIC_VALVE_STATES, UInt8MultiArray, COMMAND_QOS)
    pressures = probe.record(TOPIC_PRESSURE_SETPOINTS, Float64MultiArray, COMMAND_QOS)
    proc = start(procs, workspace, lab_venv, "gait",
                 ros_args=("-p", "pressure:=0.55", "-p", "period:=0.4"))
    probe.wait_for_publishers(TOPIC_VALVE_STATES, timeout=60)
    rosproc.wait_for(lambda: len({bytes(m.data) for m in valves.messages()}) >= 3, 30,
                     "the valve pattern changing")
    probe.wait_for_messages(pressures, 1)
    assert list(pressures.last().data) == [0.55e6] * 3
    # what runs is the workspace's console script, on the lab's Python
    cmdline = Path(f"/proc/{proc.pid}/cmdline").read_bytes().split(b"\0")
    assert cmdline[:2] == [str(lab_venv / "bin" / "python").encode(), str(
        workspace / "install" / PACKAGE / "lib" / PACKAGE / "snake-gait").encode()], cmdline
    assert proc.stop() == 0, proc.output()
    rosproc.wait_for(lambda: not any(bytes(valves.last().data))
                     and not any(pressures.last().data), 5, "the safe state as the last word")


def test_sim_publishes_odometry_until_ctrl_c(workspace, lab_venv, procs, probe) -> None:
    from nav_msgs.msg import Odometry

    from snake_msgs_py.messages import STATE_QOS

    odom = probe.record(TOPIC_ODOM, Odometry, STATE_QOS)
    proc = start(procs, workspace, lab_venv, "sim", ros_args=("-p", "hardware_id:=colcon_sim"))
    probe.wait_for_messages(odom, 3, timeout=120)  # the first start compiles the model
    assert proc.stop() == 0, proc.output()


def test_bridge_with_a_missing_port_says_so(workspace, lab_venv, procs, tmp_path) -> None:
    port = tmp_path / "no-such-port"
    proc = start(procs, workspace, lab_venv, "bridge", ros_args=("-p", f"port:={port}"))
    # the profile it read is the installed one
    rosproc.wait_for(lambda: f"cannot open {port}" in proc.stderr(), 60,
                     "the bridge reporting the missing port")
    line = next(x for x in proc.stderr().splitlines() if f"cannot open {port}" in x)
    assert "retrying" in line, line
    assert "install/snake_control/share/snake_control/config/hardware_itv2050.yaml" \
        in proc.stderr(), proc.output()
    assert proc.stop() == 0, proc.output()
    missing = tmp_path / "no-such-profile.yaml"
    bad = start(procs, workspace, lab_venv, "bridge",
                ros_args=("-p", f"hardware_profile:={missing}"))
    assert bad.wait(60) == 2, bad.output()
    assert bad.stderr().strip().splitlines() == \
        [f"error: hardware profile {missing}: cannot read: No such file or directory; "
         "pass another with -p hardware_profile:=FILE"]


def test_bringup_runs_the_stack_from_the_installed_config(workspace, lab_venv, procs) -> None:
    proc = start(procs, workspace, lab_venv, "bringup", "--duration", "3",
                 ros_args=("-p", "period:=0.5"))  # warm-up and whole periods fit in 3 s
    assert proc.wait(300) == 0, proc.output()
    out = proc.stdout()
    config = workspace / "install" / PACKAGE / "share" / PACKAGE / "config" / "bringup.yaml"
    assert re.search(rf"^started sim \(pid \d+\), gait \(pid \d+\) with {re.escape(str(config))}$",
                     out, re.M), out
    speed = re.search(r"^ran 3.00 s: .* undulation speed (-?[0-9.]+) cm/s$", out, re.M)
    assert speed and float(speed.group(1)) > 0, proc.output()  # forward: head first
    assert re.findall(r"^(\w+) \(pid \d+\) exited with code (-?\d+)$", out, re.M) == \
        [("gait", "0"), ("sim", "0")], proc.output()


@pytest.fixture(autouse=True)
def _no_leftover_shm() -> Iterator[None]:
    yield
    rosproc.shm_clean()
