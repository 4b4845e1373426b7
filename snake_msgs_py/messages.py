"""Conversions between contract values and standard ROS messages, the QoS of each topic, and the
table of topics itself (`TOPICS`, which docs/ros.md's table mirrors).

Only common_interfaces types are used, so the stack runs alike on an apt-installed ROS 2 and on
the PyPI wheels:
valve states are std_msgs/UInt8MultiArray (six entries, 0 vented, 1 open), pressures are
std_msgs/Float64MultiArray (three entries, gauge pascals). The layout's dimension label names the
order, so a reader of a bag can tell what each entry is.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, PoseArray, Quaternion
from nav_msgs.msg import Odometry
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, UInt8MultiArray

from snake_msgs_py.command import Command
from snake_msgs_py.contract import (
    FRAME_BASE,
    FRAME_ODOM,
    SERVICE_GAIT_ENABLE,
    TOPIC_APPLIED_PRESSURES,
    TOPIC_APPLIED_VALVES,
    TOPIC_DIAGNOSTICS,
    TOPIC_GAIT_NEXT_EVENT,
    TOPIC_GAIT_STARTED_AT,
    TOPIC_JOINT_STATES,
    TOPIC_LINK_POSES,
    TOPIC_MARKERS,
    TOPIC_ODOM,
    TOPIC_PRESSURE_SETPOINTS,
    TOPIC_SIM_RESET_AT,
    TOPIC_VALVE_STATES,
    CommandError,
    check_pressures,
    check_valves,
)
from snake_msgs_py.robot import (
    JOINT_NAMES,
    N_JOINTS,
    N_LINKS,
    N_SEGMENTS,
    N_VALVES,
    REGULATOR_NAMES,
    VALVE_NAMES,
    VALVE_OPEN,
    VALVE_VENTED,
)

#: Commands and applied state: every message matters, the newest most.
COMMAND_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
)
#: gait/next_event: only the newest announcement matters, and a simulation whose subscription
#: is matched after the gait announced its first edge must still get it (transient local, as a
#: latched topic).
NEXT_EVENT_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
)
#: gait/started_at and sim/reset_at: the newest answer, kept for a reader that joins late.
LATCHED_QOS = NEXT_EVENT_QOS
#: Odometry, poses, joint states, markers: what RViz subscribes to by default.
STATE_QOS = COMMAND_QOS
#: /diagnostics, as diagnostic_aggregator and rqt_robot_monitor expect it.
DIAGNOSTICS_QOS = COMMAND_QOS
#: /clock from the simulation node: best effort, newest only (rclcpp's ClockQoS; rclpy's own
#: /clock subscription is best effort too).
CLOCK_QOS = QoSProfile(
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
)

VALVE_LABEL = "valve:" + ",".join(VALVE_NAMES)
PRESSURE_LABEL = "regulator_pa:" + ",".join(REGULATOR_NAMES)


#: Kinds of refused command, as counted in /diagnostics and logged once each.
REFUSAL_KINDS = (
    "valve_states wrong length",
    "valve_states out of range",
    "pressure_setpoints wrong length",
    "pressure_setpoints not finite",
    "pressure_setpoints out of range",
)


class MalformedCommand(CommandError):  # noqa: N818 - the name the bridge imports
    """A refused command message; `kind` is one of REFUSAL_KINDS."""

    def __init__(self, kind: str, reason: str) -> None:
        super().__init__(reason)
        self.kind = kind


@dataclass(frozen=True)
class TopicSpec:
    """One row of the topic table: the contract between the gait, the sim/bridge and users."""

    name: str
    msg_type: str
    qos: str
    units: str
    publisher: str
    subscribers: str


TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec(TOPIC_VALVE_STATES, "std_msgs/UInt8MultiArray", "reliable, volatile, last 10",
              "6 × {0 vented, 1 open}, order " + ", ".join(VALVE_NAMES),
              "gait", "sim or bridge"),
    TopicSpec(TOPIC_PRESSURE_SETPOINTS, "std_msgs/Float64MultiArray",
              "reliable, volatile, last 10",
              "3 × gauge Pa, order " + ", ".join(REGULATOR_NAMES), "gait", "sim or bridge"),
    TopicSpec(TOPIC_APPLIED_VALVES, "std_msgs/UInt8MultiArray", "reliable, volatile, last 10",
              "as valve_states: what the actuators do now", "sim or bridge", "users"),
    TopicSpec(TOPIC_APPLIED_PRESSURES, "std_msgs/Float64MultiArray",
              "reliable, volatile, last 10",
              "3 × gauge Pa delivered by the regulators", "sim or bridge", "users"),
    TopicSpec(TOPIC_DIAGNOSTICS, "diagnostic_msgs/DiagnosticArray", "reliable, volatile, last 10",
              "link, version, ages in s, command counters, watchdog", "sim or bridge", "users"),
    TopicSpec(TOPIC_ODOM, "nav_msgs/Odometry", "reliable, volatile, last 10",
              "m, rad, m/s; centre of mass in frame odom, child base_link", "sim", "users"),
    TopicSpec(TOPIC_LINK_POSES, "geometry_msgs/PoseArray", "reliable, volatile, last 10",
              "m, 9 link centroids tail first, frame odom", "sim", "users"),
    TopicSpec(TOPIC_JOINT_STATES, "sensor_msgs/JointState", "reliable, volatile, last 10",
              "rad, rad/s; joint_1 … joint_8 tail first", "sim", "users"),
    TopicSpec(TOPIC_MARKERS, "visualization_msgs/MarkerArray", "reliable, volatile, last 10",
              "m; links, chambers (red = pressurized), path", "sim", "RViz"),
    TopicSpec("/clock", "rosgraph_msgs/Clock", "best effort, volatile, last 1",
              "s (sim time), only with use_sim_time", "sim", "every node"),
    TopicSpec(TOPIC_GAIT_NEXT_EVENT, "std_msgs/Float64MultiArray",
              "reliable, transient local, last 1",
              "s (sim time), 0/1, Pa: [the gait's next edge (0 when stopped), the 6 valve "
              "states and 3 setpoints it has just sent]; only with use_sim_time", "gait",
              "sim with lockstep"),
    TopicSpec(TOPIC_GAIT_STARTED_AT, "builtin_interfaces/Time",
              "reliable, transient local, last 1",
              "s on the gait's clock: the anchor of the pattern, at every start (and to a "
              "start while running)", "gait", "bringup, campaign"),
    TopicSpec(TOPIC_SIM_RESET_AT, "builtin_interfaces/Time", "reliable, transient local, last 1",
              "s (the simulation's clock): the time of the last `sim/reset`", "sim",
              "campaign"),
)


def topic_table_markdown() -> str:
    """The topic table of docs/ros.md, generated from TOPICS so it cannot drift."""
    rows = ["| topic | type | QoS | units | publisher | subscribers |",
            "|---|---|---|---|---|---|"]
    rows += [f"| `{t.name}` | {t.msg_type} | {t.qos} | {t.units} | {t.publisher} | "
             f"{t.subscribers} |" for t in TOPICS]
    return "\n".join(rows)


def valves_to_msg(valves: Sequence[int]) -> UInt8MultiArray:
    msg = UInt8MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=VALVE_LABEL, size=N_VALVES, stride=N_VALVES)]
    msg.data = [int(v) for v in check_valves(valves)]
    return msg


def pressures_to_msg(pressures_pa: Sequence[float], max_pa: float = math.inf) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=PRESSURE_LABEL, size=N_SEGMENTS,
                                          stride=N_SEGMENTS)]
    msg.data = [float(p) for p in check_pressures(pressures_pa, max_pa)]
    return msg


def _valve_values(msg: UInt8MultiArray) -> list[int]:
    return list(bytes(msg.data)) if isinstance(msg.data, bytes) else [int(v) for v in msg.data]


def valves_from_msg(msg: UInt8MultiArray) -> tuple[int, ...]:
    """The six valve states of `msg`; MalformedCommand (a CommandError) if it is malformed."""
    values = _valve_values(msg)
    try:
        return check_valves(values)
    except CommandError as exc:
        kind = ("valve_states wrong length" if len(values) != N_VALVES
                else "valve_states out of range")
        raise MalformedCommand(kind, str(exc)) from None


def pressures_from_msg(msg: Float64MultiArray, max_pa: float) -> tuple[float, ...]:
    """The three setpoints of `msg` in pascals; MalformedCommand if malformed or above `max_pa`."""
    values = [float(p) for p in msg.data]
    try:
        return check_pressures(values, max_pa)
    except CommandError as exc:
        if len(values) != N_SEGMENTS:
            kind = "pressure_setpoints wrong length"
        elif not all(math.isfinite(p) for p in values):
            kind = "pressure_setpoints not finite"
        else:
            kind = "pressure_setpoints out of range"
        raise MalformedCommand(kind, str(exc)) from None


# --- the gait's announcement (sim time, for the simulation's lockstep) ----------------------

#: gait/next_event's entries: the next edge's time, then the command just sent for this one.
NEXT_EVENT_LABELS = ("next_edge_s", VALVE_LABEL, PRESSURE_LABEL)
NEXT_EVENT_SIZE = 1 + N_VALVES + N_SEGMENTS


@dataclass(frozen=True)
class NextEvent:
    """When the gait's command changes next (node-clock s, inf when stopped) and the command it
    has just published: the simulation holds its clock at the next edge until it has received
    that command there (content, not arrival order, tells it the answer is in)."""

    next_edge_s: float
    sent: Command


def next_event_to_msg(event: NextEvent) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=size, stride=size) for label, size
                      in zip(NEXT_EVENT_LABELS, (1, N_VALVES, N_SEGMENTS), strict=True)]
    t = event.next_edge_s if math.isfinite(event.next_edge_s) else 0.0
    msg.data = [t, *map(float, event.sent.valves), *event.sent.pressures_pa]
    return msg


def next_event_from_msg(msg: Float64MultiArray) -> NextEvent:
    """The announcement in `msg` (0 s: stopped, no next edge); CommandError if malformed."""
    values = [float(v) for v in msg.data]
    if len(values) != NEXT_EVENT_SIZE:
        raise CommandError(f"gait/next_event has {len(values)} entries: allowed is exactly "
                           f"{NEXT_EVENT_SIZE} (next edge s, {N_VALVES} valves, "
                           f"{N_SEGMENTS} setpoints Pa)")
    valves = check_valves([round(v) for v in values[1:1 + N_VALVES]])
    pressures = check_pressures(values[1 + N_VALVES:], math.inf)
    t = values[0]
    return NextEvent(t if t > 0.0 else math.inf, Command(valves, pressures))


# --- robot state (simulation node; a future state estimator publishes the same) --------------


def yaw_quaternion(yaw: float) -> Quaternion:
    """A rotation by `yaw` (rad) about z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


#: A sequence of numbers or a numpy array of them.
Numbers = Sequence[float] | npt.NDArray[np.floating[Any]]


def odometry_msg(stamp: Time, com_xy: Numbers, heading: float,
                 com_velocity_xy: Numbers, yaw_rate: float) -> Odometry:
    """Centre of mass in `odom`, child `base_link` (x along the mean body axis, tail to head).

    The twist is in base_link, as nav_msgs/Odometry specifies: the velocity rotated by -heading.
    """
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = FRAME_ODOM
    msg.child_frame_id = FRAME_BASE
    msg.pose.pose.position.x = float(com_xy[0])
    msg.pose.pose.position.y = float(com_xy[1])
    msg.pose.pose.orientation = yaw_quaternion(heading)
    c, s = math.cos(heading), math.sin(heading)
    vx, vy = float(com_velocity_xy[0]), float(com_velocity_xy[1])
    msg.twist.twist.linear.x = c * vx + s * vy
    msg.twist.twist.linear.y = -s * vx + c * vy
    msg.twist.twist.angular.z = float(yaw_rate)
    return msg


def link_poses_msg(stamp: Time,
                   poses: Sequence[Sequence[float]] | npt.NDArray[np.floating[Any]]
                   ) -> PoseArray:
    """The nine link centroids (x, y, theta), tail first, in `odom`."""
    if len(poses) != N_LINKS:
        raise ValueError(f"link poses has {len(poses)} rows; exactly {N_LINKS} allowed")
    msg = PoseArray()
    msg.header.stamp = stamp
    msg.header.frame_id = FRAME_ODOM
    for x, y, theta in poses:
        pose = Pose()
        pose.position.x, pose.position.y = float(x), float(y)
        pose.orientation = yaw_quaternion(float(theta))
        msg.poses.append(pose)
    return msg


def joint_state_msg(stamp: Time, angles: Numbers, velocities: Numbers) -> JointState:
    """joint_1 … joint_8 (tail first): angle of link j+1 relative to link j, rad and rad/s."""
    if len(angles) != N_JOINTS or len(velocities) != N_JOINTS:
        raise ValueError(f"joint state needs {N_JOINTS} angles and velocities")
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(JOINT_NAMES)
    msg.position = [float(a) for a in angles]
    msg.velocity = [float(v) for v in velocities]
    return msg


__all__ = [
    "CLOCK_QOS",
    "COMMAND_QOS",
    "DIAGNOSTICS_QOS",
    "LATCHED_QOS",
    "NEXT_EVENT_QOS",
    "REFUSAL_KINDS",
    "SERVICE_GAIT_ENABLE",
    "STATE_QOS",
    "TOPICS",
    "VALVE_OPEN",
    "VALVE_VENTED",
    "CommandError",
    "MalformedCommand",
    "NextEvent",
    "TopicSpec",
    "joint_state_msg",
    "link_poses_msg",
    "next_event_from_msg",
    "next_event_to_msg",
    "odometry_msg",
    "pressures_from_msg",
    "pressures_to_msg",
    "topic_table_markdown",
    "valves_from_msg",
    "valves_to_msg",
    "yaw_quaternion",
]
