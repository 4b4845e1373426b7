"""The simulation node: the drop-in for the hardware bridge, `ros2 run snake_control sim`.

Subscribes to exactly what the bridge subscribes to (`valve_states`, `pressure_setpoints`),
steps snake_sim's valve drive with the commands it receives, and publishes the robot's state
(`odom`, `link_poses`, `joint_states`, `markers`) plus, through snake_control.nodes.actuator_status,
the same `applied/*` topics and /diagnostics as the bridge.

Time: the simulation advances in whole steps of `step_s`, paced against the wall clock at
`real_time_factor`: one tick every step_s / real_time_factor wall seconds, but at most
`clock_rate_hz` ticks a second (a tick then takes several steps). Commands received between
ticks apply from the next tick. With `use_sim_time:=true` the node is the time source: it
publishes /clock (the simulation's time, from 0) after every tick and stamps everything with it,
and the gait (run with use_sim_time too) follows. Without it, it runs at real time, stamped
with the system clock, and `real_time_factor` must be 1. State is published at rates in wall
seconds, so a faster simulation costs no more per message.

Safety, as the firmware does it, by the stack's one freshness rule
(snake_msgs_py.command.LatestCommand, the bridge's too, on simulated time here): a command
is applied only while both the valve states and the setpoints are fresh; if either is older than
`command_timeout_s` (simulated time) every chamber vents and every regulator goes to zero until
both arrive again, with a WARN and `watchdog: tripped` in /diagnostics. Commands that end with
the safe state (a gait that stopped, or exited, sends it last) are a stop, not a fault: one
INFO line, and the watchdog stays `ok`. A malformed message (wrong length, NaN, out of range)
is refused, logged once per kind, counted in /diagnostics and never applied.

Service `~/reset` (std_srvs/Trigger): the model's start state again (straight along +x, tail
centroid at the origin, at rest, every chamber vented, every regulator at zero), without a
restart and with the clock running on (no jump back); the simulated time of the reset goes out
on the latched `sim/reset_at` before the answer. Refused (success false) while a command
that is not the safe state is fresh, that is while a gait drives the robot: stop it first.

Lockstep (`lockstep:=true`, sim time only, off by default): the clock stops at each edge the
gait announces on `gait/next_event` until the gait's command for that edge has arrived, so
every edge is applied at its own time whatever the factor or the machine's load. The rules are
snake_control.sim.lockstep.LockstepClock's (plain Python, tested without ROS); this node feeds it
what it receives and steps as far as it allows. If nothing comes within `lockstep_timeout_s`
wall seconds (the gait is gone), the clock runs on and the watchdog vents as usual. After a
reset the clock waits the same way for the gait to start.

The node does not follow /clock itself (it is the clock): with use_sim_time it drops rclpy's
/clock subscription and stamps everything, /diagnostics included, from the simulation's time.

Parameters: `PARAMETERS` below, the one declaration (docs/parameters.md is generated from it);
every one is read at start only.
"""

from __future__ import annotations

import math
import time
from importlib import metadata

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import Executor
from rclpy.parameter import Parameter
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, UInt8MultiArray
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from snake_control import resources
from snake_control.nodes.actuator_status import LINK_UP, ActuatorStatus
from snake_control.nodes.markers import MarkerBuilder
from snake_control.nodes.parameters import ParameterTable, ParamSpec, declare
from snake_control.nodes.runtime import StackNode, StartupError, logger, run_node
from snake_control.sim.lockstep import LockstepClock
from snake_msgs_py.command import COMMAND_TIMEOUT_S, LatestCommand
from snake_msgs_py.contract import (
    PA_PER_MPA,
    TOPIC_GAIT_NEXT_EVENT,
    TOPIC_JOINT_STATES,
    TOPIC_LINK_POSES,
    TOPIC_MARKERS,
    TOPIC_ODOM,
    TOPIC_PRESSURE_SETPOINTS,
    TOPIC_SIM_RESET_AT,
    TOPIC_VALVE_STATES,
    CommandError,
)
from snake_msgs_py.messages import (
    CLOCK_QOS,
    COMMAND_QOS,
    LATCHED_QOS,
    NEXT_EVENT_QOS,
    STATE_QOS,
    MalformedCommand,
    joint_state_msg,
    link_poses_msg,
    next_event_from_msg,
    odometry_msg,
    pressures_from_msg,
    valves_from_msg,
)
from snake_msgs_py.robot import N_SEGMENTS
from snake_sim.axial_snake import valve_snake
from snake_sim.params import ParameterError, load_params

NODE_NAME = "sim"
#: The robot parameter file used when `robot_params` is empty (the paper's Table 1).
ROBOT_PARAMS = "robot.yaml"
#: Behind the wall clock by more than this, the sim stops trying to catch up (it runs slower).
MAX_LAG_S = 0.1
#: While the clock is held, /clock (best effort) is published again this often (wall s).
HELD_CLOCK_S = 0.01

PARAMETERS = ParameterTable(
    node=NODE_NAME,
    title="Simulation node parameters (`sim`)",
    intro="""\
Every parameter of the simulation node is read at start only (read-only at run time, and a
run-time change of `use_sim_time` is refused); rclpy enforces the ranges, so a value outside
one stops the node at start with rclpy's reason. With `use_sim_time` the node is the clock: it
publishes `/clock` and does not subscribe to it.""",
    specs=(
        ParamSpec("use_sim_time", False,
                  "publish `/clock` and stamp everything in simulated time",
                  read_only=True, rclpy_declares=True),
        ParamSpec("real_time_factor", 1.0,
                  "simulated s per wall s, with `use_sim_time` (without it only 1.0)",
                  low=0.1, high=1000.0, read_only=True),
        ParamSpec("step_s", 0.005, "simulated time between command updates and /clock ticks",
                  unit="s", low=0.001, high=0.05, read_only=True),
        ParamSpec("clock_rate_hz", 1000.0,
                  "most ticks (and /clock messages) per wall second; a tick is one or more "
                  "whole steps", unit="Hz", low=10.0, high=5000.0, read_only=True),
        ParamSpec("state_rate_hz", 50,
                  "rate of odom, link_poses, joint_states and applied/*, in wall time",
                  unit="Hz", low=1, high=1000, read_only=True),
        ParamSpec("marker_rate_hz", 10, "rate of the RViz markers, in wall time", unit="Hz",
                  low=1, high=1000, read_only=True),
        ParamSpec("max_pressure", 0.65, "highest setpoint accepted; higher ones are refused",
                  unit="MPa", low=0.0, high=0.9, read_only=True),
        ParamSpec("command_timeout_s", COMMAND_TIMEOUT_S,
                  "commands older than this (simulated time) vent every chamber", unit="s",
                  low=0.01, high=10.0, read_only=True),
        ParamSpec("robot_params", "",
                  "robot YAML for snake_sim.params (empty: the installed config/robot.yaml, "
                  "the paper's Table 1)", read_only=True),
        ParamSpec("hardware_id", "snake_sim", "hardware_id in /diagnostics", read_only=True),
        ParamSpec("lockstep", False,
                  "hold the clock at each edge the gait announces on gait/next_event until its "
                  "command for that time has arrived (needs `use_sim_time`)", read_only=True),
        ParamSpec("lockstep_timeout_s", 5.0,
                  "in lockstep, wall seconds to wait for the gait at an edge before running on",
                  unit="s", low=0.01, high=600.0, read_only=True),
    ),
)


def _version() -> str:
    try:
        return metadata.version("snake_control")
    except metadata.PackageNotFoundError:
        return "source"


class SimNode(StackNode):
    """Steps the simulation with the received commands; publishes state, status, /clock."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        declared = declare(self, PARAMETERS)  # StartupError for a refused value
        gp = self.get_parameter
        self.sim_time = bool(declared["use_sim_time"])
        self.rtf = float(declared["real_time_factor"])
        if not self.sim_time and self.rtf != 1.0:
            raise StartupError(f"{self.get_name()}: real_time_factor = {self.rtf:g} refused: "
                               "without use_sim_time only 1.0 is allowed (the wall clock is "
                               "the time); set use_sim_time:=true to run faster")
        self.step_s = float(gp("step_s").value)
        self.lockstep = bool(gp("lockstep").value)
        self.lockstep_timeout_s = float(gp("lockstep_timeout_s").value)
        if self.lockstep and not self.sim_time:
            raise StartupError(f"{self.get_name()}: lockstep = true refused: it holds the "
                               "simulated clock, so it needs use_sim_time:=true")
        self.timeout_s = float(gp("command_timeout_s").value)
        self.max_pa = float(gp("max_pressure").value) * PA_PER_MPA
        hint = "-p robot_params:=FILE"
        try:
            path = str(gp("robot_params").value) or resources.config_file(ROBOT_PARAMS, hint)
            params = load_params(path)
        except resources.ResourceError as exc:
            raise StartupError(f"{self.get_name()}: robot_params: {exc}") from None
        except ParameterError as exc:
            raise StartupError(f"{self.get_name()}: robot_params: {exc}; pass another with "
                               f"{hint}") from None
        if params.segments != N_SEGMENTS:
            raise StartupError(f"{self.get_name()}: robot_params: segments = "
                               f"{params.segments}: the simulation node drives the robot's "
                               f"{N_SEGMENTS} segments; pass another with {hint}")
        self.sim = valve_snake(params, max_pressure_pa=self.max_pa)
        # Wall-clock pacing: at most clock_rate_hz ticks a second, each one or more whole steps;
        # state and markers at their rates in wall seconds, whatever the real-time factor.
        self._tick_period = 1.0 / float(gp("clock_rate_hz").value)
        self._max_steps = max(1, math.ceil(4 * self.rtf * self._tick_period / self.step_s))
        self._state_period = 1.0 / int(gp("state_rate_hz").value)
        self._marker_period = 1.0 / int(gp("marker_rate_hz").value)
        self._last_tick = -math.inf
        self._next_state_wall = -math.inf
        self._next_marker_wall = -math.inf

        if self.sim_time:
            # The sim is the clock: rclpy's own /clock subscription (made for use_sim_time)
            # would only feed its messages back to it at clock_rate_hz. Everything is stamped
            # from the simulation's time instead (_stamp).
            self._time_source.ros_time_is_active = False
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.status = ActuatorStatus(self, hardware_id=str(gp("hardware_id").value),
                                     firmware_version=f"snake_sim {_version()} (simulated)",
                                     stamp=self._stamp)
        self.status.set_link(LINK_UP)
        self._odom_pub = self.create_publisher(Odometry, TOPIC_ODOM, STATE_QOS)
        self._poses_pub = self.create_publisher(PoseArray, TOPIC_LINK_POSES, STATE_QOS)
        self._joints_pub = self.create_publisher(JointState, TOPIC_JOINT_STATES, STATE_QOS)
        self._markers_pub = self.create_publisher(MarkerArray, TOPIC_MARKERS, STATE_QOS)
        self._clock_pub = (self.create_publisher(Clock, "/clock", CLOCK_QOS)
                           if self.sim_time else None)
        self._markers = MarkerBuilder(params.link_length, params.c)
        self.create_subscription(UInt8MultiArray, TOPIC_VALVE_STATES, self._on_valves,
                                 COMMAND_QOS)
        self.create_subscription(Float64MultiArray, TOPIC_PRESSURE_SETPOINTS,
                                 self._on_pressures, COMMAND_QOS)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self._reset_at_pub = self.create_publisher(TimeMsg, TOPIC_SIM_RESET_AT, LATCHED_QOS)
        # the newest accepted valve states and setpoints, received on the simulated clock
        self._command = LatestCommand(lambda: self.sim.time, self.timeout_s)
        # lockstep: the clock may not pass the gait's announced next edge until the edge's
        # command has arrived (after a reset: until the gait starts)
        self._lockstep: LockstepClock | None = None
        if self.lockstep:
            self._lockstep = LockstepClock(self.lockstep_timeout_s, self._command,
                                           warn=logger(self).warn)
            self.create_subscription(Float64MultiArray, TOPIC_GAIT_NEXT_EVENT,
                                     self._on_next_event, NEXT_EVENT_QOS)
        self._ever_commanded = False
        # the newest command applied was the safe state: its expiry is a stop, not a fault
        self._applied_safe = False
        self._stop_noted = False
        self._prev_heading = self.sim.heading()
        self._prev_pub_t = self.sim.time
        self._wall0 = time.monotonic()
        self._sim0 = self.sim.time
        logger(self).info(
            f"simulation {'in sim time, /clock at ' + format(self.rtf, 'g') + 'x real time' if self.sim_time else 'in real time'}, "  # noqa: E501
            f"step {self.step_s * 1e3:g} ms, setpoints up to {self.max_pa / PA_PER_MPA:g} MPa, "
            f"watchdog {self.timeout_s:g} s")
        if self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=self._stamp()))

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name == "use_sim_time":
                reason = ("use_sim_time is read-only: it is read at start only (restart the "
                          "node to change it)")
                logger(self).warn(f"{reason}; keeping use_sim_time = {self.sim_time}")
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    # --- commands -----------------------------------------------------------------------------

    def _on_valves(self, msg: UInt8MultiArray) -> None:
        try:
            self._command.receive_valves(valves_from_msg(msg))
        except MalformedCommand as exc:
            self.status.command_refused(exc.kind, str(exc))
            return
        if self._lockstep is not None:
            self._lockstep.valves_received()
        self.status.command_accepted()
        self._apply()

    def _on_pressures(self, msg: Float64MultiArray) -> None:
        try:
            self._command.receive_pressures(pressures_from_msg(msg, self.max_pa))
        except MalformedCommand as exc:
            self.status.command_refused(exc.kind, str(exc))
            return
        self.status.command_accepted()
        self._apply()

    def _apply(self) -> None:
        """Apply the newest command once both halves are fresh; _watchdog vents otherwise."""
        if not self._command.fresh():
            return
        cmd = self._command.newest()
        self.sim.command(cmd.valves, cmd.pressures_pa)
        self._ever_commanded = True
        self._applied_safe = cmd.is_safe
        self._stop_noted = False
        if self.status.watchdog_tripped:
            self.status.set_watchdog(False)
            logger(self).info("commands are back: watchdog released")

    def _watchdog(self) -> None:
        if self._ever_commanded and not self.status.watchdog_tripped \
                and not self._command.fresh():
            if self._applied_safe:  # the gait stopped (its safe state came last): no fault
                if not self._stop_noted:
                    self._stop_noted = True
                    logger(self).info(f"commands ended with the safe state (every chamber "
                                      f"vented, every setpoint zero) at t = "
                                      f"{self._command.older_received_at():.4f} s "
                                      "(simulated): the gait has stopped")
                return
            self.sim.vent()
            self.status.set_watchdog(True)
            older = self._command.older_received_at()
            logger(self).warn(f"no command for {self.timeout_s:g} s: watchdog vented every "
                              f"chamber and zeroed every setpoint at t = {self.sim.time:.4f} s "
                              f"(simulated; the older half of the last command came at "
                              f"t = {older:.4f} s)")

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        """The start state again, unless a gait is driving (a fresh command that is not safe)."""
        if self._command.fresh() and not self._command.newest().is_safe:
            response.success = False
            response.message = ("reset refused: a command that is not the safe state is fresh "
                                f"(received within {self.timeout_s:g} s); stop the gait first")
            return response
        old = self.sim
        self.sim = valve_snake(old.params, old.dt, max_pressure_pa=self.max_pa)
        self.sim.time = old.time  # the clock runs on: no jump back for the nodes following it
        self._prev_heading, self._prev_pub_t = self.sim.heading(), self.sim.time
        self._markers.path.clear()
        self.status.publish_diagnostics()  # a recording of the next run starts with one
        self._publish_state()
        if self._lockstep is not None:  # the clock waits here for the gait to start
            self._lockstep.reset(self.sim.time, time.monotonic())
        self._reset_at_pub.publish(self._stamp())  # the answer as data
        response.success = True
        response.message = (f"reset at t = {self.sim.time:.9f} s: straight at the origin, at "
                            "rest, chambers vented")
        logger(self).info(response.message)
        return response

    # --- lockstep --------------------------------------------------------------------------

    def _on_next_event(self, msg: Float64MultiArray) -> None:
        try:
            event = next_event_from_msg(msg)
        except CommandError as exc:
            logger(self).warn(f"gait/next_event refused: {exc}", once=True)
            return
        if self._lockstep is not None:
            self._lockstep.announced_edge(event.next_edge_s, event.sent)

    def _held(self, wall: float) -> bool:
        """Whether the clock must wait for the gait (lockstep)."""
        return self._lockstep is not None and self._lockstep.held(self.sim.time, self.step_s,
                                                                  wall)

    # --- stepping -----------------------------------------------------------------------------

    def _stamp(self) -> TimeMsg:
        if self.sim_time:
            stamp: TimeMsg = Time(nanoseconds=round(self.sim.time * 1e9)).to_msg()
        else:
            stamp = self.get_clock().now().to_msg()
        return stamp

    def tick(self, wall: float) -> None:
        """Advance to where the wall clock says (whole steps), then publish what is due."""
        self._watchdog()
        if self._held(wall):
            return
        target = self._sim0 + (wall - self._wall0) * self.rtf
        steps = max(1, math.floor((target - self.sim.time) / self.step_s + 1e-9))
        steps = min(steps, self._max_steps)
        lockstep = self._lockstep
        span = (steps * self.step_s if lockstep is None
                else lockstep.span(self.sim.time, steps, self.step_s))
        if span > 0.0:
            self.sim.advance(span)
        if lockstep is not None and lockstep.reached_hold(self.sim.time):
            # at the hold: the state of this exact time, then wait for the gait's answer
            lockstep.arrive(self.sim.time, wall)
            self._publish_state()
        if self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=self._stamp()))
        if wall >= self._next_state_wall:
            self._next_state_wall = max(self._next_state_wall + self._state_period, wall)
            self._publish_state()
        if wall >= self._next_marker_wall:
            self._next_marker_wall = max(self._next_marker_wall + self._marker_period, wall)
            self._markers_pub.publish(self._markers.build(
                self._stamp(), self.sim.link_poses(), self.sim.com(), self.sim.chamber_drive()))

    def _publish_state(self) -> None:
        stamp = self._stamp()
        sim = self.sim
        heading = sim.heading()
        dt = sim.time - self._prev_pub_t
        yaw_rate = math.remainder(heading - self._prev_heading, math.tau) / dt if dt > 0 else 0.0
        self._prev_heading, self._prev_pub_t = heading, sim.time
        self._odom_pub.publish(odometry_msg(stamp, sim.com(), heading, sim.com_velocity(),
                                            yaw_rate))
        self._poses_pub.publish(link_poses_msg(stamp, sim.link_poses()))
        self._joints_pub.publish(joint_state_msg(stamp, sim.joint_angles(),
                                                 sim.joint_velocities()))
        self.status.applied(sim.valves, sim.applied_pressures_pa())

    def spin(self, executor: Executor) -> None:
        """Tick against the wall clock at the tick period; serve callbacks in between."""
        while executor.context.ok():
            now = time.monotonic()
            due = self._wall0 + (self.sim.time + self.step_s - self._sim0) / self.rtf
            due = max(due, self._last_tick + self._tick_period)
            if now - due > MAX_LAG_S:  # cannot keep up: run slower rather than in bursts
                self._wall0 += now - due
                due = now
            if self._held(now):  # lockstep: wait for the gait, woken by its messages
                if self._clock_pub is not None and now - self._last_tick >= HELD_CLOCK_S:
                    # /clock is best effort: say again where the clock stands
                    self._clock_pub.publish(Clock(clock=self._stamp()))
                    self._last_tick = now
                executor.spin_once(timeout_sec=self._tick_period)
                continue
            executor.spin_once(timeout_sec=max(0.0, due - time.monotonic()))
            while (now := time.monotonic()) < due:
                executor.spin_once(timeout_sec=due - now)
            self._last_tick = now
            self.tick(now)

    def on_exit(self) -> None:
        """Nothing to vent in a simulation; the last diagnostics say where it stopped."""
        self.status.publish_diagnostics()


def main(argv: list[str] | None = None) -> int:
    return run_node(argv, SimNode)
