"""The gait scheduler node: `ros2 run snake_control gait --ros-args -p pressure:=0.55`.

Publishes `valve_states` and `pressure_setpoints` (snake_msgs_py.messages.TOPICS): at every
valve edge, on a timer of its own for that edge (the time comes from snake_control.gait.scheduler,
computed from the node's clock, so edges do not drift and `use_sim_time` works), and at
`publish_rate_hz` in between, which is what keeps the actuators' 0.5 s watchdog fed.

Parameters: `PARAMETERS` below, the one declaration (docs/parameters.md is generated from it).
A run-time change is checked in the on-set callback (check_gait_values: a refusal names the
value, its unit and the range, is logged, and leaves the old values running) and applied in the
post-set callback, once rclpy has stored it; the scheduler then runs it from the next period
boundary (snake_control.gait.scheduler says exactly how each segment switches over).

Service `~/enable` (std_srvs/SetBool): true starts (the start time on the node clock, the
pattern's anchor, goes out on the latched `gait/started_at` before the answer, again to a start
while running; in sim time before the first /clock it answers success = false, so the caller
asks again), false stops: every valve vented and every setpoint zero, published at once and
repeated at publish_rate_hz. Ctrl-C/SIGTERM sends the same safe state last, before exiting.

In sim time it also publishes `gait/next_event` (snake_msgs_py.messages.NextEvent: the time of
its next edge, 0 when stopped, and the command it has just sent) right after each command that
starts, stops or switches the pattern, for the simulation's `lockstep`.
"""

from __future__ import annotations

import math
import time

from builtin_interfaces.msg import Time as TimeMsg
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray, UInt8MultiArray
from std_srvs.srv import SetBool

from snake_control.gait.scheduler import (
    PERIOD_RANGE_S,
    SHIFT_RANGE_PERCENT,
    GaitScheduler,
    GaitSettings,
)
from snake_control.nodes.parameters import ParameterTable, ParamSpec, declare, described
from snake_control.nodes.runtime import StackNode, StartupError, logger, run_node
from snake_msgs_py.command import Command
from snake_msgs_py.contract import (
    PA_PER_MPA,
    TOPIC_GAIT_NEXT_EVENT,
    TOPIC_GAIT_STARTED_AT,
    TOPIC_PRESSURE_SETPOINTS,
    TOPIC_VALVE_STATES,
)
from snake_msgs_py.directions import GAIT_DIRECTIONS
from snake_msgs_py.messages import (
    COMMAND_QOS,
    LATCHED_QOS,
    NEXT_EVENT_QOS,
    NextEvent,
    next_event_to_msg,
    pressures_to_msg,
    valves_to_msg,
)
from snake_msgs_py.waveform import MODES

NODE_NAME = "gait"
PUBLISH_RATE_RANGE_HZ = (1, 1000)
#: The ITV regulators' limit; max_pressure itself may not be set above it.
REGULATOR_LIMIT_MPA = 0.9
#: A clock that goes back by more than this restarts the pattern (a restarted simulation).
CLOCK_JUMP_BACK_S = 0.5
#: On the system clock the edge timer is set this much early and the callback sleeps the rest:
#: an executor wakes up about a millisecond late, a sleep overshoots by tens of microseconds.
EDGE_LEAD_S = 0.002
#: On the way out, how long the safe state may take to be acknowledged by every subscriber
#: (a loaded machine's took over 1 s); the bridge's and simulation's watchdogs stand behind it.
EXIT_ACK_TIMEOUT_S = 3.0


#: The parameters the gait checks itself (check_gait_values) and can change at run time.
GAIT_KEYS = ("pressure", "period", "shift_percent", "direction", "mode", "publish_rate_hz")
#: Those of them that change the pattern (the rest change only the repeat rate).
PATTERN_KEYS = frozenset(GAIT_KEYS) - {"publish_rate_hz"}

PARAMETERS = ParameterTable(
    node=NODE_NAME,
    title="Gait parameters (`gait`)",
    intro="""\
A run-time change is checked first (a refused value is logged as a warning, gets a reason naming
the value, its unit and the allowed range, and the old values keep running: the gait's own
check, not rclpy's, so `describe_parameters` reports the ranges without rclpy enforcing them)
and then applied. A change of `pressure`, `period`, `shift_percent`, `direction` or `mode`
takes effect at the next period boundary (a start of the leading segment's cycle: the head's in
forward, the tail's in reverse): there all three setpoints change together and the leading
segment switches to the new pattern. Each other segment finishes the cycle it is in, waits with
both chambers vented until its own first cycle start under the new settings (a pause shorter than
half the shorter period waits one new cycle more), then follows the new pattern. So no valve
pulse is cut short (none lasts less than half the shorter period), no valve stays open longer
than the old cycle's last half and the new cycle's first half together, and every segment runs
the new pattern at most one old and two new periods after the boundary. The node logs the
boundary (`new gait ... from t = ... s`). `publish_rate_hz` takes effect at once.""",
    specs=(
        ParamSpec("pressure", 0.55, "every regulator's setpoint, gauge (topics carry Pa)",
                  unit="MPa", low=0.0, high=REGULATOR_LIMIT_MPA,
                  allowed="above 0, at most `max_pressure`", node_checks=True),
        ParamSpec("max_pressure", 0.65, "the highest `pressure` allowed (set at start only)",
                  unit="MPa", low=0.0, high=REGULATOR_LIMIT_MPA,
                  allowed=f"above 0, at most {REGULATOR_LIMIT_MPA:g} MPa (the regulators')",
                  read_only=True, node_checks=True),
        ParamSpec("period", 2.0, "gait period T", unit="s", low=PERIOD_RANGE_S[0],
                  high=PERIOD_RANGE_S[1], node_checks=True),
        ParamSpec("shift_percent", 33, "lag of each segment behind the one ahead, in % of T",
                  unit="%", low=SHIFT_RANGE_PERCENT[0], high=SHIFT_RANGE_PERCENT[1],
                  node_checks=True),
        ParamSpec("direction", "forward",
                  "`forward`: the head leads; `reverse`: the head's and the tail's signals "
                  "swapped (the paper's experiment)", choices=GAIT_DIRECTIONS, node_checks=True),
        ParamSpec("mode", "undulation",
                  "`undulation`: left and right in antiphase; `peristaltic`: both chambers of "
                  "a segment together (the paper's section 3.2)", choices=MODES,
                  node_checks=True),
        ParamSpec("publish_rate_hz", 20,
                  "commands are repeated at this rate between edges (feeds the 0.5 s watchdog)",
                  unit="Hz", low=PUBLISH_RATE_RANGE_HZ[0], high=PUBLISH_RATE_RANGE_HZ[1],
                  node_checks=True),
        ParamSpec("autostart", True,
                  "run at once (in sim time: at the first non-zero `/clock`, so the pattern is "
                  "not anchored at t = 0), or wait for `~/enable`"),
        ParamSpec("use_sim_time", False,
                  "follow `/clock`; read at start only (the pattern's times are on that "
                  "clock): a run-time change is refused", read_only=True, rclpy_declares=True),
    ),
    notes="""\
`-p pressure:=1` is an integer and is refused: write `1.0`. Service `~/enable`
(std_srvs/SetBool, relative to the namespace: `snake_msgs_py.messages.SERVICE_GAIT_ENABLE`):
true starts (in sim time it answers success = false until the first `/clock` arrives: ask
again), false stops (every valve vented, every setpoint zero, published at once and repeated).
Ctrl-C and SIGTERM send the same safe state as the last messages.""",
)


def check_gait_values(values: dict[str, object], max_pressure_mpa: float) -> str | None:
    """None if this full set of gait parameter values is allowed, else the reason.

    The one check of the gait's values: the pressure in MPa against max_pressure and the repeat
    rate here, the rest by the scheduler's GaitSettings. Every reason names the value, its unit
    and the allowed range.
    """
    pressure = values["pressure"]
    if not (isinstance(pressure, float) and math.isfinite(pressure)
            and 0.0 < pressure <= max_pressure_mpa):
        return (f"pressure = {pressure!r} MPa refused: allowed is above 0 MPa and at most "
                f"max_pressure = {max_pressure_mpa:g} MPa")
    rate = values["publish_rate_hz"]
    low, high = PUBLISH_RATE_RANGE_HZ
    if not (isinstance(rate, int) and low <= rate <= high):
        return f"publish_rate_hz = {rate!r} Hz refused: allowed is an integer {low} to {high} Hz"
    shift = values["shift_percent"]
    if not isinstance(shift, int):
        return f"shift_percent = {shift!r} % refused: allowed is an integer 0 to 100 %"
    try:
        settings_from(values)
    except (TypeError, ValueError) as exc:
        return str(exc)
    return None


def settings_from(values: dict[str, object]) -> GaitSettings:
    """GaitSettings from parameter values (pressure in MPa); ValueError names a bad one."""
    return GaitSettings(period_s=float(values["period"]),  # type: ignore[arg-type]
                        shift_percent=float(values["shift_percent"]),  # type: ignore[arg-type]
                        direction=str(values["direction"]), mode=str(values["mode"]),
                        pressure_pa=float(values["pressure"]) * PA_PER_MPA)  # type: ignore[arg-type]


class GaitNode(StackNode):
    """Wires the scheduler to the command topics, the parameters and the enable service."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        declared = declare(self, PARAMETERS)  # StartupError for a refused value
        self._max_pressure_mpa = float(declared["max_pressure"])
        if not 0.0 < self._max_pressure_mpa <= REGULATOR_LIMIT_MPA:
            raise StartupError(f"{self.get_name()}: max_pressure = {self._max_pressure_mpa!r} "
                               f"MPa refused: allowed is above 0 MPa and at most "
                               f"{REGULATOR_LIMIT_MPA:g} MPa (the regulators' limit)")
        values = {n: declared[n] for n in GAIT_KEYS}
        reason = check_gait_values(values, self._max_pressure_mpa)
        if reason is not None:
            raise StartupError(f"{self.get_name()}: {reason}")
        self._settings = settings_from(values)
        self._valves_pub = self.create_publisher(UInt8MultiArray, TOPIC_VALVE_STATES,
                                                 COMMAND_QOS)
        self._pressures_pub = self.create_publisher(Float64MultiArray, TOPIC_PRESSURE_SETPOINTS,
                                                    COMMAND_QOS)
        # In sim time: when the command changes next and what was just sent, for the
        # simulation's lockstep (it holds its clock there until it has received that command;
        # the three topics' messages may arrive in any order)
        self._next_event_pub = (
            self.create_publisher(Float64MultiArray, TOPIC_GAIT_NEXT_EVENT, NEXT_EVENT_QOS)
            if self.get_parameter("use_sim_time").value else None)
        self._started_pub = self.create_publisher(TimeMsg, TOPIC_GAIT_STARTED_AT, LATCHED_QOS)
        self._anchor_ns = 0  # the running pattern's anchor on the node clock
        self._sent = Command.safe()
        self._sched: GaitScheduler | None = None
        self._epoch_ns = int(self.get_clock().now().nanoseconds)
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        self._start_pending = False  # start at the first non-zero clock (sim time)
        self._last_t = -math.inf
        self._next_event = math.inf
        # One timer re-armed for each edge, one for the steady repeat.
        self._edge_timer = self.create_timer(1.0, self._on_edge, autostart=False)
        self._repeat_timer = self.create_timer(1.0 / int(values["publish_rate_hz"]),  # type: ignore[call-overload]
                                               self._on_repeat)
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.create_service(SetBool, "~/enable", self._on_enable)
        if declared["autostart"]:
            self.start_when_clock_runs()
        else:
            self._publish(Command.safe())

    # --- parameters ---------------------------------------------------------------------------

    def describe_parameter(self, name: str) -> ParameterDescriptor:
        """The declared descriptor, with the range the gait checks itself (for tools)."""
        return self.describe_parameters([name])[0]

    def describe_parameters(self, names: list[str]) -> list[ParameterDescriptor]:
        return described(self, PARAMETERS, names,
                         bounds={"pressure": (0.0, self._max_pressure_mpa)})

    def _check_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validation only (rclpy's on-set callback): the values are applied after rclpy has
        stored them, in _apply_parameters."""
        changed = {p.name: p.value for p in params}
        if "use_sim_time" in changed:
            why = (f"use_sim_time = {changed['use_sim_time']!r} refused: it is read at start "
                   "only (the pattern's times are on that clock); restart the node")
            logger(self).warn(f"{why}; keeping use_sim_time = {self._sim_time}")
            return SetParametersResult(successful=False, reason=why)
        merged = {**{n: self.get_parameter(n).value for n in GAIT_KEYS}, **changed}
        reason = check_gait_values(merged, self._max_pressure_mpa)
        if reason is not None:
            logger(self).warn(f"{reason}; keeping the running values")
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        """Run what was just stored (rclpy's post-set callback, after _check_parameters)."""
        changed = {p.name for p in params}
        if PATTERN_KEYS & changed:
            self._settings = settings_from({n: self.get_parameter(n).value for n in GAIT_KEYS})
            if self._sched is not None:
                now = self._now()
                boundary = self._sched.request(self._settings, now)
                logger(self).info(
                    f"new gait {self._describe(self._settings)} from t = "
                    f"{self._clock_text(boundary)} s (the next period boundary)")
                self._arm(now)
        if "publish_rate_hz" in changed:
            rate = int(self.get_parameter("publish_rate_hz").value)  # type: ignore[call-overload]
            self._repeat_timer.timer_period_ns = int(1e9 / rate)
            self._repeat_timer.reset()

    @staticmethod
    def _describe(s: GaitSettings) -> str:
        return (f"{s.mode} {s.direction}, {s.pressure_pa / PA_PER_MPA:g} MPa, "
                f"period {s.period_s:g} s, shift {s.shift_percent:g} %")

    # --- running ------------------------------------------------------------------------------

    def _now(self) -> float:
        """Node-clock seconds since the node's epoch (keeps the scheduler's times small)."""
        return float(self.get_clock().now().nanoseconds - self._epoch_ns) * 1e-9

    def _clock_text(self, t: float) -> str:
        """Relative time t as seconds on the node clock, to the nanosecond."""
        ns = self._epoch_ns + round(t * 1e9)
        return f"{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"

    @property
    def running(self) -> bool:
        return self._sched is not None

    def start_when_clock_runs(self) -> None:
        """Start now, or in sim time at the first non-zero /clock (not anchored at t = 0)."""
        if self._sim_time and self.get_clock().now().nanoseconds == 0:
            self._start_pending = True
            self._publish(Command.safe())
            logger(self).info("waiting for /clock to start the gait")
        else:
            self.start()

    def start(self) -> str:
        """Start the pattern now (its anchor); returns the anchor on the node clock, in s."""
        self._start_pending = False
        now = self._now()
        self._sched = GaitScheduler(self._settings, now)
        self._last_t = now
        self._publish(self._sched.command_at(now))
        self._arm(now)
        self._anchor_ns = self._epoch_ns + round(now * 1e9)
        self._publish_started_at()
        anchor = self._clock_text(now)
        logger(self).info(f"gait running: {self._describe(self._settings)}, "
                          f"anchored at t = {anchor} s")
        return anchor

    def _publish_started_at(self) -> None:
        """gait/started_at: the running pattern's anchor, the answer to a start as data."""
        ns = self._anchor_ns
        self._started_pub.publish(TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000))

    def stop(self) -> None:
        """Safe state at once: every valve vented, every setpoint zero."""
        self._send_safe_state()
        logger(self).info("gait stopped: all valves vented, setpoints zero")

    def _send_safe_state(self) -> None:
        """Forget the schedule, cancel the next edge, publish the safe state and `no edge`."""
        self._sched = None
        self._start_pending = False
        self._edge_timer.cancel()
        self._next_event = math.inf
        self._publish(Command.safe())
        self._publish_next_event()

    def _arm(self, after: float) -> None:
        """Wake up exactly at the first edge after node-clock time `after`."""
        assert self._sched is not None
        self._next_event = self._sched.next_event_after(after)
        self._edge_timer.cancel()
        delay = self._next_event - self._now() - self._lead_s()
        self._edge_timer.timer_period_ns = max(1000, round(delay * 1e9))
        self._edge_timer.reset()
        self._publish_next_event()

    def _publish_next_event(self) -> None:
        """gait/next_event (sim time only): the next edge on the node clock (0 when stopped)
        and the command just sent."""
        if self._next_event_pub is None:
            return
        t = (math.inf if not math.isfinite(self._next_event)
             else (self._epoch_ns + round(self._next_event * 1e9)) * 1e-9)
        self._next_event_pub.publish(next_event_to_msg(NextEvent(t, self._sent)))

    def _command_for(self, t: float) -> Command:
        """The command at node-clock time t; restarts the pattern if the clock went back."""
        if self._sched is None:
            return Command.safe()
        if t < self._last_t - CLOCK_JUMP_BACK_S:
            logger(self).warn(f"clock jumped back from {self._last_t:.3f} s to {t:.3f} s;"
                              " restarting the pattern")
            self._sched = GaitScheduler(self._settings, t)  # the caller re-arms the edge timer
            self._last_t = t
        self._last_t = max(self._last_t, t)
        return self._sched.command_at(self._last_t)

    def _lead_s(self) -> float:
        """How early the edge timer fires: only on the system clock, never in sim time."""
        return 0.0 if self._sim_time else EDGE_LEAD_S

    def _on_edge(self) -> None:
        self._edge_timer.cancel()
        if self._sched is None:
            return
        now = self._now()
        early = self._next_event - now
        if 0.0 < early <= self._lead_s() + 0.001:
            time.sleep(early)  # the last stretch, more precisely than the executor wakes up
            now = self._now()
        # Woken for the edge at _next_event; within the clock's resolution counts as on time.
        t = max(now, self._next_event) if now >= self._next_event - 1e-6 else now
        self._publish(self._command_for(t))
        self._arm(self._last_t)

    def _on_repeat(self) -> None:
        if self._start_pending and self.get_clock().now().nanoseconds > 0:
            self.start()
            return
        sched = self._sched
        self._publish(self._command_for(self._now()))
        if self._sched is not sched:  # the pattern restarted: its edge timer is set anew
            self._arm(self._last_t)

    def _publish(self, cmd: Command) -> None:
        # valves first: on a stop, venting must not wait for the pressure message
        self._valves_pub.publish(valves_to_msg(cmd.valves))
        self._pressures_pub.publish(pressures_to_msg(cmd.pressures_pa))
        self._sent = cmd

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response
                   ) -> SetBool.Response:
        if request.data:
            if self.running:
                self._publish_started_at()  # the caller's answer: the anchor it runs from
                response.message = "already running"
            elif self._sim_time and self.get_clock().now().nanoseconds == 0:
                # no anchor to give before the clock runs: refused, the caller asks again
                response.success = False
                response.message = "no /clock received yet (use_sim_time); not started, retry"
                return response
            else:
                response.message = f"running, anchored at t = {self.start()} s"
        else:
            self.stop()
            response.message = "stopped: all valves vented, setpoints zero"
        response.success = True
        return response

    def on_exit(self) -> None:
        """The last messages out are the safe state, delivered before the process ends."""
        self._send_safe_state()
        for pub in (self._valves_pub, self._pressures_pub):
            if not pub.wait_for_all_acked(Duration(seconds=EXIT_ACK_TIMEOUT_S)):
                logger(self).warn(f"{pub.topic_name}: the safe state was not acknowledged by "
                                  f"every subscriber within {EXIT_ACK_TIMEOUT_S:g} s")


def main(argv: list[str] | None = None) -> int:
    return run_node(argv, GaitNode)
