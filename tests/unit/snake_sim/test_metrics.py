"""The undulation speed on trajectories whose answer is known."""

import math

import numpy as np
import pytest

from snake_sim.metrics import MetricError, measurement_window, undulation_speed

T = 2.0


def wiggling_trajectory(speed: float, heading: float, duration: float = 20.0):
    """Centre of mass moving at `speed` along `heading`, with a lateral wiggle of period T and a
    body axis that swings +-0.3 rad about the heading; tail and head 0.3 m apart."""
    t = np.arange(0, duration + 1e-9, 0.01)
    along = np.array([math.cos(heading), math.sin(heading)])
    left = np.array([-along[1], along[0]])
    com = np.outer(speed * t, along) + np.outer(0.01 * np.sin(2 * np.pi * t / T), left)
    swing = heading + 0.3 * np.sin(2 * np.pi * t / T)
    axis = np.column_stack([np.cos(swing), np.sin(swing)])
    return t, com, com - 0.15 * axis, com + 0.15 * axis


@pytest.mark.parametrize("speed", [0.012, -0.007])
@pytest.mark.parametrize("heading", [0.0, 2.1])
def test_constant_speed_is_recovered_with_its_sign(speed, heading):
    t, com, tail, head = wiggling_trajectory(speed, heading)
    assert undulation_speed(t, com, tail, head, T) == pytest.approx(speed, rel=1e-6)


def test_window_skips_two_periods_and_keeps_whole_periods():
    t = np.arange(0, 11.0 + 1e-9, 0.01)  # 11 s: warm-up 4 s, then 3 whole periods, 1 s left
    i0, i1 = measurement_window(t, T)
    assert t[i0] == pytest.approx(4.0)
    assert t[i1] == pytest.approx(10.0)


def test_motion_during_warm_up_does_not_count():
    t, com, tail, head = wiggling_trajectory(0.01, 0.0)
    jumped = com + np.where((t > 1.0)[:, None], [0.5, 0.0], [0.0, 0.0])  # a jump at 1 s
    assert undulation_speed(t, jumped, tail, head, T) == pytest.approx(0.01, rel=1e-6)


def test_too_short_a_run_is_refused_with_the_needed_length():
    t, com, tail, head = wiggling_trajectory(0.01, 0.0, duration=5.0)
    with pytest.raises(MetricError, match="at least 6 s"):
        undulation_speed(t, com, tail, head, T)
