"""A trial's speed from stamped poses, by the model's metric (snake_sim.metrics). No ROS import.

The poses are the centre of mass and the body's heading, as `odom` gives them (its yaw is the
angle of the mean body axis, tail to head) and as a tracker's PoseStamped or Odometry does. They
are resampled at 100 Hz from the trial's start t0, and snake_sim.metrics.undulation_speed is
applied with the axis taken from the heading: after two periods of warm-up, over whole periods,
the displacement of the centre of mass projected on the window's mean body axis.

Between poses the resampling interpolates linearly, which is right for a tracker's few missing
frames but would silently invent a long loss: the body sways once per period, so a straight line
across a gap of a quarter period already misses the sway's peak by about 30 % of its amplitude
(1 - cos 45 deg), and across half a period by all of it. A trial whose poses leave a gap longer
than MAX_GAP_PERIODS of a period anywhere from its start to its end has no speed from them (the
campaign then asks the operator). At the tests' 2 s period that is 0.5 s: 15 frames in a row
at 30 fps, longer than a hand or a glare hides a marker, shorter than a lost robot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from snake_sim.metrics import MetricError, undulation_speed
from snake_sim.simulate import SAMPLE_DT

#: The longest gap between poses, as a fraction of the gait's period, a trial may have.
MAX_GAP_PERIODS = 0.25


@dataclass(frozen=True)
class Pose2D:
    """A stamped planar pose: time (s), position (m), heading (rad)."""

    t: float
    x: float
    y: float
    yaw: float


def yaw_from_quaternion(z: float, w: float, x: float = 0.0, y: float = 0.0) -> float:
    """The rotation about z (rad) of a quaternion."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@dataclass(frozen=True)
class TrackResult:
    """Speed (m/s, None if it cannot be measured: `why`) and net distance (m) of a trial."""

    speed_m_s: float | None
    distance_m: float | None
    why: str = ""


def trial_speed(poses: Sequence[Pose2D], t0: float, duration_s: float,
                period: float) -> TrackResult:
    """Speed and distance of the trial that ran from t0 for duration_s, from its poses."""
    if len(poses) < 2:
        return TrackResult(None, None, f"{len(poses)} pose(s) recorded")
    ordered = sorted(poses, key=lambda p: p.t)
    t = np.array([p.t for p in ordered])
    slack = 0.5 * SAMPLE_DT
    if t[0] > t0 + slack:
        return TrackResult(None, None, f"the first pose is at {t[0] - t0:+.3f} s after the start")
    end = t0 + duration_s
    last = min(float(t[-1]), end)
    samples = math.floor((last - t0) / SAMPLE_DT + 1e-6)
    grid = np.arange(samples + 1) * SAMPLE_DT
    xy = np.array([[p.x, p.y] for p in ordered])
    yaw = np.unwrap(np.array([p.yaw for p in ordered]))
    com = np.column_stack([np.interp(t0 + grid, t, xy[:, i]) for i in (0, 1)])
    heading = np.interp(t0 + grid, t, yaw)
    axis = np.column_stack([np.cos(heading), np.sin(heading)])
    distance = float(np.linalg.norm(com[-1] - com[0]))
    if t[-1] < end - slack:
        return TrackResult(None, distance, f"the poses end {end - t[-1]:.3f} s before the end")
    gap, at = largest_gap(t, t0, end)
    if gap > MAX_GAP_PERIODS * period + slack:
        return TrackResult(None, distance, f"no pose for {gap:.3f} s from {at - t0:.3f} s into "
                           f"the trial; allowed is a gap up to {MAX_GAP_PERIODS:g} of a period "
                           f"({MAX_GAP_PERIODS * period:.3f} s)")
    try:
        speed = undulation_speed(grid, com, com, com + axis, period)
    except MetricError as exc:
        return TrackResult(None, distance, str(exc))
    return TrackResult(speed, distance)


def largest_gap(t: np.ndarray, t0: float, end: float) -> tuple[float, float]:
    """The longest time without a pose (s) over [t0, end] of sorted times t covering it, and
    the time it starts."""
    first = max(int(np.searchsorted(t, t0, side="right")) - 1, 0)
    last = min(int(np.searchsorted(t, end, side="left")), len(t) - 1)
    inside = t[first:last + 1]
    if len(inside) < 2:
        return 0.0, t0
    gaps = np.diff(inside)
    k = int(np.argmax(gaps))
    return float(gaps[k]), float(inside[k])
