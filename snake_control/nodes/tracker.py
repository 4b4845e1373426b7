"""The live tracker: `ros2 run snake_control tracker --ros-args -p setup:=tracking.yaml
-p device:=/dev/video0`.

Reads a camera (an index or a /dev/ path) or a video file played at its own rate, finds the
robot's and the bed's ArUco markers in each frame (snake_control.tracking, the same tracker as
`snake-track`) and publishes:

- `tracker/pose` (geometry_msgs/PoseStamped, frame `bed`): the centre of the robot's markers
  and the heading of its body axis (tail to head) as a yaw; stamped with the system clock at
  capture (a file: the play's start plus the frame's timestamp); only when both markers are
  seen.
- `/diagnostics`: one status `snake_control: tracker` with markers seen, frame rate, dropped
  frames, frames tracked; WARN while the robot or the bed is not seen, ERROR once the device
  ends (the end of a file) or fails.

A setup that is refused or a device that cannot be opened stops the node at start with exit
code 2 and one line naming it. Frames are taken in a capture thread; late frames of a file are
dropped and counted (snake_control.tracking.live).
"""

from __future__ import annotations

import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time

from snake_control import resources
from snake_control.nodes.parameters import ParameterTable, ParamSpec, declare, described
from snake_control.nodes.runtime import StackNode, StartupError, run_node
from snake_control.tracking.calibration import CameraCalibration, load_calibration
from snake_control.tracking.live import LiveStats, late_by, should_drop
from snake_control.tracking.setup_file import SetupError, TrackingSetup, load_setup
from snake_control.tracking.track import RobotTracker
from snake_control.tracking.video import VideoError, VideoFile, is_camera, open_camera
from snake_msgs_py.contract import TOPIC_DIAGNOSTICS
from snake_msgs_py.messages import DIAGNOSTICS_QOS, yaw_quaternion

NODE_NAME = "tracker"
TOPIC_POSE = "tracker/pose"
FRAME_BED = "bed"
STATUS_NAME = "snake_control: tracker"
SETUP_FILE = "tracking.yaml"
DIAGNOSTICS_PERIOD_RANGE_S = (0.05, 60.0)
#: The pose's QoS: reliable (a best-effort subscriber, as the campaign's, matches it too).
POSE_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                      depth=10)

PARAMETERS = ParameterTable(
    node=NODE_NAME,
    title="Camera tracker parameters (`tracker`)",
    intro="""\
Every parameter of the tracker is read at start only (read-only at run time). A bad setup file
or a device that cannot be opened stops it with exit code 2 and a one-line error naming it.
docs/tracking.md describes the setup file and the calibration.""",
    specs=(
        ParamSpec("setup", "", "tracking setup YAML (empty: the package's "
                  "`config/tracking.yaml`)", read_only=True, node_checks=True),
        ParamSpec("device", "0", "a camera index (`0`), a device path (`/dev/video0`) or a "
                  "video file, played at its own rate", read_only=True, node_checks=True),
        ParamSpec("loop", False, "a video file: play it again from its start when it ends "
                  "(the timestamps go on; for demonstrations and tests)", read_only=True,
                  node_checks=True),
        ParamSpec("diagnostics_period_s", 1.0, "period of /diagnostics", unit="s",
                  low=DIAGNOSTICS_PERIOD_RANGE_S[0], high=DIAGNOSTICS_PERIOD_RANGE_S[1],
                  read_only=True, node_checks=True),
    ),
)


class TrackerNode(StackNode):
    """Wires a capture thread running snake_control.tracking to the pose and diagnostics."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self._device_as_string()
        declared = declare(self, PARAMETERS)
        period = float(declared["diagnostics_period_s"])
        low, high = DIAGNOSTICS_PERIOD_RANGE_S
        if not low <= period <= high:
            raise StartupError(f"{NODE_NAME}: diagnostics_period_s = {period:g} s refused: "
                               f"allowed is {low:g} to {high:g} s")
        self.device = str(declared["device"])
        self.loop = bool(declared["loop"])
        try:
            path = str(declared["setup"]) or resources.config_file(SETUP_FILE,
                                                                   "-p setup:=FILE")
            self.setup: TrackingSetup = load_setup(path)
            calibration: CameraCalibration | None = (load_calibration(self.setup.camera)
                                                     if self.setup.camera else None)
            self.tracker = RobotTracker(self.setup, calibration)
            self._source: Any = (open_camera(self.device) if is_camera(self.device)
                                 else VideoFile(self.device))
        except resources.ResourceError as exc:
            raise StartupError(f"{NODE_NAME}: setup: {exc}") from None
        except (SetupError, VideoError) as exc:
            raise StartupError(f"{NODE_NAME}: {exc}") from None
        self.stats = LiveStats()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._pose_pub = self.create_publisher(PoseStamped, TOPIC_POSE, POSE_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS,
                                               DIAGNOSTICS_QOS)
        self.create_timer(period, self.publish_diagnostics)
        self._thread = threading.Thread(target=self._capture, daemon=True)
        self._thread.start()

    def describe_parameter(self, name: str) -> ParameterDescriptor:
        """The declared descriptor, with the range the tracker checks itself (for tools)."""
        return self.describe_parameters([name])[0]

    def describe_parameters(self, names: list[str]) -> list[ParameterDescriptor]:
        return described(self, PARAMETERS, names)

    def _device_as_string(self) -> None:
        """`-p device:=0` arrives as an integer (ROS types the value by its look): take it as
        the camera index it is, a string like every other device."""
        from rclpy.parameter import Parameter

        overrides: dict[str, Any] = self._parameter_overrides
        given = overrides.get("device")
        if given is not None and given.type_ == Parameter.Type.INTEGER:
            overrides["device"] = Parameter("device", value=str(given.value))

    # --- capture ------------------------------------------------------------------------

    def _capture(self) -> None:
        try:
            if isinstance(self._source, VideoFile):
                self._play_file(self._source)
            else:
                self._read_camera(self._source)
        except Exception as exc:  # the device failed: diagnostics say so, the node stays up
            with self._lock:
                self.stats.ended = f"device {self.device}: {type(exc).__name__}: {exc}"

    def _play_file(self, video: VideoFile) -> None:
        interval = 1.0 / video.fps
        start = time.time()
        while True:
            t_end = start
            for frame in video.frames():
                if self._stop.is_set():
                    return
                t_end = start + frame.t + interval
                lateness = late_by(frame.t, start, time.time())
                if lateness < 0:
                    self._stop.wait(-lateness)
                elif should_drop(lateness, interval):
                    with self._lock:
                        self.stats.drop()
                    continue
                self._track(frame.image, start + frame.t)
            if not self.loop:
                break
            video.close()
            video = VideoFile(self.device)
            self._source = video
            start = t_end  # the next play begins one frame after this one's last
        with self._lock:
            self.stats.ended = f"the video {self.device} ended"

    def _read_camera(self, cap: Any) -> None:
        while not self._stop.is_set():
            ok, image = cap.read()
            stamp = time.time()
            if not ok:
                with self._lock:
                    self.stats.ended = f"device {self.device}: no frame (unplugged?)"
                return
            self._track(image, stamp)

    def _track(self, image: Any, stamp: float) -> None:
        f = self.tracker.track(image, stamp)
        com, heading = f.com, f.heading
        with self._lock:
            self.stats.tracked(time.time(), f.markers_seen, com is not None,
                               self.tracker.bed_frames)
        if com is None or heading is None:
            return
        msg = PoseStamped()
        msg.header.stamp = Time(nanoseconds=round(stamp * 1e9)).to_msg()
        msg.header.frame_id = FRAME_BED
        msg.pose.position.x, msg.pose.position.y = com
        msg.pose.position.z = self.setup.robot_marker_height_m
        msg.pose.orientation = yaw_quaternion(heading)
        self._pose_pub.publish(msg)

    # --- diagnostics ----------------------------------------------------------------------

    def status(self) -> DiagnosticStatus:
        now = time.time()
        with self._lock:
            s = self.stats
            level, message = s.summary(now)
            values = {"device": self.device, "markers_seen": str(s.markers_seen),
                      "frame_rate_hz": f"{s.frame_rate_hz(now):.2f}",
                      "frames_tracked": str(s.frames), "dropped_frames": str(s.dropped),
                      "bed_frames": str(s.bed_frames),
                      "robot_lost": str(s.robot_lost(now)).lower()}
        return DiagnosticStatus(level=bytes([level]), name=STATUS_NAME, message=message,
                                hardware_id=self.device,
                                values=[KeyValue(key=k, value=v) for k, v in values.items()])

    def publish_diagnostics(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self.status()]
        self._diag_pub.publish(msg)

    def on_exit(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        release = getattr(self._source, "close", None) or self._source.release
        release()


def main(argv: list[str] | None = None) -> int:
    return run_node(argv, TrackerNode)
