"""The speed report: the recorded path on a regular grid, and the undulation speed of docs/model.md.

Plain NumPy (no ROS): the recorder hands over its samples as a `Recording`; `resample` puts the
centre of mass and the tail and head centroids on a 100 Hz grid from the gait's start, which is
what snake_sim.metrics.undulation_speed measures, exactly as for an offline run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from snake_sim.metrics import MetricError, undulation_speed

#: Samples of the resampled path per simulated second, for the speed metric.
RESAMPLE_HZ = 100.0


@dataclass(frozen=True)
class Recording:
    """What the recorder received: odom (n, 3: stamp s, x m, y m), link poses at pose_t (m,)
    as poses (m, 9, 2: centroids tail first, m)."""

    odom: np.ndarray
    pose_t: np.ndarray
    poses: np.ndarray


@dataclass(frozen=True)
class Track:
    """The path from the gait's start: t (s since then), com, tail (p_1), head (p_9) as (n, 2)."""

    t: np.ndarray
    com: np.ndarray
    tail: np.ndarray
    head: np.ndarray

    @property
    def moved_m(self) -> float:
        """Straight-line distance of the centre of mass from start to end (m)."""
        return float(np.linalg.norm(self.com[-1] - self.com[0]))


def resample(rec: Recording, t0: float, t1: float = math.inf) -> Track:
    """The recording from t0 to t1 (at most) on a RESAMPLE_HZ grid; ValueError if too short."""
    odom = rec.odom[rec.odom[:, 0] >= t0 - 1.0 / RESAMPLE_HZ]
    if len(odom) < 2 or len(rec.pose_t) < 2:
        raise ValueError("too little odometry recorded")
    t_end = min(float(odom[-1, 0]), t1) - t0
    grid = np.arange(0.0, math.floor(t_end * RESAMPLE_HZ + 1e-9) + 1) / RESAMPLE_HZ

    def at(times: np.ndarray, values: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(t0 + grid, times, values[:, i]) for i in (0, 1)])

    return Track(t=grid, com=at(odom[:, 0], odom[:, 1:]), tail=at(rec.pose_t, rec.poses[:, 0]),
                 head=at(rec.pose_t, rec.poses[:, -1]))


def speed_text(track: Track, period: float) -> str:
    """The undulation speed (`1.234 cm/s`), or why it cannot be measured on this track."""
    try:
        speed = undulation_speed(track.t, track.com, track.tail, track.head, period)
    except MetricError as exc:
        return f"not measurable ({exc})"
    return f"{speed * 100:.3f} cm/s"


def summary_line(track: Track, period: float) -> str:
    """The line bringup prints at the end of a simulated run."""
    return (f"ran {track.t[-1]:.2f} s: centre of mass moved {track.moved_m * 100:.2f} cm; "
            f"undulation speed {speed_text(track, period)}")
