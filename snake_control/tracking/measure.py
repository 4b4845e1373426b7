"""The speed of a tracked run, by the simulation's metric (snake_sim.metrics), and its start.

The tracked frames become stamped poses (the markers' centre and the tail-to-head heading) and
go through snake_control.campaign.speed.trial_speed, the campaign's measure of a trial: after
two periods of warm-up from the gait's start, over whole periods, the centre's displacement
along the mean body axis, positive head first. Frames where a marker was hidden are left out
(the poses around them are interpolated for the metric only).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from snake_control.campaign.speed import Pose2D, TrackResult, trial_speed
from snake_control.tracking.track import FrameTrack

#: The centre must move this far (m) from where it stood to count as the first motion.
MOTION_THRESHOLD_M = 0.003
#: Frames averaged for where the robot stood before it moved.
STILL_FRAMES = 5


class MeasureError(ValueError):
    """Nothing to measure (no tracked frame, no motion); the message is one line."""


@dataclass(frozen=True)
class RunMeasure:
    """The JSON summary of a tracked video."""

    frames: int
    tracked: int
    start_s: float
    speed_m_s: float | None
    distance_m: float | None
    duration_s: float
    why: str = ""


def poses(tracks: Sequence[FrameTrack]) -> list[Pose2D]:
    """A pose for every frame where both markers were seen."""
    out = []
    for f in tracks:
        com, heading = f.com, f.heading
        if com is not None and heading is not None:
            out.append(Pose2D(f.t, com[0], com[1], heading))
    return out


def detect_start(tracks: Sequence[FrameTrack],
                 threshold_m: float = MOTION_THRESHOLD_M) -> float:
    """The onset of the first motion: the centre first moves `threshold_m` from where it stood
    (the mean of its first STILL_FRAMES tracked frames); the onset is the last frame before
    that at which it was still within a third of it (about the tracking's noise)."""
    seen = poses(tracks)
    if not seen:
        raise MeasureError("the robot's two markers are never both seen: nothing to measure")
    xy = np.array([[p.x, p.y] for p in seen])
    still = xy[:STILL_FRAMES].mean(axis=0)
    moved = np.nonzero(np.linalg.norm(xy - still, axis=1) > threshold_m)[0]
    if len(moved) == 0:
        raise MeasureError(f"the robot never moves {threshold_m * 1000:g} mm: no start to "
                           "detect; give --start")
    offsets = np.linalg.norm(xy[:int(moved[0])] - still, axis=1)
    still_frames = np.nonzero(offsets <= threshold_m / 3.0)[0]
    return seen[int(still_frames[-1]) if len(still_frames) else 0].t


def measure(tracks: Sequence[FrameTrack], period: float,
            start: float | None = None) -> RunMeasure:
    """Speed and distance of the run from `start` (default: its first motion) to the end."""
    if not tracks:
        raise MeasureError("no frames")
    t0 = detect_start(tracks) if start is None else start
    seen = poses(tracks)
    end = tracks[-1].t
    duration = end - t0
    result: TrackResult = (trial_speed(seen, t0, duration, period) if duration > 0 else
                           TrackResult(None, None, f"--start {t0:g} s is at or after the "
                                       f"video's end ({end:g} s)"))
    return RunMeasure(len(tracks), len(seen), t0, result.speed_m_s, result.distance_m,
                      max(0.0, duration), result.why)
