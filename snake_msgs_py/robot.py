"""The robot's structure: how many segments, links, valves and regulators, their names and order.

These are the physical robot's counts, which the topics, the serial protocol and the firmware's
pin tables carry; they stay fixed whatever a simulation may one day vary. Order (the same
everywhere: topics, simulator, serial protocol, firmware pins): valve index k = 2*(s-1) + side,
segment s = 1 tail, 2 middle, 3 head, side 0 = left, 1 = right. Regulator index s-1, one per
segment. Left is the robot's left looking from tail to head. Links and joints count from the tail.
"""

from __future__ import annotations

N_SEGMENTS = 3
LINKS_PER_SEGMENT = 3
N_LINKS = N_SEGMENTS * LINKS_PER_SEGMENT
N_JOINTS = N_LINKS - 1
N_VALVES = 2 * N_SEGMENTS      # one valve per chamber, a chamber on each side of each segment
N_REGULATORS = N_SEGMENTS      # one regulator per segment

SEGMENT_NAMES = ("tail", "middle", "head")
SIDE_NAMES = ("left", "right")
VALVE_NAMES = tuple(f"{seg}_{side}" for seg in SEGMENT_NAMES for side in SIDE_NAMES)
REGULATOR_NAMES = tuple(f"{seg}_regulator" for seg in SEGMENT_NAMES)
JOINT_NAMES = tuple(f"joint_{j}" for j in range(1, N_JOINTS + 1))
LINK_NAMES = tuple(f"link_{i}" for i in range(1, N_LINKS + 1))

#: A valve's two states, as on the topics and in the serial protocol.
VALVE_VENTED = 0
VALVE_OPEN = 1
