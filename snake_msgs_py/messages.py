"""Conversions between contract values and standard ROS messages, and the QoS of each topic.

Only common_interfaces types are used, so the stack runs alike on an apt-installed ROS 2 and on
the PyPI wheels:
valve states are std_msgs/UInt8MultiArray (six entries, 0 vented, 1 open), pressures are
std_msgs/Float64MultiArray (three entries, gauge pascals). The layout's dimension label names the
order, so a reader of a bag can tell what each entry is.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, UInt8MultiArray

from snake_msgs_py.contract import (
    N_SEGMENTS,
    N_VALVES,
    REGULATOR_NAMES,
    VALVE_NAMES,
    CommandError,
    check_pressures,
    check_valves,
)

#: Commands and applied state: every message matters, the newest most.
COMMAND_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
)
#: Odometry, poses, joint states, markers: what RViz subscribes to by default.
STATE_QOS = COMMAND_QOS

VALVE_LABEL = "valve:" + ",".join(VALVE_NAMES)
PRESSURE_LABEL = "regulator_pa:" + ",".join(REGULATOR_NAMES)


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


def valves_from_msg(msg: UInt8MultiArray) -> tuple[int, ...]:
    """The six valve states of `msg`; CommandError if it is malformed."""
    return check_valves(list(bytes(msg.data)) if isinstance(msg.data, bytes) else list(msg.data))


def pressures_from_msg(msg: Float64MultiArray, max_pa: float) -> tuple[float, ...]:
    """The three setpoints of `msg` in pascals; CommandError if malformed or above `max_pa`."""
    return check_pressures([float(p) for p in msg.data], max_pa)


__all__ = [
    "COMMAND_QOS",
    "STATE_QOS",
    "CommandError",
    "pressures_from_msg",
    "pressures_to_msg",
    "valves_from_msg",
    "valves_to_msg",
]
