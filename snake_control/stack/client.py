"""The stack's client: a node that waits for the gait and the simulation (or bridge) and calls
them, shared by bringup and the campaign.

Answers come as data, never as prose: the gait publishes its anchor on `gait/started_at` and the
simulation its reset time on `sim/reset_at` (builtin_interfaces/Time, latched: reliable,
transient local, last 1), each before it answers the call; a call's answer is the first message
on that topic received after the call was made. On the robot the bridge's link state comes from
the `link` value of its /diagnostics report (`up` once the firmware has said READY).

rclpy is imported when a client is made, not with this module (tests/unit/test_pure_core.py).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from snake_control.nodes.threaded_node import ThreadedNode
from snake_msgs_py.contract import (
    SERVICE_GAIT_ENABLE,
    SERVICE_SIM_RESET,
    TOPIC_DIAGNOSTICS,
    TOPIC_GAIT_NEXT_EVENT,
    TOPIC_GAIT_STARTED_AT,
    TOPIC_PRESSURE_SETPOINTS,
    TOPIC_SIM_RESET_AT,
    TOPIC_VALVE_STATES,
)

#: The gait's node name: its services and parameters are relative to the namespace.
GAIT_NODE = "gait"


class StopRequestedError(Exception):
    """The caller's stop event was set while waiting (Ctrl-C): what was waited for, not done."""


class Latched:
    """The messages received on one latched time topic: how many, and the newest (s)."""

    def __init__(self) -> None:
        self.count = 0
        self.value = math.nan

    def take(self, stamp: Any) -> None:
        self.value = float(stamp.sec) + 1e-9 * float(stamp.nanosec)
        self.count += 1


class StackClient(ThreadedNode):
    """Waits for the stack, sets the gait's parameters, starts and stops it, resets the
    simulation. `check` is the launcher's (a child that exited ends every wait at once)."""

    def __init__(self, program: str, name: str, ros_args: Sequence[str], *, sim: bool,
                 check: Callable[[], None] = lambda: None, domain_id: int | None = None,
                 use_sim_time: bool | None = None, subscribe_diagnostics: bool = True) -> None:
        """`subscribe_diagnostics`: on the robot, follow the bridge's link on /diagnostics
        (False: a subclass that receives /diagnostics itself feeds `take_diagnostics`)."""
        from builtin_interfaces.msg import Time

        from snake_msgs_py.messages import LATCHED_QOS

        super().__init__(program, name, ros_args, domain_id=domain_id,
                         use_sim_time=use_sim_time, parameter_services=False)
        self.sim = sim
        self._check_children = check
        self.started_at = Latched()
        self.reset_at = Latched()
        self.link = ""  # the bridge's link state, from its newest /diagnostics report
        self.link_reports = 0  # how many reports have been received
        self.node.create_subscription(Time, TOPIC_GAIT_STARTED_AT, self.started_at.take,
                                      LATCHED_QOS)
        if sim:
            self.node.create_subscription(Time, TOPIC_SIM_RESET_AT, self.reset_at.take,
                                          LATCHED_QOS)
        elif subscribe_diagnostics:
            from diagnostic_msgs.msg import DiagnosticArray

            from snake_msgs_py.messages import DIAGNOSTICS_QOS

            self.node.create_subscription(DiagnosticArray, TOPIC_DIAGNOSTICS,
                                          self.take_diagnostics, DIAGNOSTICS_QOS)

    def take_diagnostics(self, msg: Any) -> None:
        """A /diagnostics message: the actuators' report's `link` value, if it has one."""
        from snake_control.nodes.actuator_status import STATUS_NAME

        for status in msg.status:
            if status.name == STATUS_NAME:
                self.link = next((kv.value for kv in status.values if kv.key == "link"), "")
                self.link_reports += 1

    # --- waiting ------------------------------------------------------------------------------

    def check(self) -> None:
        self._check_children()

    def wait_for(self, pred: Callable[[], bool], timeout: float, what: str,
                 stop: threading.Event | None = None) -> None:
        """Poll `pred`: RuntimeError if a child exits, TimeoutError after `timeout` wall s,
        StopRequestedError once `stop` is set."""
        def done_or_stopped() -> bool:
            if pred():
                return True
            self.check()  # a child that exited is named, before the stop is taken as the cause
            if stop is not None and stop.is_set():
                raise StopRequestedError(what)
            return False

        super().wait_for(done_or_stopped, timeout, what)

    def gait_follows_clock(self) -> bool:
        """Whether the gait node (in this namespace) subscribes to /clock."""
        ns = self.node.get_namespace()
        return any(info.node_name == GAIT_NODE and info.node_namespace == ns
                   for info in self.node.get_subscriptions_info_by_topic("/clock"))

    def wait_for_stack(self, timeout: float, publishers: Iterable[str] = (TOPIC_VALVE_STATES,),
                       lockstep: bool = False) -> None:
        """Until the gait and the actuator node have discovered each other and this node, with
        a publisher on each of `publishers`; in sim time until the gait follows /clock (and, in
        lockstep, the simulation hears the gait's gait/next_event)."""
        n = self.node
        wanted = list(publishers)
        self.wait_for(lambda: n.count_subscribers(TOPIC_VALVE_STATES) >= 1
                      and n.count_subscribers(TOPIC_PRESSURE_SETPOINTS) >= 1
                      and all(n.count_publishers(t) >= 1 for t in wanted),
                      timeout, "the gait, the " + ("simulation" if self.sim else "bridge")
                      + " and " + self.node.get_name() + " did not discover each other")
        if lockstep:
            self.wait_for(lambda: n.count_publishers(TOPIC_GAIT_NEXT_EVENT) >= 1
                          and n.count_subscribers(TOPIC_GAIT_NEXT_EVENT) >= 1, timeout,
                          f"the gait and the simulation did not discover {TOPIC_GAIT_NEXT_EVENT}")
        if self.sim:
            self.wait_for(self.gait_follows_clock, timeout,
                          "the gait did not subscribe to the simulation's /clock")

    def wait_for_link_up(self, timeout: float, stop: threading.Event | None = None) -> None:
        """On the robot: until a /diagnostics report received from now on says the bridge's
        link is up (the firmware has said READY), so the gait's first commands reach it."""
        from snake_control.nodes.actuator_status import LINK_UP

        seen = self.link_reports
        self.wait_for(lambda: self.link_reports > seen and self.link == LINK_UP, timeout,
                      "the bridge's link to the firmware to come up (link = "
                      f"{self.link or 'no /diagnostics yet'})", stop)

    # --- calling ------------------------------------------------------------------------------

    def _call_until(self, service: str, srv_type: Any, request: Any, timeout: float,
                    what: str, stop: threading.Event | None) -> Any:
        """Call until the answer is success (a gait in sim time refuses to start before its
        first /clock, a simulation to reset while a command is fresh); the last answer."""
        answers: list[Any] = []

        def succeeded() -> bool:
            answers.append(self.call(service, srv_type, request, timeout))
            return bool(answers[-1].success)

        try:
            self.wait_for(succeeded, timeout, what, stop)
        except TimeoutError:
            if not answers:
                raise
            raise TimeoutError(f"{what}: {service} refused within {timeout:g} s: "
                               f"{answers[-1].message}") from None
        return answers[-1]

    def _answer(self, latched: Latched, seen: int, topic: str, timeout: float,
                stop: threading.Event | None) -> float:
        self.wait_for(lambda: latched.count > seen, timeout, f"a message on {topic}", stop)
        return latched.value

    def start_gait(self, timeout: float, stop: threading.Event | None = None) -> float:
        """Start the gait; its anchor on the stack's clock (s), from gait/started_at."""
        from std_srvs.srv import SetBool

        seen = self.started_at.count
        self._call_until(SERVICE_GAIT_ENABLE, SetBool, SetBool.Request(data=True), timeout,
                         "the gait to start", stop)
        return self._answer(self.started_at, seen, TOPIC_GAIT_STARTED_AT, timeout, stop)

    def stop_gait(self, timeout: float, stop: threading.Event | None = None) -> None:
        """Stop the gait: it publishes the safe state (every valve vented, setpoints zero)."""
        from std_srvs.srv import SetBool

        self._call_until(SERVICE_GAIT_ENABLE, SetBool, SetBool.Request(data=False), timeout,
                         "the gait to stop", stop)

    def reset_sim(self, timeout: float, stop: threading.Event | None = None) -> float:
        """The simulation's start state (asked again while the gait's last command is fresh);
        the simulated time it was reset at, from sim/reset_at."""
        from std_srvs.srv import Trigger

        seen = self.reset_at.count
        self._call_until(SERVICE_SIM_RESET, Trigger, Trigger.Request(), timeout,
                         "the simulation to reset", stop)
        return self._answer(self.reset_at, seen, TOPIC_SIM_RESET_AT, timeout, stop)

    def set_gait(self, values: dict[str, Any], timeout: float) -> None:
        """Set gait parameters (a stopped gait runs them from its next start)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        req = SetParameters.Request()
        req.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        res = self.call(f"{GAIT_NODE}/set_parameters", SetParameters, req, timeout)
        for name, result in zip(values, res.results, strict=True):
            if not result.successful:
                raise RuntimeError(f"the gait refused {name} = {values[name]!r}: {result.reason}")

    def gait_parameters(self, names: Sequence[str], timeout: float) -> dict[str, float]:
        """Numeric gait parameters as the gait runs them."""
        from rcl_interfaces.srv import GetParameters

        res = self.call(f"{GAIT_NODE}/get_parameters", GetParameters,
                        GetParameters.Request(names=list(names)), timeout)
        return {n: float(v.double_value) for n, v in zip(names, res.values, strict=True)}
