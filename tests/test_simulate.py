"""Whole runs: the paper's comparison, the drives' directions, the integrator's accuracy."""

import numpy as np
import pytest

from snake_sim.simulate import run_tanh
from snake_sim.sweep import DEFAULT_AMPLITUDES, sweep


@pytest.fixture(scope="module")
def default_sweep():
    points = sweep(directions=("forward", "reverse-friction", "reverse-signals"), jobs=2)
    return {(p.direction, p.amplitude_N): p.speed_m_s for p in points}


def test_sweep_covers_the_default_amplitudes(default_sweep):
    assert DEFAULT_AMPLITUDES == (5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0)
    assert len(default_sweep) == 3 * len(DEFAULT_AMPLITUDES)


@pytest.mark.parametrize("amplitude", DEFAULT_AMPLITUDES)
def test_forward_friction_beats_reverse_friction_head_first(default_sweep, amplitude):
    assert default_sweep[("forward", amplitude)] > default_sweep[("reverse-friction", amplitude)]


@pytest.mark.parametrize("amplitude", DEFAULT_AMPLITUDES)
def test_reverse_signals_differ_from_forward(default_sweep, amplitude):
    forward = default_sweep[("forward", amplitude)]
    assert abs(forward - default_sweep[("reverse-signals", amplitude)]) > 1e-4


def test_sweep_matches_single_runs(default_sweep):
    assert default_sweep[("forward", 20.0)] == run_tanh(20.0, 20.0).speed_m_s


def test_default_step_is_within_one_percent_of_a_four_times_finer_one():
    coarse = run_tanh(20.0, 20.0, dt=1e-3).speed_m_s
    fine = run_tanh(20.0, 20.0, dt=2.5e-4).speed_m_s
    assert abs(coarse - fine) < 0.01 * abs(fine)


def test_trajectory_starts_straight_at_rest_and_is_sampled_at_100_hz():
    r = run_tanh(20.0, 1.0)
    assert r.t.shape == (101,) and np.allclose(np.diff(r.t), 0.01)
    np.testing.assert_array_equal(r.q[0], np.zeros(11))
    np.testing.assert_allclose(r.com[0], [0.144, 0.0])
    poses = r.link_poses
    assert poses.shape == (101, 9, 3)
    np.testing.assert_allclose(poses[:, :, :2].mean(axis=1), r.com)
    np.testing.assert_allclose(np.diff(poses[:, :, 2], axis=1), r.joint_angles)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"direction": "sideways"}, "direction = 'sideways'"),
    ({"duration": -1.0}, "duration = -1.0 s"),
    ({"dt": 0.003}, "dt = 0.003 s"),
])
def test_bad_run_arguments_are_refused(kwargs, match):
    args = {"amplitude": 20.0, "duration": 6.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        run_tanh(**args)
