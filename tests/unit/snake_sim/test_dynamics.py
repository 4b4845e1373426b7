"""Physics the integrated model must respect: momentum, energy, friction's direction."""

import math

import numpy as np
import pytest

from snake_msgs_py.waveform import actuator_phases
from snake_sim import model
from snake_sim.params import RobotParams
from snake_sim.snake import TanhSnake, ValveSnake


def bent_start() -> np.ndarray:
    q = model.straight_state(p1=(0.1, -0.2), heading=0.3)
    q[2:] += np.cumsum([0.0, 0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 0.3, -0.1])
    return q


def max_momentum_ratio(dt: float, seconds: float = 3.0) -> float:
    """Largest |momentum| of a driven, frictionless robot, relative to its links' momenta."""
    snake = TanhSnake(20.0, actuator_phases(33.0), friction=False, dt=dt)
    worst, scale = 0.0, 0.0
    for _ in range(int(seconds / 0.01)):
        snake.advance(0.01)
        worst = max(worst, *map(abs, snake.momenta()))
        scale = max(scale, snake.params.m_b * float(np.abs(snake.link_velocities()).max()))
    return worst / scale


@pytest.mark.parametrize("seed", range(4))
def test_the_equations_conserve_momentum_without_friction(seed):
    """d/dt of linear and angular momentum is zero at any state, for any drive.

    Springs, dampers and actuators are internal: sum_i m p_ddot_i = 0 and likewise for the
    angular momentum, with q_ddot = M^-1 Q and dH/dt by finite differences.
    """
    rng = np.random.default_rng(seed)
    q = np.concatenate([rng.normal(0, 0.1, 2), rng.normal(0.3, 0.6, 9)])
    v = rng.normal(0, 0.5, 11)
    par = model.pack_params(RobotParams())
    coef = model.lever_arms(0.018, 0.018)
    H = model.link_jacobians(q, par, coef)
    Q, _ = model.generalized_forces(q, v, rng.normal(0, 10, 6), par, coef, H, False, False)
    acc = np.linalg.solve(model.mass_matrix(par, H), Q)
    h = 1e-6
    Hdot = (model.link_jacobians(q + h * v, par, coef)
            - model.link_jacobians(q - h * v, par, coef)) / (2 * h)
    p_ddot = np.einsum("ijk,k->ij", H, acc) + np.einsum("ijk,k->ij", Hdot, v)
    p = model.link_positions(q, par)
    scale = 0.02 * np.abs(p_ddot).sum()
    dP = 0.02 * p_ddot.sum(axis=0)
    dL = 0.02 * np.sum(p[:, 0] * p_ddot[:, 1] - p[:, 1] * p_ddot[:, 0]) \
        + par[model.J_B] * acc[2:].sum()
    assert scale > 1.0
    assert np.abs(dP).max() < 1e-12 * scale
    assert abs(dL) < 1e-12 * scale


def test_integrated_momentum_stays_near_zero_and_converges():
    """The integrator keeps momentum only to its accuracy: small, and smaller as dt shrinks."""
    coarse, fine = max_momentum_ratio(2e-4), max_momentum_ratio(1e-4)
    assert fine < 0.01
    assert coarse / fine > 1.5


def test_friction_off_the_robot_does_not_travel():
    snake = TanhSnake(20.0, actuator_phases(33.0), friction=False, dt=1e-4)
    start = snake.com()
    snake.advance(4.0)
    assert np.linalg.norm(snake.com() - start) < 1e-3  # friction on, this is ~4 cm


def test_energy_never_increases_without_drive_and_friction():
    snake = TanhSnake(0.0, actuator_phases(33.0), friction=False, q0=bent_start())
    energies = [snake.energy()]
    for _ in range(3000):
        snake.advance(0.001)
        energies.append(snake.energy())
    e = np.array(energies)
    assert e[0] > 0.1
    assert np.all(np.diff(e) <= 1e-12 * e[0])
    assert e[-1] < 1e-3 * e[0]  # and the dampers take it out


def test_a_pushed_robot_slides_to_rest():
    snake = TanhSnake(0.0, actuator_phases(33.0))
    snake.v[0] = 0.2  # 20 cm/s along +x, every link
    snake.advance(1.0)
    assert np.abs(snake.v).max() < 1e-3
    # Each link, straight and sliding along its axis, obeys m dv/dt = -mu_tf m g - eta_t v: the
    # stopping distance is (m/eta)(v0 - (mu m g/eta) ln(1 + eta v0/(mu m g))) = 6.646 mm with
    # Table 1 (m = 0.02 kg, mu_tf = 0.3, eta_t = 0.01 N*s/m); mu_tb = 0.5 would give 4.02 mm.
    # The smooth sign (v_s = 1 mm/s) adds well under a micrometre.
    m, mu, eta, g, v0 = 0.02, 0.3, 0.01, 9.81, 0.2
    coulomb = mu * m * g
    expected = m / eta * (v0 - coulomb / eta * math.log(1 + eta * v0 / coulomb))
    assert snake.com()[0] - 0.144 == pytest.approx(expected, rel=0.01)


def test_peristalsis_moves_nothing_in_this_model():
    """Both chambers of every segment pressurized together cancel (no axial freedom)."""
    snake = ValveSnake()
    start = snake.com()
    for k in range(8):
        state = k % 2
        snake.command((state,) * 6, (5.5e5,) * 3)
        snake.advance(1.0)
    assert np.linalg.norm(snake.com() - start) < 1e-6
    assert np.abs(snake.joint_angles()).max() < 1e-6
