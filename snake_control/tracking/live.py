"""The live tracker's bookkeeping, without ROS: a video file played at its own rate, and what
the diagnostics report (markers seen, frame rate, dropped frames).

A video file stands in for a camera: frame k is due at the play's start plus its timestamp.
A frame that is due is tracked; one that is more than a frame interval late (the tracker fell
behind) is dropped, counted, and not tracked, so the poses keep the camera's timing rather
than drifting behind the wall clock.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass, field

#: Seconds of frames the frame rate is measured over.
RATE_WINDOW_S = 2.0
#: The robot counts as lost when both its markers have not been seen for this long (s).
LOST_AFTER_S = 1.0


def late_by(t_video: float, start_wall: float, now_wall: float) -> float:
    """How late (s; negative: early) a frame of a file is, played from start_wall."""
    return now_wall - (start_wall + t_video)


def should_drop(lateness_s: float, frame_interval_s: float) -> bool:
    """A frame later than one frame interval is dropped (the next one is nearly due)."""
    return lateness_s > frame_interval_s


@dataclass
class LiveStats:
    """Counts for the diagnostics, updated by the capture loop (wall times in s)."""

    frames: int = 0
    dropped: int = 0
    markers_seen: int = 0
    bed_frames: int = 0
    robot_seen_at: float = float("-inf")
    ended: str = ""
    _times: collections.deque[float] = field(default_factory=collections.deque)

    def tracked(self, now: float, markers_seen: int, robot_seen: bool, bed_frames: int) -> None:
        self.frames += 1
        self.markers_seen = markers_seen
        self.bed_frames = bed_frames
        if robot_seen:
            self.robot_seen_at = now
        self._times.append(now)
        while self._times and self._times[0] < now - RATE_WINDOW_S:
            self._times.popleft()

    def drop(self) -> None:
        self.dropped += 1

    def frame_rate_hz(self, now: float) -> float:
        """Frames tracked per second over the last RATE_WINDOW_S."""
        recent = [t for t in self._times if t >= now - RATE_WINDOW_S]
        if len(recent) < 2:
            return 0.0
        return (len(recent) - 1) / max(recent[-1] - recent[0], 1e-9)

    def robot_lost(self, now: float) -> bool:
        return now - self.robot_seen_at > LOST_AFTER_S

    def summary(self, now: float) -> tuple[int, str]:
        """(level, message): 0 OK, 1 WARN, 2 ERROR, as diagnostic_msgs numbers them."""
        if self.ended:
            return 2, self.ended
        if self.bed_frames == 0:
            return 1, "the bed markers have not all been seen yet: no bed frame"
        if self.robot_lost(now):
            return 1, f"the robot's markers not both seen for over {LOST_AFTER_S:g} s"
        return 0, "tracking"
