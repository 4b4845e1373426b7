"""RViz markers of the simulated robot: links, chambers coloured by their drive, the path.

All in frame `odom`, namespace per kind: `links` (one CUBE per link, ids 0-8 tail first),
`chambers` (one LINE_STRIP per chamber along its side of the segment, ids 0-5 in valve order,
red when pressurized, blue when vented), `path` (the centre of mass's path, id 0).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from snake_msgs_py.contract import FRAME_ODOM
from snake_msgs_py.messages import yaw_quaternion
from snake_msgs_py.robot import N_SEGMENTS

PATH_POINTS = 2000
#: The path gets a point each time the centre of mass has moved this far.
PATH_STEP_M = 0.001


class MarkerBuilder:
    """Keeps the path and turns one state of the simulation into a MarkerArray."""

    def __init__(self, link_length_m: float, half_width_m: float) -> None:
        self.link_length = link_length_m
        self.half_width = half_width_m
        self.path: deque[tuple[float, float]] = deque(maxlen=PATH_POINTS)

    def _marker(self, stamp: Time, ns: str, mid: int, kind: int) -> Marker:
        m = Marker()
        m.header.stamp = stamp
        m.header.frame_id = FRAME_ODOM
        m.ns, m.id, m.type, m.action = ns, mid, kind, Marker.ADD
        m.pose.orientation.w = 1.0
        return m

    def build(self, stamp: Time, link_poses: np.ndarray, com: np.ndarray,
              chamber_drive: np.ndarray) -> MarkerArray:
        """link_poses (9, 3) x, y, theta; chamber_drive w_k in [-1, 1], valve order."""
        here = (float(com[0]), float(com[1]))
        if not self.path or math.dist(self.path[-1], here) >= PATH_STEP_M:
            self.path.append(here)
        out = MarkerArray()
        for i, (x, y, theta) in enumerate(link_poses):
            m = self._marker(stamp, "links", i, Marker.CUBE)
            m.pose.position.x, m.pose.position.y = float(x), float(y)
            m.pose.orientation = yaw_quaternion(float(theta))
            m.scale.x, m.scale.y, m.scale.z = self.link_length * 0.95, 2 * self.half_width, 0.01
            m.color = ColorRGBA(r=0.6, g=0.6, b=0.6, a=1.0)
            out.markers.append(m)
        for k, w in enumerate(chamber_drive):
            seg, side = divmod(k, 2)
            sign = 1.0 if side == 0 else -1.0  # left is +normal
            m = self._marker(stamp, "chambers", k, Marker.LINE_STRIP)
            m.scale.x = 0.004
            for x, y, theta in link_poses[3 * seg:3 * seg + 3]:
                nx, ny = -math.sin(theta), math.cos(theta)
                m.points.append(Point(x=float(x + sign * self.half_width * nx),
                                      y=float(y + sign * self.half_width * ny), z=0.006))
            level = 0.5 * (float(w) + 1.0)
            m.color = ColorRGBA(r=level, g=0.1, b=1.0 - level, a=1.0)
            out.markers.append(m)
        path = self._marker(stamp, "path", 0, Marker.LINE_STRIP)
        path.scale.x = 0.002
        path.color = ColorRGBA(r=0.1, g=0.7, b=0.1, a=1.0)
        path.points = [Point(x=x, y=y, z=0.0) for x, y in self.path]
        out.markers.append(path)
        assert len(out.markers) == 9 + 2 * N_SEGMENTS + 1
        return out
