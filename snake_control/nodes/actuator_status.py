"""What the actuators report: applied/valve_states, applied/pressures and /diagnostics.

The one publisher of these topics for both the simulation node and the hardware bridge, so a
consumer cannot tell them apart. The owner node feeds it (`applied`, `command_accepted`,
`command_refused`, `set_link`, `set_watchdog`); it publishes /diagnostics on its own timer.

/diagnostics carries one DiagnosticStatus named `snake_control: actuators` with `hardware_id`
and these keys (values are strings, as DiagnosticStatus requires):

- `link`: `up`, `down` or `connecting` (the sim is always `up`)
- `firmware version`: the firmware's reply, or `snake_sim <version> (simulated)`
- `status age s`: seconds since the actuators last reported (sim: since the last step)
- `command age s`: seconds since the last accepted command, `never` before the first
- `commands accepted`, `commands refused`: counters since start
- `refused <kind>`: one counter per kind in snake_msgs_py.messages.REFUSAL_KINDS (always
  present), plus any kind a back end adds (from its first refusal on)
- `last refusal`: the reason of the most recent refused message
- `watchdog`: `ok`, or `tripped: vented` once commands stopped for COMMAND_TIMEOUT_S

Level: ERROR if the link is not up or the status is older than `stale_after_s`; WARN if the
watchdog has tripped or a command was refused since the previous report; else OK.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, UInt8MultiArray

from snake_msgs_py.contract import TOPIC_APPLIED_PRESSURES, TOPIC_APPLIED_VALVES, TOPIC_DIAGNOSTICS
from snake_msgs_py.messages import (
    COMMAND_QOS,
    DIAGNOSTICS_QOS,
    REFUSAL_KINDS,
    pressures_to_msg,
    valves_to_msg,
)

STATUS_NAME = "snake_control: actuators"

LINK_UP = "up"
LINK_DOWN = "down"
LINK_CONNECTING = "connecting"


class ActuatorStatus:
    """Publishes the applied actuator state and the diagnostics of one actuator back end."""

    def __init__(self, node: Node, *, hardware_id: str, firmware_version: str,
                 diagnostics_period_s: float = 1.0, stale_after_s: float = 1.0,
                 stamp: Callable[[], TimeMsg] | None = None) -> None:
        """`stamp`: the header stamp of /diagnostics (default: the node clock's now)."""
        self._node = node
        self._stamp = stamp or (lambda: node.get_clock().now().to_msg())
        self.hardware_id = hardware_id
        self.firmware_version = firmware_version
        self.stale_after_s = stale_after_s
        self._valves_pub = node.create_publisher(UInt8MultiArray, TOPIC_APPLIED_VALVES,
                                                 COMMAND_QOS)
        self._pressures_pub = node.create_publisher(Float64MultiArray, TOPIC_APPLIED_PRESSURES,
                                                    COMMAND_QOS)
        self._diag_pub = node.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS,
                                               DIAGNOSTICS_QOS)
        self.link = LINK_CONNECTING
        self.watchdog_tripped = False
        self.accepted = 0
        self.refused: dict[str, int] = dict.fromkeys(REFUSAL_KINDS, 0)
        self.last_refusal = ""
        self._refused_at_last_report = 0
        self._last_status_mono: float | None = None
        self._last_command_mono: float | None = None
        #: Owner-specific keys appended to the report (the bridge's link and firmware counters).
        self.extra_values: dict[str, str] = {}
        # Wall time on purpose: a stale link is stale in real seconds, whatever the sim clock.
        self._timer = node.create_timer(diagnostics_period_s, self.publish_diagnostics,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    # --- fed by the owner -------------------------------------------------------------------

    def applied(self, valves: Sequence[int], pressures_pa: Sequence[float] | np.ndarray) -> None:
        """Publish what the actuators do now (the owner's fresh status)."""
        self._last_status_mono = time.monotonic()
        self._valves_pub.publish(valves_to_msg(valves))
        self._pressures_pub.publish(pressures_to_msg([max(0.0, float(p)) for p in pressures_pa]))

    def command_accepted(self) -> None:
        self.accepted += 1
        self._last_command_mono = time.monotonic()

    def command_refused(self, kind: str, reason: str) -> None:
        """Count a refused message; log the first of each kind (a flood must not flood logs)."""
        self.refused.setdefault(kind, 0)  # a back end may add kinds of its own
        if self.refused[kind] == 0:
            self._node.get_logger().error(
                f"refused a {kind} command, not applied: {reason} "
                "(further refusals of this kind are only counted in /diagnostics)")
        self.refused[kind] += 1
        self.last_refusal = reason

    def set_link(self, state: str) -> None:
        self.link = state

    def set_watchdog(self, tripped: bool) -> None:
        self.watchdog_tripped = tripped

    @property
    def refused_total(self) -> int:
        return sum(self.refused.values())

    # --- the report ---------------------------------------------------------------------------

    def status(self) -> DiagnosticStatus:
        now = time.monotonic()
        status_age = math.inf if self._last_status_mono is None else now - self._last_status_mono
        refused_total = self.refused_total
        if self.link != LINK_UP or status_age > self.stale_after_s:
            level, message = DiagnosticStatus.ERROR, (
                f"link {self.link}" if self.link != LINK_UP
                else f"no actuator status for {status_age:.1f} s")
        elif self.watchdog_tripped:
            level, message = DiagnosticStatus.WARN, "no commands: watchdog vented the chambers"
        elif refused_total > self._refused_at_last_report:
            level, message = DiagnosticStatus.WARN, f"refused a command: {self.last_refusal}"
        else:
            level, message = DiagnosticStatus.OK, "ok"
        self._refused_at_last_report = refused_total
        values = {
            "link": self.link,
            "firmware version": self.firmware_version,
            "status age s": "never" if math.isinf(status_age) else f"{status_age:.3f}",
            "command age s": ("never" if self._last_command_mono is None
                              else f"{now - self._last_command_mono:.3f}"),
            "commands accepted": str(self.accepted),
            "commands refused": str(refused_total),
            **{f"refused {k}": str(n) for k, n in self.refused.items()},
            "last refusal": self.last_refusal,
            "watchdog": "tripped: vented" if self.watchdog_tripped else "ok",
            **self.extra_values,
        }
        return DiagnosticStatus(level=level, name=STATUS_NAME, message=message,
                                hardware_id=self.hardware_id,
                                values=[KeyValue(key=k, value=v) for k, v in values.items()])

    def publish_diagnostics(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self._stamp()
        msg.status = [self.status()]
        self._diag_pub.publish(msg)
