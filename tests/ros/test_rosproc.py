"""The test helpers themselves: isolation, discovery by polling, recording, process stop."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.support import rosproc

pytestmark = pytest.mark.ros


def test_isolated_environment_is_local_and_leased(ros_env: rosproc.RosEnv) -> None:
    env = ros_env.environ()
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_DOMAIN_ID"] == str(ros_env.domain_id)
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(rosproc.PROFILE)
    assert rosproc.PROFILE.exists()
    assert env["ROS_LOG_DIR"] == str(ros_env.log_dir)
    other = rosproc.DomainLease()
    try:
        assert other.domain_id != ros_env.domain_id
    finally:
        other.release()


def test_probe_sees_a_publisher_in_another_process(ros_env, procs, probe) -> None:
    from std_msgs.msg import String

    code = ("import rclpy, sys, time\n"
            "from rclpy.executors import ExternalShutdownException\n"
            "from std_msgs.msg import String\n"
            "import signal\n"
            "from rclpy.signals import SignalHandlerOptions\n"
            # rclpy's own SIGINT handler shuts the context down under a spinning executor,
            # which then raises RCLError at times; Python's raises KeyboardInterrupt in spin
            # (installed explicitly: a shell's background job inherits SIGINT ignored)
            "rclpy.init(args=sys.argv, signal_handler_options=SignalHandlerOptions.NO)\n"
            "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
            "n = rclpy.create_node('talker')\n"
            "p = n.create_publisher(String, 'chatter', 10)\n"
            "n.create_timer(0.02, lambda: p.publish(String(data='hi')))\n"
            "try:\n    rclpy.spin(n)\n"
            "except (KeyboardInterrupt, ExternalShutdownException):\n    pass\n")
    rec = probe.record("chatter", String)
    talker = procs.argv([sys.executable, "-c", code], label="talker")
    probe.wait_for_publishers("chatter")
    probe.wait_for_messages(rec, 5)
    assert rec.last().data == "hi"
    assert talker.alive() and talker.returncode is None
    assert talker.stop() == 0, talker.output()  # SIGINT: the talker ends cleanly
    # stopped and reaped by its own pid: the exit code is known and no process is left behind
    assert talker.returncode == 0 and not talker.alive()
    assert not os.path.exists(f"/proc/{talker.pid}"), f"pid {talker.pid} still exists"
    probe.wait_for_publishers_gone("chatter")


def _recording_tool(tmp_path: Path) -> tuple[str, Path]:
    """A stand-in for the `fastdds` CLI that records each call (the real one deletes files
    of other runs' live nodes' segments if it runs at the wrong moment)."""
    calls = tmp_path / "calls"
    tool = tmp_path / "fastdds"
    tool.write_text(f'#!/bin/sh\necho "$@" >> {calls}\n', encoding="utf-8")
    tool.chmod(0o755)
    return str(tool), calls


def test_shm_clean_runs_only_while_no_run_is_in_a_ros_env(ros_env, tmp_path, monkeypatch
                                                          ) -> None:
    tool, calls = _recording_tool(tmp_path)
    monkeypatch.setattr(rosproc, "fastdds_tool", lambda: tool)
    # this test's own ros_env holds the machine's lock: no clean
    assert not rosproc.shm_clean()
    assert not calls.exists()
    # another process inside a ros_env (its shared lock on a lock file of this test's)
    lock = tmp_path / "shm.lock"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from tests.support import rosproc\n"
         "with rosproc.shm_in_use(rosproc.Path(sys.argv[1])):\n"
         "    print('held', flush=True); time.sleep(60)", str(lock)],
        cwd=rosproc.SOURCE_ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "held\n"
        assert not rosproc.shm_clean(lock)
        assert not calls.exists()
    finally:
        holder.kill()
        holder.wait(30)
    # the last one out cleans
    assert rosproc.shm_clean(lock)
    assert calls.read_text(encoding="utf-8") == "shm clean\n"
