"""The campaign's node in one stack's domain: the stack's client (snake_control.stack.client)
that also records every trial.

Raw subscriptions (no deserialising on the way in) write each message into the running trial's
bag (snake_control.campaign.bag); the poses for the speed are kept too: `odom` on the
simulation, `tracker_topic` on the robot. A stop returns only once the recording has taken the
gait's safe state on both command topics, so a busy campaign's bag ends with the whole trial.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

from snake_control.campaign.bag import TrialBag
from snake_control.campaign.speed import Pose2D, yaw_from_quaternion
from snake_control.stack.client import StackClient
from snake_msgs_py.contract import TOPIC_DIAGNOSTICS, TOPIC_PRESSURE_SETPOINTS, TOPIC_VALVE_STATES

#: Reader queue of each of the campaign's subscriptions (messages).
RECORDER_DEPTH = 2000
#: The message types a tracker may publish its poses as.
TRACKER_TYPES = ("geometry_msgs/msg/PoseStamped", "nav_msgs/msg/Odometry")


def msg_class(msgtype: str) -> Any:
    """The rclpy message class of `pkg/msg/Name`."""
    import importlib

    pkg, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _stamp_s(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


class TrialRecorder(StackClient):
    """Records `topics` (name -> rosbag2 type) into the current trial's bag."""

    def __init__(self, domain_id: int, ros_args: list[str], sim: bool, topics: dict[str, str],
                 tracker_topic: str, check: Callable[[], None]) -> None:
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        from snake_msgs_py.messages import COMMAND_QOS

        super().__init__("snake-campaign", "campaign", ros_args, sim=sim, check=check,
                         domain_id=domain_id, use_sim_time=sim, subscribe_diagnostics=False)
        self.lock = threading.Lock()
        self.topics = dict(topics)
        self.pose_topic = "odom" if sim else tracker_topic
        self.bag: TrialBag | None = None
        self.poses: list[Pose2D] | None = None
        self.latest_pose_t = -math.inf
        self.last_pose: Pose2D | None = None
        # after a stop: the command topics whose safe state has not been taken yet (a topic's
        # messages are taken in order, so once it has, everything before it is recorded)
        self.awaiting_safe: set[str] = set()
        # The stack's reliable QoS with a deep reader queue: a busy campaign process (many
        # messages a second at a high factor) takes them late but loses none; the tracker's
        # subscription is best effort, which matches a camera's publisher of either kind.
        self._qos = QoSProfile(reliability=COMMAND_QOS.reliability,
                               durability=COMMAND_QOS.durability,
                               history=HistoryPolicy.KEEP_LAST, depth=RECORDER_DEPTH)
        self._tracker_qos = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                                       history=HistoryPolicy.KEEP_LAST, depth=RECORDER_DEPTH)
        for topic, msgtype in topics.items():
            self._subscribe(topic, msgtype, self._qos)
        self.start_spinning()

    def _subscribe(self, topic: str, msgtype: str, qos: Any) -> None:
        def on_raw(data: bytes) -> None:
            self._on_raw(topic, data)

        self.node.create_subscription(msg_class(msgtype), topic, on_raw, qos, raw=True)

    def add_tracker(self, timeout: float) -> str:
        """Find the tracker topic's type (PoseStamped or Odometry) and record it; its type."""
        topic = self.pose_topic
        types: list[str] = []

        def published() -> bool:
            types[:] = [i.topic_type for i in self.node.get_publishers_info_by_topic(topic)]
            return bool(types)

        self.wait_for(published, timeout, f"a publisher on tracker_topic {topic}")
        if types[0] not in TRACKER_TYPES:
            raise RuntimeError(f"tracker_topic {topic} carries {types[0]}; allowed: "
                               + " or ".join(TRACKER_TYPES))
        self.topics[topic] = types[0]
        self._subscribe(topic, types[0], self._tracker_qos)
        self.wait_for(lambda: self.latest_pose_t > -math.inf, timeout,
                      f"a first pose on tracker_topic {topic}")
        return types[0]

    def _on_raw(self, topic: str, data: bytes) -> None:
        t_ns = int(self.node.get_clock().now().nanoseconds)
        pose = self._pose(data) if topic == self.pose_topic else None
        if topic in self.awaiting_safe and self._is_safe(topic, data):
            self.awaiting_safe.discard(topic)
        with self.lock:
            bag = self.bag
            if pose is not None:
                self.latest_pose_t = max(self.latest_pose_t, pose.t)
                self.last_pose = pose
                if self.poses is not None:
                    self.poses.append(pose)
        if bag is not None:
            bag.write(topic, t_ns, data)
        if topic == TOPIC_DIAGNOSTICS and not self.sim:
            # the link state after the bag has the report: a trial's gait starts only after
            # a report in its own bag said the link is up
            from rclpy.serialization import deserialize_message

            self.take_diagnostics(deserialize_message(data, msg_class(self.topics[topic])))

    def _is_safe(self, topic: str, data: bytes) -> bool:
        """Whether a command message is the safe state (every valve vented, setpoints zero)."""
        from rclpy.serialization import deserialize_message

        msg = deserialize_message(data, msg_class(self.topics[topic]))
        return not any(msg.data)

    def _pose(self, data: bytes) -> Pose2D:
        from rclpy.serialization import deserialize_message

        msg = deserialize_message(data, msg_class(self.topics[self.pose_topic]))
        pose = msg.pose.pose if hasattr(msg.pose, "pose") else msg.pose
        q = pose.orientation
        return Pose2D(_stamp_s(msg.header.stamp), float(pose.position.x),
                      float(pose.position.y), yaw_from_quaternion(q.z, q.w, q.x, q.y))

    # --- trials -------------------------------------------------------------------------------

    def start_trial(self, bag: TrialBag) -> None:
        """Record into `bag`; on the robot the poses start with the tracker's newest so far
        (where the robot stands; the simulation publishes its reset state itself)."""
        with self.lock:
            self.bag = bag
            self.poses = [] if self.sim or self.last_pose is None else [self.last_pose]

    def end_trial(self) -> list[Pose2D]:
        with self.lock:
            bag, poses = self.bag, self.poses or []
            self.bag, self.poses = None, None
        if bag is not None:
            bag.close()
        return poses

    def now(self) -> float:
        """The stack's time: the newest odometry stamp in sim time, the system clock else."""
        if self.sim:
            with self.lock:
                return self.latest_pose_t
        return time.time()

    def stop_gait(self, timeout: float, stop: threading.Event | None = None) -> None:
        """Stop the gait; return once the recording has taken its safe state on both command
        topics (a busy campaign takes messages late: the trial's are all in before its end)."""
        self.awaiting_safe = {TOPIC_VALVE_STATES, TOPIC_PRESSURE_SETPOINTS}
        super().stop_gait(timeout, stop)
        self.wait_for(lambda: not self.awaiting_safe, timeout,
                      "the gait's safe state in the recording", stop)
