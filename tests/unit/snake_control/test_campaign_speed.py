"""snake_control.campaign.speed: a trial's speed from its poses, by the model's metric."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snake_control.campaign.speed import Pose2D, trial_speed, yaw_from_quaternion


def test_speed_from_poses_is_the_model_metric() -> None:
    """A body heading 30 degrees left moving along its axis at 1 cm/s with a sideways wobble:
    the metric gives 1 cm/s (the wobble averages out over whole periods), signed by heading."""
    period, t0, duration = 2.0, 100.0, 12.0
    yaw = math.radians(30)
    axis = np.array([math.cos(yaw), math.sin(yaw)])
    normal = np.array([-axis[1], axis[0]])
    poses = []
    for t in np.arange(t0 - 0.5, t0 + duration + 0.5, 0.037):
        xy = 0.01 * (t - t0) * axis + 0.003 * math.sin(2 * math.pi * (t - t0) / period) * normal
        poses.append(Pose2D(float(t), float(xy[0]), float(xy[1]), yaw))
    forward = trial_speed(poses, t0, duration, period)
    assert forward.speed_m_s == pytest.approx(0.01, rel=2e-3)
    assert forward.distance_m == pytest.approx(0.12, rel=1e-2)
    backwards = [Pose2D(p.t, p.x, p.y, yaw + math.pi) for p in poses]  # tail first
    assert trial_speed(backwards, t0, duration, period).speed_m_s == pytest.approx(-0.01,
                                                                                   rel=2e-3)
    short = trial_speed([p for p in poses if p.t < t0 + 5], t0, duration, period)
    assert short.speed_m_s is None and "before the end" in short.why
    assert trial_speed(poses[:1], t0, duration, period).speed_m_s is None


def test_yaw_from_quaternion() -> None:
    for yaw in (-3.0, -1.0, 0.0, 0.5, 2.0):
        assert yaw_from_quaternion(math.sin(yaw / 2), math.cos(yaw / 2)) == pytest.approx(yaw)
