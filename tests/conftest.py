"""Fixtures for tests that run real nodes: an isolated ROS environment per test, a probe node in
this process, and processes that are always stopped by pid (then /dev/shm is cleaned).

With `CI` set nothing may skip: a skipped test or module (no rclpy, no AVR toolchain) is
reported as a failure naming the reason, so a CI without them cannot pass.
"""

from __future__ import annotations

import importlib.util
import os
import tempfile
from collections.abc import Generator, Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.support import rosproc

HAVE_RCLPY = importlib.util.find_spec("rclpy") is not None


def _no_skips() -> bool:
    return bool(os.environ.get("CI"))


def _skip_to_failure(report: Any) -> None:
    """Turn a skip report into a failure that says what was missing."""
    reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
    report.outcome = "failed"
    report.longrepr = f"skipped with CI set, and nothing may skip in CI: {reason}"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]
                              ) -> Generator[None, Any, None]:
    outcome = yield
    report = outcome.get_result()
    if _no_skips() and report.skipped and not hasattr(report, "wasxfail"):
        _skip_to_failure(report)


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector: pytest.Collector) -> Generator[None, Any, None]:
    outcome = yield
    report = outcome.get_result()
    if _no_skips() and report.skipped:
        _skip_to_failure(report)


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
