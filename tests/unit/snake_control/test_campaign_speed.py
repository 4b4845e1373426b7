"""snake_control.campaign.speed: a trial's speed from its poses, by the model's metric."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snake_control.campaign.speed import (
    MAX_GAP_PERIODS,
    Pose2D,
    trial_speed,
    yaw_from_quaternion,
)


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


def test_a_long_tracker_loss_mid_trial_gives_no_speed() -> None:
    """A gap of poses up to a quarter period is interpolated; a longer one (the tracker lost the
    robot) leaves the trial without a speed, saying where, so the operator is asked."""
    period, t0, duration = 2.0, 100.0, 12.0
    poses = [Pose2D(float(t), 0.01 * (t - t0), 0.002 * math.sin(2 * math.pi * (t - t0) / period),
                    0.0) for t in np.arange(t0 - 1.5, t0 + duration + 1.5, 0.02)]
    limit = MAX_GAP_PERIODS * period

    def without(a: float, b: float) -> list[Pose2D]:
        return [p for p in poses if not t0 + a < p.t < t0 + b]

    short = trial_speed(without(6.0, 6.0 + limit - 0.03), t0, duration, period)
    assert short.speed_m_s == pytest.approx(0.01, rel=2e-3), short.why
    for a in (6.0, -0.1, duration - limit):  # mid-trial, over the start, up to the end
        long = trial_speed(without(a, a + limit + 0.05), t0, duration, period)
        assert long.speed_m_s is None, a
        assert "no pose for" in long.why and f"allowed is a gap up to {MAX_GAP_PERIODS:g}" \
            in long.why, long.why
    # a gap wholly before the start or after the end is not the trial's
    assert trial_speed(without(-1.4, -0.1), t0, duration, period).speed_m_s is not None
    assert trial_speed(without(duration + 0.1, duration + 1.4), t0, duration,
                       period).speed_m_s is not None


def test_yaw_from_quaternion() -> None:
    for yaw in (-3.0, -1.0, 0.0, 0.5, 2.0):
        assert yaw_from_quaternion(math.sin(yaw / 2), math.cos(yaw / 2)) == pytest.approx(yaw)
