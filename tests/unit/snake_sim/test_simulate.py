"""Whole runs: the paper's comparison, the drives' directions, the integrator's accuracy."""

import numpy as np
import pytest

from snake_sim.params import RobotParams
from snake_sim.simulate import run_tanh
from snake_sim.sweep import DEFAULT_AMPLITUDES, sweep

SWEPT = ("forward", "reverse-friction", "reverse-signals")
#: The physical experiments' pressures (paper section 3.3), as forces of this model (k_A).
EXPERIMENT_FORCES_N = (RobotParams().k_A * 0.40, RobotParams().k_A * 0.65)


@pytest.fixture(scope="module")
def default_sweep():
    points = sweep(directions=SWEPT, jobs=2)
    return {(p.direction, p.amplitude_N): p.speed_m_s for p in points}


def test_sweep_covers_the_default_amplitudes(default_sweep):
    # one point per direction and amplitude, every one a finite speed
    assert set(default_sweep) == {(d, a) for d in SWEPT for a in DEFAULT_AMPLITUDES}
    assert all(np.isfinite(v) for v in default_sweep.values())
    # increasing amplitudes that span the forces of the physical experiments
    assert list(DEFAULT_AMPLITUDES) == sorted(set(DEFAULT_AMPLITUDES))
    low, high = EXPERIMENT_FORCES_N
    assert DEFAULT_AMPLITUDES[0] <= low and DEFAULT_AMPLITUDES[-1] >= high


@pytest.mark.parametrize("amplitude", DEFAULT_AMPLITUDES)
def test_forward_friction_beats_reverse_friction_head_first(default_sweep, amplitude):
    assert default_sweep[("forward", amplitude)] > default_sweep[("reverse-friction", amplitude)]


@pytest.mark.parametrize("amplitude", [a for a in DEFAULT_AMPLITUDES
                                       if EXPERIMENT_FORCES_N[0] <= a <= EXPERIMENT_FORCES_N[1]])
def test_reverse_signals_are_slower_than_forward_at_the_experiments_forces(default_sweep,
                                                                           amplitude):
    """The physical robot's reverse undulation (head and tail signals swapped) is slower than
    its forward one (paper section 3.3), here at the forces its pressures give. Outside that
    range the model is not asked: at 5-15 N the forward gait hardly moves."""
    assert default_sweep[("reverse-signals", amplitude)] < default_sweep[("forward", amplitude)]
    # the scales still favour head first: faster than with them swapped
    assert default_sweep[("reverse-signals", amplitude)] > \
        default_sweep[("reverse-friction", amplitude)]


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
    # straight at the start: centroids every 2 x 18 mm along x
    straight = np.column_stack([0.036 * np.arange(9), np.zeros(9)])
    np.testing.assert_allclose(poses[0, :, :2], straight, atol=1e-12)
    # the chain stays closed: consecutive centroids b t_i + a t_(i+1) apart (a = b = 18 mm), so
    # 2 x 18 mm x cos(half the joint angle) at every sample
    gaps = np.linalg.norm(np.diff(poses[:, :, :2], axis=1), axis=2)
    np.testing.assert_allclose(gaps, 0.036 * np.cos(r.joint_angles / 2), rtol=1e-9)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"direction": "sideways"}, "direction = 'sideways'"),
    ({"duration": -1.0}, "duration = -1.0 s"),
    ({"dt": 0.003}, "dt = 0.003 s"),
])
def test_bad_run_arguments_are_refused(kwargs, match):
    args = {"amplitude": 20.0, "duration": 6.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        run_tanh(**args)
