"""`snake-campaign`: the paper's section 3.3 protocol on the simulation or the robot, recorded.

    snake-campaign --config config/campaign_paper.yaml --out DIR [--hardware] [--resume]
                   [--parallel N] [--ros-args ...]

For every direction, pressure and trial of the protocol (snake_control.campaign.config) it sets
the gait's `direction` and `pressure`, brings the robot to its start (the simulation node's
`sim/reset`; on the robot the operator levels the sand, places it and presses Enter), starts the
gait through `gait/enable`, stops it after `duration_s`, and measures the speed: from `odom` on
the simulation, from `tracker_topic` or the operator's distance on the robot. Each trial is
recorded as a rosbag2 MCAP bag (snake_control.campaign.bag) and written to trials.csv the moment
it ends; at the end come summary.csv (with the offline model's speed for each condition) and
campaign.png.

The processes are bringup's (snake_control.bringup): `sim` (or `bridge`) and `gait` as children
in their own sessions, stopped by pid, the gait first. With `--parallel N` (simulation only) N
such stacks run side by side, each in its own ROS domain (ROS_DOMAIN_ID, +1, ...), and share the
trials. Ctrl-C (or SIGTERM) stops the running trials (the gait's safe state first), marks them
incomplete in trials.csv and stops; `--resume` skips the complete trials and runs the rest.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import queue
import re
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import yaml

from snake_control.bringup.main import default_params_file, split_ros_args
from snake_control.bringup.processes import Child, say
from snake_control.campaign.bag import TrialBag
from snake_control.campaign.config import CampaignConfig, ConfigError, load_config, sim_step_s
from snake_control.campaign.results import (
    COMPLETE,
    INCOMPLETE,
    ResultsError,
    TrialKey,
    TrialRow,
    model_speeds,
    protocol,
    read_trials,
    summarize,
    write_summary,
    write_trials,
)
from snake_control.campaign.speed import Pose2D, trial_speed, yaw_from_quaternion
from snake_control.nodes.threaded_node import POLL_S, ThreadedNode
from snake_msgs_py.contract import (
    TOPIC_GAIT_NEXT_EVENT,
    TOPIC_PRESSURE_SETPOINTS,
    TOPIC_VALVE_STATES,
)

PACKAGE = "snake_control"
DEFAULT_CONFIG = "campaign_paper.yaml"
GAIT_NODE = "gait"
SERVICE_SIM_RESET = "sim/reset"
#: Exit code after Ctrl-C/SIGTERM (the shell's 128 + SIGINT).
EXIT_INTERRUPTED = 130
#: Wall seconds to wait for a service answer or a condition during a trial.
CALL_TIMEOUT_S = 20.0
#: How often a trial on the simulation tries to start the gait exactly at the reset.
START_ATTEMPTS = 10
#: Reader queue of each of the campaign's subscriptions (messages).
RECORDER_DEPTH = 2000
#: Wall seconds to wait, after a trial on the robot, for the tracker's pose of its end.
TRACKER_WAIT_S = 2.0
#: Most simulation ticks (and /clock messages, which the gait follows) per wall second.
CLOCK_RATE_HZ = 500.0
#: The simulation's odom, link_poses, joint_states and applied/* rate (wall Hz).
STATE_RATE_HZ = 20

#: Bagged topics: name -> (message type, as rosbag2 names it). The stack's whole contract but
#: `markers` (RViz drawing, rebuilt from link_poses) and /clock (every stamp carries it).
SIM_TOPICS = {
    "valve_states": "std_msgs/msg/UInt8MultiArray",
    "pressure_setpoints": "std_msgs/msg/Float64MultiArray",
    "applied/valve_states": "std_msgs/msg/UInt8MultiArray",
    "applied/pressures": "std_msgs/msg/Float64MultiArray",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "odom": "nav_msgs/msg/Odometry",
    "link_poses": "geometry_msgs/msg/PoseArray",
    "joint_states": "sensor_msgs/msg/JointState",
}
#: On the robot: what the bridge and the gait publish (no odometry; a tracker's poses if any).
HARDWARE_TOPICS = {k: v for k, v in SIM_TOPICS.items()
                   if k not in ("odom", "link_poses", "joint_states")}
TRACKER_TYPES = ("geometry_msgs/msg/PoseStamped", "nav_msgs/msg/Odometry")


class TrialInterruptedError(Exception):
    """The campaign is stopping (Ctrl-C): the running trial ends now, incomplete."""


def default_config_file() -> Path:
    """config/campaign_paper.yaml: the installed copy (share/snake_control), else the source's."""
    for candidate in (default_params_file().with_name(DEFAULT_CONFIG),
                      Path(sys.prefix) / "share" / PACKAGE / "config" / DEFAULT_CONFIG,
                      Path(__file__).resolve().parents[2] / "config" / DEFAULT_CONFIG):
        if candidate.exists():
            return candidate
    return Path(__file__).resolve().parents[2] / "config" / DEFAULT_CONFIG


def _msg_class(msgtype: str) -> Any:
    """The rclpy message class of `pkg/msg/Name`."""
    import importlib

    pkg, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _stamp_s(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


# --- the campaign's node in one stack's domain -----------------------------------------------


class StackRecorder(ThreadedNode):
    """The campaign's node in one domain: raw subscriptions into the trial's bag, the poses for
    the speed, and the calls to the gait and the simulation."""

    def __init__(self, domain_id: int, ros_args: Sequence[str], sim: bool,
                 topics: dict[str, str], tracker_topic: str,
                 children: Sequence[Child]) -> None:
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        from snake_msgs_py.messages import COMMAND_QOS

        super().__init__("snake-campaign", "campaign", ros_args, domain_id=domain_id,
                         use_sim_time=sim, parameter_services=False)
        self.sim = sim
        self.children = list(children)
        self.lock = threading.Lock()
        self.topics = dict(topics)
        self.pose_topic = "odom" if sim else tracker_topic
        self.pose_type = ""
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

        self.node.create_subscription(_msg_class(msgtype), topic, on_raw, qos, raw=True)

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

    def _is_safe(self, topic: str, data: bytes) -> bool:
        """Whether a command message is the safe state (every valve vented, setpoints zero)."""
        from rclpy.serialization import deserialize_message

        msg = deserialize_message(data, _msg_class(self.topics[topic]))
        return not any(msg.data)

    def _pose(self, data: bytes) -> Pose2D:
        from rclpy.serialization import deserialize_message

        msg = deserialize_message(data, _msg_class(self.topics[self.pose_topic]))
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

    # --- waiting and calling ------------------------------------------------------------------

    def check(self) -> None:
        for child in self.children:
            child.check_alive()  # RuntimeError naming the child that exited

    def wait_for(self, pred: Callable[[], bool], timeout: float, what: str,
                 stop: threading.Event | None = None) -> None:
        """Poll `pred`: RuntimeError if a child exits, TimeoutError after `timeout` wall s,
        TrialInterruptedError once `stop` is set."""
        def done_or_stopped() -> bool:
            if pred():
                return True
            self.check()  # a child that exited is named, before the stop is taken as the cause
            if stop is not None and stop.is_set():
                raise TrialInterruptedError(what)
            return False

        super().wait_for(done_or_stopped, timeout, what)

    def wait_for_stack(self, timeout: float) -> None:
        n = self.node
        self.wait_for(lambda: n.count_subscribers("valve_states") >= 1
                      and n.count_subscribers("pressure_setpoints") >= 1
                      and all(n.count_publishers(t) >= 1 for t in self.topics
                              if t != self.pose_topic),
                      timeout, "the gait, the " + ("simulation" if self.sim else "bridge")
                      + " and the campaign did not discover each other")
        if self.sim:
            # lockstep: the gait's announcements must reach the simulation from the first trial
            self.wait_for(lambda: n.count_publishers(TOPIC_GAIT_NEXT_EVENT) >= 1
                          and n.count_subscribers(TOPIC_GAIT_NEXT_EVENT) >= 1, timeout,
                          f"the gait and the simulation did not discover {TOPIC_GAIT_NEXT_EVENT}")
            gait_ns = n.get_namespace()
            self.wait_for(lambda: any(i.node_name == GAIT_NODE and i.node_namespace == gait_ns
                                      for i in n.get_subscriptions_info_by_topic("/clock"))
                          and self.now() > -math.inf, timeout,
                          "the gait did not subscribe to the simulation's /clock")

    def set_gait(self, values: dict[str, Any]) -> None:
        """Set gait parameters (the gait is stopped: they hold from its next start)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        req = SetParameters.Request()
        req.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        res = self.call(f"{GAIT_NODE}/set_parameters", SetParameters, req, CALL_TIMEOUT_S)
        for name, result in zip(values, res.results, strict=True):
            if not result.successful:
                raise RuntimeError(f"the gait refused {name} = {values[name]!r}: {result.reason}")

    def enable(self, on: bool, stop: threading.Event | None = None) -> float:
        """Start (on) or stop the gait; after a start, its anchor on the stack's clock (s); a
        stop returns once the recording has taken the gait's safe state."""
        from std_srvs.srv import SetBool

        from snake_msgs_py.messages import SERVICE_GAIT_ENABLE

        answers: list[Any] = []

        def answered() -> bool:  # in sim time refused until the gait's first /clock: again
            answers.append(self.call(SERVICE_GAIT_ENABLE, SetBool, SetBool.Request(data=on),
                                     CALL_TIMEOUT_S))
            return bool(answers[-1].success)

        if not on:
            self.awaiting_safe = {TOPIC_VALVE_STATES, TOPIC_PRESSURE_SETPOINTS}
        self.wait_for(answered, CALL_TIMEOUT_S, f"the gait to {'start' if on else 'stop'}", stop)
        if not on:  # a busy campaign takes messages late: the trial's are all in before its end
            self.wait_for(lambda: not self.awaiting_safe, CALL_TIMEOUT_S,
                          "the gait's safe state in the recording", stop)
        match = re.search(r"anchored at t = ([0-9.eE+-]+) s", str(answers[-1].message))
        return float(match.group(1)) if match else self.now()

    def reset_sim(self, stop: threading.Event | None = None) -> float:
        """The simulation's start state (retried while the gait's last command is fresh); the
        simulated time it was reset at."""
        from std_srvs.srv import Trigger

        answers: list[Any] = []

        def done() -> bool:
            answers.append(self.call(SERVICE_SIM_RESET, Trigger, Trigger.Request(),
                                     CALL_TIMEOUT_S))
            return bool(answers[-1].success)

        try:
            self.wait_for(done, CALL_TIMEOUT_S, "the simulation to reset", stop)
        except TimeoutError:
            raise TimeoutError(f"sim/reset refused: {answers[-1].message}") from None
        match = re.search(r"reset at t = ([0-9.eE+-]+) s", str(answers[-1].message))
        return float(match.group(1)) if match else math.nan



# --- the operator, on the robot ------------------------------------------------------------------


class OperatorGoneError(Exception):
    """Standard input ended before the operator started a trial."""


class Operator:
    """The prompts before and after each trial on the robot; they read one line of stdin each."""

    def __init__(self, stdin: IO[str], stdout: IO[str]) -> None:
        self.stdin, self.stdout = stdin, stdout

    def _ask(self, prompt: str) -> str | None:
        self.stdout.write(prompt)
        self.stdout.flush()
        line = self.stdin.readline()
        return None if line == "" else line.strip()

    def ready(self, key: TrialKey, index: int, total: int) -> None:
        """Until the operator presses Enter; OperatorGoneError at the end of the input."""
        answer = self._ask(f"trial {index}/{total}, {key.describe()}: level the sand, place the "
                           "robot straight at the start, then press Enter to start ")
        if answer is None:
            raise OperatorGoneError("standard input ended: no operator to start the next trial")

    def distance_m(self, key: TrialKey) -> float | None:
        """The distance travelled, typed in cm (signed: + head first); None if left empty."""
        while True:
            answer = self._ask(f"{key.describe()} done: distance travelled in cm (+ head first; "
                               "empty: none): ")
            if not answer:
                return None
            try:
                cm = float(answer)
            except ValueError:
                cm = math.nan
            if math.isfinite(cm) and abs(cm) <= 1e4:
                return cm / 100.0
            self.stdout.write(f"distance = {answer!r} refused: allowed is a number of cm, "
                              "-10000 to 10000, or empty for none\n")


# --- one stack: its processes and its trials --------------------------------------------------


@dataclass
class Stack:
    """One gait with one simulation (or bridge) in one ROS domain, and the campaign's node."""

    index: int
    domain_id: int
    config: CampaignConfig
    hardware: bool
    params_file: Path
    forwarded: list[str]
    children: list[Child] = field(default_factory=list)
    recorder: StackRecorder | None = None

    def start(self, startup_timeout: float) -> None:
        c = self.config
        env = dict(os.environ)
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        common = ["--ros-args", "--params-file", str(self.params_file)]
        time_args = [] if self.hardware else ["-p", "use_sim_time:=true"]
        actuator = ["-p", f"max_pressure:={c.max_pressure!r}"]
        if not self.hardware:
            # lockstep: every edge applied at its own time (and odom published there, so the
            # speed metric's window ends, edges of the leading segment, are sampled exactly);
            # steps on the edges' grid; at most CLOCK_RATE_HZ ticks (/clock messages) a second
            step = sim_step_s(c.period, c.shift_percent)
            ticks_hz = min(CLOCK_RATE_HZ, c.real_time_factor / step)
            actuator += ["-p", "lockstep:=true",
                         "-p", f"real_time_factor:={c.real_time_factor!r}",
                         "-p", f"step_s:={step!r}",
                         "-p", f"clock_rate_hz:={max(10.0, ticks_hz)!r}",
                         "-p", f"state_rate_hz:={STATE_RATE_HZ}"]
            if c.robot_params:
                actuator += ["-p", f"robot_params:={Path(c.robot_params).resolve()}"]
        gait = ["-p", "autostart:=false", "-p", f"period:={c.period!r}",
                "-p", f"shift_percent:={c.shift_percent}",
                "-p", f"max_pressure:={c.max_pressure!r}",
                "-p", f"pressure:={c.pressures_MPa[0]!r}",
                "-p", f"direction:={c.directions[0]}", "-p", f"mode:={c.mode}"]
        name = "bridge" if self.hardware else "sim"
        self.children.append(Child(name, [*common, *time_args, *actuator, *self.forwarded], env))
        self.children.append(Child("gait", [*common, *time_args, *gait, *self.forwarded], env))
        topics = HARDWARE_TOPICS if self.hardware else SIM_TOPICS
        self.recorder = StackRecorder(self.domain_id, ["--ros-args", *self.forwarded]
                                      if self.forwarded else [], not self.hardware, topics,
                                      c.tracker_topic, self.children)
        self.recorder.wait_for_stack(startup_timeout)
        if self.hardware and c.tracker_topic:
            kind = self.recorder.add_tracker(startup_timeout)
            say(f"tracker_topic {c.tracker_topic}: {kind}")

    def run_trial(self, key: TrialKey, out: Path, stop: threading.Event,
                  operator: Operator | None = None, index: int = 0,
                  total: int = 0) -> TrialRow:
        """One trial, recorded into out/bags/<name>; an incomplete row if it was stopped."""
        rec = self.recorder
        assert rec is not None
        c = self.config
        bag_rel = f"bags/{key.bag_name}"
        rec.set_gait({"direction": key.direction, "pressure": float(key.pressure_MPa)})
        if operator is not None:
            operator.ready(key, index, total)
        rec.start_trial(TrialBag(out / bag_rel, rec.topics))
        t0: float | None = None
        reset_at = math.nan
        try:
            if self.hardware:
                t0 = rec.enable(True, stop)
            else:
                # lockstep holds the clock at the reset until the gait starts; the gait's
                # pattern must start there too, which it does unless its clock (a /clock
                # behind) is not there yet: then stop, reset and start again
                for _ in range(START_ATTEMPTS):
                    reset_at = rec.reset_sim(stop)
                    t0 = rec.enable(True, stop)
                    if abs(t0 - reset_at) <= 1e-6:
                        break
                    rec.enable(False)
                else:
                    say(f"snake-campaign: {key.describe()}: the gait started at t = {t0:.6f} "
                        f"s, the simulation was reset at t = {reset_at:.6f} s", err=True)
            assert t0 is not None
            end = t0 + c.duration_s
            if self.hardware:
                rec.wait_for(lambda: time.time() >= end, c.duration_s + CALL_TIMEOUT_S,
                             "the trial's end", stop)
                if c.tracker_topic:  # a pose at or after the end, if the tracker has one
                    with contextlib.suppress(TimeoutError):
                        rec.wait_for(lambda: rec.latest_pose_t >= end, TRACKER_WAIT_S,
                                     "a tracker pose after the trial's end", stop)
            else:
                # sim time runs at real_time_factor; a slow machine runs it slower
                rec.wait_for(lambda: rec.now() >= end + 0.05,
                             c.duration_s / min(c.real_time_factor, 1.0) * 10 + CALL_TIMEOUT_S,
                             f"odometry up to t = {end:.3f} s", stop)
            rec.enable(False)
        except (KeyboardInterrupt, TrialInterruptedError):
            self.safe_stop()
            ran = max(0.0, rec.now() - t0) if t0 is not None else 0.0
            rec.end_trial()
            return TrialRow(key, round(ran, 3), None, None, "", bag_rel, INCOMPLETE)
        except BaseException:
            self.safe_stop()
            rec.end_trial()
            raise
        poses = rec.end_trial()
        assert t0 is not None
        if not self.hardware:  # the poses of the robot before its reset are not this trial's
            poses = [p for p in poses if p.t >= reset_at - 1e-6]
        measured = trial_speed(poses, t0, c.duration_s, c.period)
        if not self.hardware:
            return TrialRow(key, c.duration_s, measured.speed_m_s, measured.distance_m,
                            "odom" if measured.speed_m_s is not None else "", bag_rel)
        typed = operator.distance_m(key) if operator is not None else None
        if c.tracker_topic and measured.speed_m_s is not None:
            return TrialRow(key, c.duration_s, measured.speed_m_s,
                            typed if typed is not None else measured.distance_m, "tracker",
                            bag_rel)
        if typed is not None:
            return TrialRow(key, c.duration_s, typed / c.duration_s, typed, "operator", bag_rel)
        return TrialRow(key, c.duration_s, None, None, "", bag_rel)

    def safe_stop(self) -> None:
        """Stop the gait (its safe state goes out), best effort: the robot first."""
        if self.recorder is not None:
            with contextlib.suppress(Exception):
                self.recorder.enable(False)

    def stop(self) -> None:
        """The gait first (its last messages vent every valve), then the sim or bridge."""
        if self.recorder is not None:
            self.recorder.close()
        for child in reversed(self.children):
            code = child.stop()
            if code != 0:
                tail = "\n".join(f"  {line}" for line in child.tail) or "  (no output)"
                say(f"snake-campaign: {child.name} (pid {child.popen.pid}) exited with code "
                    f"{code}; the end of its stderr:\n{tail}", err=True)


# --- results on disk and progress ------------------------------------------------------------


class Campaign:
    """The trials of one output directory: the rows so far, written after each trial."""

    def __init__(self, config: CampaignConfig, out: Path, rows: Sequence[TrialRow]) -> None:
        self.config = config
        self.out = out
        self.keys = protocol(config)
        self.index = {k: i + 1 for i, k in enumerate(self.keys)}
        self.rows = {r.key: r for r in rows if r.key in self.index}
        self.lock = threading.Lock()
        self.started = time.monotonic()
        self.walls: list[float] = []

    def todo(self) -> list[TrialKey]:
        return [k for k in self.keys if k not in self.rows or not self.rows[k].complete]

    def record(self, row: TrialRow, wall_s: float, stacks: int) -> None:
        with self.lock:
            self.rows[row.key] = row
            write_trials(self.out / "trials.csv", self.rows.values())
            if not row.complete:
                say(f"trial {self.index[row.key]}/{len(self.keys)} ({row.key.describe()}) "
                    f"stopped after {row.duration_s:g} s: marked incomplete")
                return
            self.walls.append(wall_s)
            left = len(self.todo())
            elapsed = time.monotonic() - self.started
            remaining = sum(self.walls) / len(self.walls) * left / stacks
            speed = (f"{row.speed_m_s * 100:.3f} cm/s from {row.source}"
                     if row.speed_m_s is not None else "no speed")
            say(f"trial {self.index[row.key]}/{len(self.keys)} ({row.key.describe()}): "
                f"{speed}; elapsed {_clock(elapsed)}, remaining ~{_clock(remaining)} "
                f"({left} trial{'s' if left != 1 else ''} left)")

    def finish(self) -> None:
        """summary.csv (with the offline model's speeds) and campaign.png from the rows."""
        from snake_control.campaign.plot import write_plot

        say("offline model (run_valves) for each condition ...")
        summary = summarize(self.config, self.rows.values(), model_speeds(self.config))
        write_summary(self.out / "summary.csv", summary)
        done = sum(1 for r in self.rows.values() if r.complete)
        write_plot(self.out / "campaign.png", summary,
                   f"{done} of {len(self.keys)} trials, {self.config.duration_s:g} s each")
        say(f"wrote {self.out / 'trials.csv'}, {self.out / 'summary.csv'}, "
            f"{self.out / 'campaign.png'}")


def _clock(seconds: float) -> str:
    s = max(0, round(seconds))
    return f"{s // 60}:{s % 60:02d}"


# --- main ----------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="snake-campaign",
        description="Run the paper's experiment protocol (every direction x pressure x trial) on "
                    "the simulation or the robot; record every trial.",
        epilog="Arguments after --ros-args go to every node, e.g. --ros-args -p port:=/dev/ttyACM0")
    p.add_argument("--config", type=Path, default=None,
                   help=f"protocol file (default: config/{DEFAULT_CONFIG}, the paper's)")
    p.add_argument("--out", type=Path, required=True,
                   help="output directory: trials.csv, summary.csv, campaign.png, bags/")
    p.add_argument("--hardware", action="store_true",
                   help="the robot through the bridge (real time, operator prompts on stdin)")
    p.add_argument("--resume", action="store_true",
                   help="go on with the campaign in --out: skip its complete trials")
    p.add_argument("--parallel", type=int, default=1,
                   help="simulation only: stacks side by side, in ROS domains ROS_DOMAIN_ID, "
                        "+1, ... (default 1)")
    p.add_argument("--domain-ids", type=int, nargs="+", default=None,
                   help="the stacks' ROS domain ids (instead of consecutive ones)")
    p.add_argument("--params-file", type=Path, default=None,
                   help="ROS parameter file for the nodes (default: config/bringup.yaml)")
    p.add_argument("--startup-timeout", type=float, default=60.0,
                   help="wall seconds to wait for the nodes to discover each other")
    return p


def _refuse(text: str) -> int:
    print(f"snake-campaign: {text}", file=sys.stderr)
    return 2


def _domains(args: argparse.Namespace) -> list[int] | str:
    """The stacks' domain ids, or why the arguments are refused."""
    if args.domain_ids is not None:
        ids = list(args.domain_ids)
    else:
        if not 1 <= args.parallel <= 16:
            return f"--parallel = {args.parallel}: allowed is 1 to 16"
        base_text = os.environ.get("ROS_DOMAIN_ID", "0") or "0"
        try:
            base = int(base_text)
        except ValueError:
            return f"ROS_DOMAIN_ID = {base_text!r}: allowed is an integer 0 to 232"
        ids = [base + k for k in range(args.parallel)]
    bad = [d for d in ids if not 0 <= d <= 232]
    if bad or len(set(ids)) != len(ids):
        return f"domain ids {ids}: allowed are distinct integers 0 to 232"
    if args.hardware and len(ids) > 1:
        return "--parallel/--domain-ids: the robot is one; allowed with --hardware is 1 stack"
    return ids


def prepare_out(config: CampaignConfig, out: Path, resume: bool) -> list[TrialRow] | str:
    """The rows already in `out` (resume), or why `out` is refused."""
    trials, saved = out / "trials.csv", out / "campaign.yaml"
    if trials.exists() and not resume:
        return (f"--out {out} already holds a campaign (trials.csv); pass --resume to go on "
                "with it, or give another --out")
    rows: list[TrialRow] = []
    if resume and saved.exists():
        try:
            before = yaml.safe_load(saved.read_text(encoding="utf-8"))
        except (OSError, yaml.YAMLError) as exc:
            return f"--resume: cannot read {saved} ({exc})"
        now = config.as_dict()
        for key in now:
            if key == "real_time_factor":  # how fast, not what: results do not depend on it
                continue
            if not isinstance(before, dict) or before.get(key) != now[key]:
                was = before.get(key) if isinstance(before, dict) else before
                return (f"--resume: {key} = {now[key]!r} in the config, but the campaign in "
                        f"{out} ran {key} = {was!r}; allowed is the same protocol")
    if resume and trials.exists():
        try:
            rows = read_trials(trials)
        except (OSError, ResultsError) as exc:
            return f"--resume: {exc}"
    out.mkdir(parents=True, exist_ok=True)
    saved.write_text(yaml.safe_dump(config.as_dict(), sort_keys=False), encoding="utf-8")
    return rows


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    own, ros_args = split_ros_args(argv[1:])
    args = build_parser().parse_args(own)
    config_path = args.config or default_config_file()
    try:
        config = load_config(config_path)
    except ConfigError as exc:
        return _refuse(str(exc))
    if not args.hardware and config.tracker_topic:
        return _refuse(f"tracker_topic = {config.tracker_topic!r}: the simulation measures "
                       "from odom; allowed without --hardware is empty")
    domains = _domains(args)
    if isinstance(domains, str):
        return _refuse(domains)
    params_file = args.params_file or default_params_file()
    if not params_file.is_file():
        return _refuse(f"--params-file {params_file}: no such file")
    prepared = prepare_out(config, args.out, args.resume)
    if isinstance(prepared, str):
        return _refuse(prepared)
    campaign = Campaign(config, args.out, prepared)
    todo = campaign.todo()
    say(f"campaign: {len(campaign.keys)} trials of {config.duration_s:g} s "
        f"({len(config.directions)} directions x {len(config.pressures_MPa)} pressures x "
        f"{config.trials}); {len(campaign.keys) - len(todo)} already complete, {len(todo)} to "
        f"run on the {'robot' if args.hardware else 'simulation'} with config {config_path}")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from snake_control.nodes.runtime import catch_stop_signals, ignore_stop_signals

    catch_stop_signals()
    forwarded = ros_args[1:]
    stacks = [Stack(i, d, config, args.hardware, params_file, forwarded)
              for i, d in enumerate(domains[:max(1, min(len(domains), len(todo)))])]
    stop = threading.Event()
    code = 0
    interrupted = False
    try:
        if todo:
            for stack in stacks:
                stack.start(args.startup_timeout)
            say("stack" + ("s" if len(stacks) > 1 else "") + " up: "
                + "; ".join(f"domain {s.domain_id}: " + ", ".join(
                    f"{c.name} (pid {c.popen.pid})" for c in s.children) for s in stacks))
            if args.hardware:
                interrupted = run_hardware(stacks[0], campaign, todo, stop)
            else:
                interrupted = run_sim(stacks, campaign, todo, stop)
    except KeyboardInterrupt:
        interrupted = True
    except (TimeoutError, RuntimeError, OperatorGoneError) as exc:
        print(f"snake-campaign: {exc}", file=sys.stderr)
        code = 1
    finally:
        ignore_stop_signals()  # the ordered stop must not be cut short
        stop.set()
        for stack in stacks:
            stack.safe_stop()
        for stack in stacks:
            stack.stop()
    if interrupted:
        say("snake-campaign: stopped; the trials done are in trials.csv: --resume runs the rest",
            err=True)
        code = EXIT_INTERRUPTED
    campaign.finish()
    return code


def run_hardware(stack: Stack, campaign: Campaign, todo: list[TrialKey],
                 stop: threading.Event) -> bool:
    """The robot's trials one by one in this thread (stdin prompts); True if interrupted."""
    from snake_control.nodes.runtime import ignore_stop_signals

    operator = Operator(sys.stdin, sys.stdout)
    for key in todo:
        t = time.monotonic()
        try:
            row = stack.run_trial(key, campaign.out, stop, operator, campaign.index[key],
                                  len(campaign.keys))
        except KeyboardInterrupt:  # at a prompt, between trials: nothing is running
            ignore_stop_signals()
            return True
        campaign.record(row, time.monotonic() - t, 1)
        if not row.complete:
            ignore_stop_signals()
            return True
    return False


def run_sim(stacks: Sequence[Stack], campaign: Campaign, todo: list[TrialKey],
            stop: threading.Event) -> bool:
    """The trials shared by the stacks, one worker thread each; True if interrupted."""
    from snake_control.nodes.runtime import ignore_stop_signals

    work: queue.Queue[TrialKey] = queue.Queue()
    for key in todo:
        work.put(key)
    errors: list[BaseException] = []

    def worker(stack: Stack, finished: threading.Event) -> None:
        try:
            while not stop.is_set():
                try:
                    key = work.get_nowait()
                except queue.Empty:
                    return
                t = time.monotonic()
                try:
                    row = stack.run_trial(key, campaign.out, stop)
                except BaseException as exc:  # reported by the main thread
                    errors.append(exc)
                    stop.set()
                    return
                campaign.record(row, time.monotonic() - t, len(stacks))
        finally:
            finished.set()

    # Done events, not Thread.join: a join cut short by Ctrl-C can report a live thread ended.
    done = [threading.Event() for _ in stacks]
    for stack, finished in zip(stacks, done, strict=True):
        threading.Thread(target=worker, args=(stack, finished), daemon=True).start()
    interrupted = False
    try:
        while not all(d.is_set() for d in done):
            time.sleep(POLL_S)
    except KeyboardInterrupt:
        ignore_stop_signals()
        interrupted = True
        stop.set()
        while not all(d.is_set() for d in done):
            time.sleep(POLL_S)
    if errors:
        raise errors[0]
    return interrupted or any(not r.complete for r in campaign.rows.values()
                              if r.key in set(todo))


__all__ = ["COMPLETE", "EXIT_INTERRUPTED", "main"]
