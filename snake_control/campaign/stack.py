"""One stack of the campaign: a gait with a simulation (or the bridge) in one ROS domain, as
snake_control.stack.launcher starts them, and the campaign's recorder node in that domain.

On the simulation it runs in lockstep (every edge applied at its own time, and odom published
there, so the speed metric's window ends, edges of the leading segment, are sampled exactly),
with steps on the edges' grid and at most CLOCK_RATE_HZ ticks (/clock messages) a wall second.
"""

from __future__ import annotations

import contextlib
import threading
from dataclasses import dataclass
from pathlib import Path

from snake_control.campaign.config import CampaignConfig, sim_step_s
from snake_control.campaign.operator import Operator
from snake_control.campaign.recorder import TrialRecorder
from snake_control.campaign.results import TrialKey, TrialRow
from snake_control.campaign.trial import CALL_TIMEOUT_S, robot_trial, sim_trial
from snake_control.cli_util import say
from snake_control.stack.launcher import StackLauncher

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


def node_args(config: CampaignConfig, hardware: bool) -> tuple[list[str], list[str]]:
    """(the actuator node's, the gait's) parameters for this protocol."""
    c = config
    actuator = ["-p", f"max_pressure:={c.max_pressure!r}"]
    if not hardware:
        step = sim_step_s(c.period, c.shift_percent)
        ticks_hz = min(CLOCK_RATE_HZ, c.real_time_factor / step)
        actuator += ["-p", "lockstep:=true",
                     "-p", f"real_time_factor:={c.real_time_factor!r}",
                     "-p", f"step_s:={step!r}",
                     "-p", f"clock_rate_hz:={max(10.0, ticks_hz)!r}",
                     "-p", f"state_rate_hz:={STATE_RATE_HZ}"]
        if c.robot_params:
            actuator += ["-p", f"robot_params:={Path(c.robot_params).resolve()}"]
    gait = ["-p", f"period:={c.period!r}",
            "-p", f"shift_percent:={c.shift_percent}",
            "-p", f"max_pressure:={c.max_pressure!r}",
            "-p", f"pressure:={c.pressures_MPa[0]!r}",
            "-p", f"direction:={c.directions[0]}", "-p", f"mode:={c.mode}"]
    return actuator, gait


@dataclass
class Stack:
    """One stack's processes and the campaign's node in its domain."""

    index: int
    domain_id: int
    config: CampaignConfig
    hardware: bool
    params_file: Path
    forwarded: list[str]
    launcher: StackLauncher | None = None
    recorder: TrialRecorder | None = None

    def start(self, startup_timeout: float) -> None:
        actuator, gait = node_args(self.config, self.hardware)
        self.launcher = StackLauncher(hardware=self.hardware, params_file=self.params_file,
                                      forwarded=self.forwarded, actuator_args=actuator,
                                      gait_args=gait, domain_id=self.domain_id)
        self.launcher.start()
        topics = HARDWARE_TOPICS if self.hardware else SIM_TOPICS
        self.recorder = TrialRecorder(self.domain_id, ["--ros-args", *self.forwarded]
                                      if self.forwarded else [], not self.hardware, topics,
                                      self.config.tracker_topic, self.launcher.check)
        rec = self.recorder
        rec.wait_for_stack(startup_timeout, [t for t in topics if t != rec.pose_topic],
                           lockstep=not self.hardware)
        if not self.hardware:  # the stack's time is known: the simulation's odometry
            rec.wait_for(lambda: rec.now() > float("-inf"), startup_timeout,
                         "the simulation's first odometry")
        if self.hardware and self.config.tracker_topic:
            kind = rec.add_tracker(startup_timeout)
            say(f"tracker_topic {self.config.tracker_topic}: {kind}")

    def run_trial(self, key: TrialKey, out: Path, stop: threading.Event,
                  operator: Operator | None = None, index: int = 0,
                  total: int = 0) -> TrialRow:
        """One trial, recorded into out/bags/<name>; an incomplete row if it was stopped."""
        assert self.recorder is not None
        if self.hardware:
            assert operator is not None
            return robot_trial(self.recorder, self.config, key, out, stop, self.safe_stop,
                               operator, index, total)
        return sim_trial(self.recorder, self.config, key, out, stop, self.safe_stop)

    def describe(self) -> str:
        """`domain N: sim (pid A), gait (pid B)`."""
        return f"domain {self.domain_id}: " + (self.launcher.describe() if self.launcher else "")

    def safe_stop(self) -> None:
        """Stop the gait (its safe state goes out), best effort: the robot first."""
        if self.recorder is not None:
            with contextlib.suppress(Exception):
                self.recorder.stop_gait(CALL_TIMEOUT_S)

    def stop(self) -> None:
        """The gait first (its last messages vent every valve), then the sim or bridge."""
        if self.recorder is not None:
            self.recorder.close()
        if self.launcher is None:
            return
        for child, code in self.launcher.stop():
            if code != 0:
                say(f"snake-campaign: {child.name} (pid {child.pid}) exited with code "
                    f"{code}; the end of its stderr:\n{child.stderr_tail()}", err=True)
