"""Fixtures for tests that run real nodes: an isolated ROS environment per test, a probe node in
this process, and processes that are always stopped by pid (then /dev/shm is cleaned)."""

from __future__ import annotations

import importlib.util
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests import rosproc

HAVE_RCLPY = importlib.util.find_spec("rclpy") is not None


@pytest.fixture(scope="session", autouse=True)
def _ros_isolation() -> Iterator[None]:
    """Keep this process's own DDS participants on localhost, logs in a temp dir."""
    with tempfile.TemporaryDirectory(prefix="snake-ros-log-") as log_dir:
        rosproc.isolate_this_process(Path(log_dir))
        yield
    rosproc.shm_clean()


@pytest.fixture
def ros_env(tmp_path: Path) -> Iterator[rosproc.RosEnv]:
    """A domain id no other test or run uses, and a ROS_LOG_DIR inside this test's tmp dir."""
    if not HAVE_RCLPY:
        pytest.skip("rclpy is not installed (pip install '.[ros]')")
    with rosproc.ros_env(tmp_path / "ros_log") as env:
        yield env


@pytest.fixture
def procs(ros_env: rosproc.RosEnv) -> Iterator[rosproc.ProcessGroup]:
    """Start node processes with procs.executable('gait', '-p', 'period:=1.0')."""
    group = rosproc.ProcessGroup(ros_env)
    yield group
    group.stop_all()


@pytest.fixture
def probe(ros_env: rosproc.RosEnv, procs: rosproc.ProcessGroup) -> Iterator[rosproc.Probe]:
    """A recording node in this process, in the test's domain (closed before procs stop)."""
    node = rosproc.Probe(ros_env.domain_id)
    yield node
    node.close()
