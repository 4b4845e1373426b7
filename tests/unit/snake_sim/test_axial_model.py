"""The axial model's equations (snake_sim.axial_model) against independent oracles: finite
differences of its kinematics, the prb model's code at zero stretch, and the conservation laws."""

import numpy as np
import pytest

from snake_sim import axial_model as am
from snake_sim import fast_model, model
from snake_sim.params import RobotParams

SEGMENTS = (1, 3, 4)


def _random_state(segments: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A bent, stretched (up to +-3 mm a joint), moving chain, and its parameter array."""
    rng = np.random.default_rng(seed)
    par = am.pack_params(RobotParams().with_segments(segments))
    n = 3 * segments
    q = am.straight_state(segments, (0.01, -0.02), 0.3)
    q[2:2 + n] += rng.normal(0.0, 0.3, n)
    q[2 + n:] = rng.uniform(-3e-3, 3e-3, 2 * segments)
    v = rng.normal(0.0, 0.1, q.size)
    return q, v, par


@pytest.mark.parametrize("segments", SEGMENTS)
def test_jacobians_are_the_derivatives_of_the_positions(segments):
    q, v, par = _random_state(segments, 1)
    H = am.link_jacobians(q, par)
    eps = 1e-7
    for col in range(q.size):
        dq = np.zeros(q.size)
        dq[col] = eps
        numeric = (am.link_positions(q + dq, par) - am.link_positions(q - dq, par)) / (2 * eps)
        np.testing.assert_allclose(H[:, :, col], numeric, atol=1e-8)
    # a_i = (dH_i/dt) q_dot, by differentiating H along the motion
    dH = (am.link_jacobians(q + eps * v, par) - am.link_jacobians(q - eps * v, par)) / (2 * eps)
    np.testing.assert_allclose(am.velocity_product_accelerations(q, v, par),
                               np.einsum("ijk,k->ij", dH, v), atol=1e-8)


def test_chords_are_the_distance_between_the_chambers_tips():
    q, _, par = _random_state(1, 2)
    p = am.link_positions(q, par)
    a = b = c = 0.018
    th = q[2:5]
    t = np.stack([np.cos(th), np.sin(th)], axis=1)
    n = np.stack([-np.sin(th), np.cos(th)], axis=1)
    D, _ = am.chords(q, par, am.link_jacobians(q, par))
    for k, sigma in ((0, 1.0), (1, -1.0)):
        rear_tip = p[0] - a * t[0] + sigma * c * n[0]
        front_tip = p[2] + b * t[2] + sigma * c * n[2]
        np.testing.assert_allclose(D[k], front_tip - rear_tip, atol=1e-15)
    # the two stretches lengthen the chain between the end centroids one for one when straight
    straight = am.straight_state(1)
    straight[5:] = [1e-3, 2e-3]
    p = am.link_positions(straight, par)
    assert p[2, 0] - p[0, 0] == pytest.approx(4 * 0.018 + 3e-3, abs=1e-15)


def test_at_zero_stretch_it_is_the_prb_model():
    """The prb model's compiled code (an independent implementation) as the oracle: with the
    stretches and their rates at zero, M, Q and Dmp on the angles are the same numbers."""
    q, v, par = _random_state(3, 3)
    q[11:] = 0.0
    v[11:] = 0.0
    drive = np.random.default_rng(3).normal(0.0, 5.0, 6)
    M, Q, Dmp = am.mass_and_forces(q, v, drive, par, True, True)
    coef = model.lever_arms(0.018, 0.018)
    Mp, Qp, Dp = fast_model.mass_and_forces(q[:11], v[:11], drive,
                                            model.pack_params(RobotParams()), coef, True, True)
    np.testing.assert_allclose(M[:11, :11], Mp, atol=1e-15)
    np.testing.assert_allclose(Q[:11], Qp, atol=1e-12)
    np.testing.assert_allclose(Dmp[:11, :11], Dp, atol=1e-12)


@pytest.mark.parametrize("segments", SEGMENTS)
def test_mass_matrix_is_positive_definite_and_gives_the_kinetic_energy(segments):
    q, v, par = _random_state(segments, 4)
    H = am.link_jacobians(q, par)
    M = am.mass_matrix(par, H)
    assert np.linalg.eigvalsh(M).min() > 0
    link_v = np.einsum("ijk,k->ij", H, v)
    kinetic = 0.5 * 0.02 * (link_v ** 2).sum() + 0.5 * RobotParams().link_inertia * (
        v[2:2 + 3 * segments] ** 2).sum()
    assert 0.5 * v @ M @ v == pytest.approx(kinetic, rel=1e-12)


def test_equal_chambers_stretch_a_straight_segment_without_bending_it():
    """Both chambers of a segment pushing equally: the force along the chain's axis stretches
    both soft joints; no torque on any angle."""
    par = am.pack_params(RobotParams().with_segments(1))
    q = am.straight_state(1)
    Q, _ = am.generalized_forces(q, np.zeros(q.size), np.array([10.0, 10.0]), par,
                                 am.link_jacobians(q, par), False, False)
    np.testing.assert_allclose(Q[2:5], 0.0, atol=1e-12)
    np.testing.assert_allclose(Q[5:], 20.0, rtol=1e-12)
    # one chamber alone bends the segment as well
    Q1, _ = am.generalized_forces(q, np.zeros(q.size), np.array([10.0, 0.0]), par,
                                  am.link_jacobians(q, par), False, False)
    assert abs(Q1[2:5]).max() > 0.1 and Q1[5:] == pytest.approx([10.0, 10.0])
