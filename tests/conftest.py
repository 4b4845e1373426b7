"""Fixtures for tests that run real nodes: an isolated ROS environment per test, a probe node in
this process, and processes that are always stopped by pid (then /dev/shm is cleaned).

With `CI` set nothing may skip (tests/support/no_skips.py). The suite runs in parallel
(pytest-xdist, scripts/test): the colcon chain and the tests marked `slow` are handed out first,
then the other ROS and firmware tests, then the rest, so that no worker starts a long test at
the end.
"""

from __future__ import annotations

import importlib.util
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.support import rosproc
from tests.support.no_skips import (  # noqa: F401 - hooks, registered by being here
    pytest_make_collect_report,
    pytest_runtest_makereport,
)

HAVE_RCLPY = importlib.util.find_spec("rclpy") is not None


def _start_rank(item: pytest.Item) -> int:
    """0 for the colcon chain (a venv, a build, then its tests), 1 for the other `slow` tests,
    2 for the other ROS and firmware ones, 3 for the rest."""
    if item.get_closest_marker("colcon") is not None:
        return 0
    if item.get_closest_marker("slow") is not None:
        return 1
    if any(item.get_closest_marker(m) is not None for m in ("ros", "firmware")):
        return 2
    return 3


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Longest first (a stable sort: the order within a rank is the files')."""
    items.sort(key=_start_rank)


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


@pytest.fixture(scope="session")
def valve_run_video(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """The tracking tests' synthetic video of a simulated valve-drive run (rendered once)."""
    pytest.importorskip("cv2", reason="the camera tracking needs OpenCV (pip install "
                        "'.[vision]')")
    from tests.support import synthetic_video

    return synthetic_video.valve_run_video(tmp_path_factory.mktemp("valve-run-video"))
