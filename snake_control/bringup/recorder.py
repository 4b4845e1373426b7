"""Bringup's own node: it waits for the stack, starts and stops the gait, and records the path.

It subscribes to `odom` and `link_poses` and keeps every stamped sample; `snapshot()` hands
them over as plain arrays for snake_control.bringup.report, plot and csv_file.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry

from snake_control.bringup.processes import Child
from snake_control.bringup.report import Recording
from snake_control.nodes.threaded_node import ThreadedNode
from snake_msgs_py.contract import (
    TOPIC_LINK_POSES,
    TOPIC_ODOM,
    TOPIC_PRESSURE_SETPOINTS,
    TOPIC_VALVE_STATES,
)
from snake_msgs_py.messages import SERVICE_GAIT_ENABLE, STATE_QOS

#: The gait's node name; its `enable` service and parameters are relative to the namespace.
GAIT_NODE = "gait"


def _seconds(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


class Recorder(ThreadedNode):
    """The bringup node, spun in a thread of its own, in a context of its own."""

    def __init__(self, ros_args: list[str], children: Sequence[Child] = ()) -> None:
        """`children`: checked while waiting, so an early exit is reported at once."""
        super().__init__("snake-bringup", "bringup", ros_args, parameter_services=False)
        self.children = list(children)
        self.lock = threading.Lock()
        self.odom: list[tuple[float, float, float]] = []
        self.poses: list[tuple[float, np.ndarray]] = []
        self.node.create_subscription(Odometry, TOPIC_ODOM, self._on_odom, STATE_QOS)
        self.node.create_subscription(PoseArray, TOPIC_LINK_POSES, self._on_poses, STATE_QOS)
        self.start_spinning()

    def _on_odom(self, msg: Any) -> None:
        p = msg.pose.pose.position
        with self.lock:
            self.odom.append((_seconds(msg.header.stamp), p.x, p.y))

    def _on_poses(self, msg: Any) -> None:
        xy = np.array([[q.position.x, q.position.y] for q in msg.poses])
        with self.lock:
            self.poses.append((_seconds(msg.header.stamp), xy))

    def snapshot(self) -> Recording:
        """Everything recorded so far."""
        with self.lock:
            odom, poses = list(self.odom), list(self.poses)
        return Recording(odom=np.array(odom).reshape(-1, 3),
                         pose_t=np.array([p[0] for p in poses]),
                         poses=np.array([p[1] for p in poses]).reshape(len(poses), -1, 2))

    def latest_stamp(self) -> float:
        with self.lock:
            return self.odom[-1][0] if self.odom else -math.inf

    def check(self) -> None:
        for child in self.children:
            child.check_alive()  # RuntimeError at once, naming the child that exited

    def timeout_error(self, what: str, timeout: float) -> Exception:
        return TimeoutError(f"{what} within {timeout:g} s")

    def gait_follows_clock(self) -> bool:
        """Whether the gait node (in our namespace) subscribes to /clock."""
        ns = self.node.get_namespace()
        return any(info.node_name == GAIT_NODE and info.node_namespace == ns
                   for info in self.node.get_subscriptions_info_by_topic("/clock"))

    def wait_for_stack(self, timeout: float, sim: bool) -> None:
        n = self.node
        self.wait_for(lambda: n.count_subscribers(TOPIC_VALVE_STATES) >= 1
                      and n.count_subscribers(TOPIC_PRESSURE_SETPOINTS) >= 1
                      and n.count_publishers(TOPIC_VALVE_STATES) >= 1, timeout,
                      "the gait and the actuator node did not discover each other")
        if sim:
            self.wait_for(lambda: self.gait_follows_clock() and bool(self.odom),
                          timeout, "the gait did not subscribe to the simulation's /clock")

    def enable(self, on: bool, timeout: float) -> str:
        """Start or stop the gait; its answer's message."""
        from std_srvs.srv import SetBool

        deadline = time.monotonic() + timeout
        while True:  # in sim time the gait refuses to start until its first /clock: ask again
            res = self.call(SERVICE_GAIT_ENABLE, SetBool, SetBool.Request(data=on), timeout)
            if res.success or time.monotonic() > deadline:
                return str(res.message)
            self.check()
            time.sleep(0.05)  # poll interval

    def gait_parameters(self, timeout: float) -> dict[str, float]:
        """The gait's period (s) and pressure (MPa), as it runs them."""
        from rcl_interfaces.srv import GetParameters

        names = ["period", "pressure"]
        res = self.call(f"{GAIT_NODE}/get_parameters", GetParameters,
                        GetParameters.Request(names=names), timeout)
        return {n: float(v.double_value) for n, v in zip(names, res.values, strict=True)}
