"""Bringup's own node: the stack's client (snake_control.stack.client) that records the path.

It subscribes to `odom` and `link_poses` and keeps every stamped sample; `snapshot()` hands
them over as plain arrays for snake_control.bringup.report, plot and csv_file.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry

from snake_control.bringup.report import Recording
from snake_control.stack.client import StackClient
from snake_msgs_py.contract import TOPIC_LINK_POSES, TOPIC_ODOM
from snake_msgs_py.messages import STATE_QOS


def _seconds(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


class Recorder(StackClient):
    """The bringup node, spun in a thread of its own, in a context of its own."""

    def __init__(self, ros_args: list[str], sim: bool,
                 check: Callable[[], None] = lambda: None) -> None:
        """`check`: the launcher's, called while waiting, so an early exit is reported at once."""
        super().__init__("snake-bringup", "bringup", ros_args, sim=sim, check=check)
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

    def timeout_error(self, what: str, timeout: float) -> Exception:
        return TimeoutError(f"{what} within {timeout:g} s")
