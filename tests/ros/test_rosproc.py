"""The test helpers themselves: isolation, discovery by polling, recording, process stop."""

from __future__ import annotations

import os
import sys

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
