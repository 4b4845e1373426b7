"""Every Jacobian of the model against central finite differences of its kinematics."""

import numpy as np
import pytest

from snake_sim import model
from snake_sim.params import RobotParams

PAR = model.pack_params(RobotParams())
COEF = model.lever_arms(0.018, 0.018)
EPS = 1e-6


def random_state(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = np.concatenate([rng.normal(0, 0.1, 2), rng.normal(0.3, 0.6, 9)])
    return q, rng.normal(0, 0.5, 11)


def central_difference(f, q: np.ndarray) -> np.ndarray:
    """d f / d q, f returning any array; result has shape f(q).shape + (11,)."""
    cols = []
    for j in range(q.size):
        dq = np.zeros_like(q)
        dq[j] = EPS
        cols.append((f(q + dq) - f(q - dq)) / (2 * EPS))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("seed", range(5))
def test_link_jacobians_match_finite_differences(seed):
    q, _ = random_state(seed)
    numeric = central_difference(lambda x: model.link_positions(x, PAR), q)
    np.testing.assert_allclose(model.link_jacobians(q, PAR, COEF), numeric, atol=1e-8)


def test_links_are_joined_end_to_end():
    q, _ = random_state(7)
    p = model.link_positions(q, PAR)
    th = q[2:]
    front = p[:-1] + 0.018 * np.column_stack([np.cos(th[:-1]), np.sin(th[:-1])])
    rear = p[1:] - 0.018 * np.column_stack([np.cos(th[1:]), np.sin(th[1:])])
    np.testing.assert_allclose(front, rear, atol=1e-15)


@pytest.mark.parametrize("seed", range(3))
def test_joint_jacobian_matches_finite_differences(seed):
    q, _ = random_state(seed)
    numeric = central_difference(model.joint_angles, q)
    np.testing.assert_allclose(model.joint_jacobian(), numeric, atol=1e-8)


@pytest.mark.parametrize("seed", range(5))
def test_chord_jacobians_match_finite_differences(seed):
    q, _ = random_state(seed)

    def chord(x):
        return model.chords(x, PAR, model.link_jacobians(x, PAR, COEF))[0]

    _, S = model.chords(q, PAR, model.link_jacobians(q, PAR, COEF))
    np.testing.assert_allclose(S, central_difference(chord, q), atol=1e-8)


def test_chord_tips_sit_on_the_segment_ends():
    """Straight robot: chords are the segment length long, offset by +-c to left and right."""
    q = model.straight_state(heading=0.5)
    D, _ = model.chords(q, PAR, model.link_jacobians(q, PAR, COEF))
    np.testing.assert_allclose(np.linalg.norm(D, axis=1), 3 * 0.036, rtol=1e-12)
    bent = q.copy()
    bent[2 + 1:] += 0.4  # joint 1 (inside the tail segment) bends left
    D, _ = model.chords(bent, PAR, model.link_jacobians(bent, PAR, COEF))
    assert np.linalg.norm(D[0]) < np.linalg.norm(D[1])  # left chord of the tail shortens


@pytest.mark.parametrize("seed", range(3))
def test_mass_matrix_gives_the_kinetic_energy(seed):
    q, v = random_state(seed)
    H = model.link_jacobians(q, PAR, COEF)
    p = RobotParams()
    direct = 0.5 * sum(p.m_b * np.sum((H[i] @ v) ** 2) + p.link_inertia * v[2 + i] ** 2
                       for i in range(9))
    assert model.kinetic_energy(v, model.mass_matrix(PAR, H)) == pytest.approx(direct,
                                                                               rel=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_centripetal_terms_are_the_derivative_of_the_jacobians(seed):
    """With every force off, Q = -sum_i m H_i^T (dH_i/dt q_dot); dH/dt by finite differences."""
    q, v = random_state(seed)
    par = model.pack_params(RobotParams(c_k=(0,) * 6, k_w=(0,) * 8, zeta_w=(0,) * 8))
    H = model.link_jacobians(q, par, COEF)
    Q, _ = model.generalized_forces(q, v, np.zeros(6), par, COEF, H, False, False)
    h = 1e-6
    Hdot = (model.link_jacobians(q + h * v, par, COEF)
            - model.link_jacobians(q - h * v, par, COEF)) / (2 * h)
    expected = -sum(0.02 * H[i].T @ (Hdot[i] @ v) for i in range(9))
    np.testing.assert_allclose(Q, expected, atol=1e-8)


@pytest.mark.parametrize("friction", [True, False])
def test_damping_matrix_is_the_velocity_derivative_of_the_forces(friction):
    q, v = random_state(3)
    v *= 0.01  # slow enough that the smooth sign is not saturated everywhere
    par = model.pack_params(RobotParams(k_w=(0,) * 8))
    H = model.link_jacobians(q, par, COEF)
    drive = np.linspace(-5, 5, 6)
    _, Dmp = model.generalized_forces(q, v, drive, par, COEF, H, friction, True)

    def forces(x):
        return model.generalized_forces(q, x, drive, par, COEF, H, friction, False)[0]

    # the centripetal terms are left explicit on purpose: take their derivative out
    inertial_only = model.pack_params(RobotParams(k_w=(0,) * 8, c_k=(0,) * 6, zeta_w=(0,) * 8))

    def centripetal(x):
        return model.generalized_forces(q, x, drive * 0, inertial_only, COEF, H, False, False)[0]

    numeric = central_difference(forces, v) - central_difference(centripetal, v)
    np.testing.assert_allclose(Dmp, numeric, rtol=1e-5, atol=1e-5)
    assert np.all(np.linalg.eigvalsh(Dmp) <= 1e-9)


def test_friction_is_anisotropic_along_the_body():
    """A straight robot sliding head first feels mu_tf, tail first mu_tb, sideways mu_n."""
    p = RobotParams()
    q = model.straight_state()
    H = model.link_jacobians(q, PAR, COEF)
    weight = 9 * p.m_b * p.g
    for velocity, index, mu, eta in [((0.5, 0), 0, p.mu_tf, p.eta_t),
                                     ((-0.5, 0), 0, -p.mu_tb, p.eta_t),
                                     ((0, 0.5), 1, p.mu_n, p.eta_n)]:
        v = np.zeros(11)
        v[:2] = velocity
        Q, _ = model.generalized_forces(q, v, np.zeros(6), PAR, COEF, H, True, False)
        speed = velocity[index]
        assert Q[index] == pytest.approx(-weight * mu - 9 * eta * speed, rel=1e-9)
