"""The tableaux of snake_sim.tableaus: their orders, checked by convergence, and their use.

A W-method keeps its order for any approximation T of the Jacobian; the test takes the exact
Jacobian, T = 0 and a perturbed one on a forced, damped pendulum (non-autonomous, as the
snake's drive is, with T blind to the time: the integrators do not use df/dt). The Rosenbrock
methods need the exact Jacobian, time included: their order shows on the autonomous form.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from snake_sim.params import RobotParams
from snake_sim.simulate import run_tanh
from snake_sim.tableaus import EMBEDDED, TABLEAUS, W_METHODS, Tableau, tableau

ORDER = {name: 3 for name in TABLEAUS} | {"ROSW6S4OS": 4}
Fun = Callable[[float, np.ndarray], np.ndarray]


def w_step(tab: Tableau, f: Fun, jac: Fun, t: float, y: np.ndarray, h: float) -> np.ndarray:
    """One step of the method as the integrators take it (no df/dt term)."""
    T = jac(t, y)
    W = np.eye(len(y)) - tab.gamma * h * T
    k = np.zeros((len(tab.b), len(y)))
    for i in range(len(tab.b)):
        rhs = h * f(t + tab.c[i] * h, y + tab.alpha[i, :i] @ k[:i])
        k[i] = np.linalg.solve(W, rhs + h * T @ (tab.gammas[i, :i] @ k[:i]))
    return np.asarray(y + tab.b @ k)


def solve(tab: Tableau, f: Fun, jac: Fun, y0: list[float], h: float, t_end: float = 2.0):
    y = np.array(y0, dtype=float)
    for n in range(round(t_end / h)):
        y = w_step(tab, f, jac, n * h, y, h)
    return y


def pendulum(t: float, y: np.ndarray) -> np.ndarray:
    return np.array([y[1], -np.sin(y[0]) - 0.3 * y[1] + 0.5 * np.cos(2.0 * t)])


def pendulum_jacobian(t: float, y: np.ndarray) -> np.ndarray:
    return np.array([[0.0, 1.0], [-np.cos(y[0]), -0.3]])


def autonomous(t: float, y: np.ndarray) -> np.ndarray:
    return np.append(pendulum(y[2], y[:2]), 1.0)


def autonomous_jacobian(t: float, y: np.ndarray) -> np.ndarray:
    J = np.zeros((3, 3))
    J[:2, :2] = pendulum_jacobian(y[2], y[:2])
    J[1, 2] = -np.sin(2.0 * y[2])
    return J


PERTURBATION = np.random.default_rng(0).normal(size=(2, 2))
JACOBIANS: dict[str, Fun] = {
    "exact": pendulum_jacobian,
    "zero": lambda t, y: np.zeros((2, 2)),
    "perturbed": lambda t, y: pendulum_jacobian(t, y) + PERTURBATION,
}


def slopes(tab: Tableau, f: Fun, jac: Fun, y0: list[float]) -> list[float]:
    ref = solve(TABLEAUS["ROSW6S4OS"], f, autonomous_jacobian if len(y0) == 3 else
                pendulum_jacobian, y0, 1 / 2000)
    err = [np.linalg.norm(solve(tab, f, jac, y0, h) - ref) for h in (0.04, 0.02, 0.01)]
    return [float(np.log2(err[i] / err[i + 1])) for i in range(2)]


@pytest.mark.parametrize("name", W_METHODS)
@pytest.mark.parametrize("jacobian", JACOBIANS)
def test_a_w_method_keeps_its_order_for_any_jacobian(name, jacobian):
    for s in slopes(TABLEAUS[name], pendulum, JACOBIANS[jacobian], [1.0, 0.0]):
        assert ORDER[name] - 0.15 < s < ORDER[name] + 0.5


@pytest.mark.parametrize("name", sorted(set(TABLEAUS) - set(W_METHODS)))
def test_a_rosenbrock_method_has_its_order_with_the_exact_jacobian_only(name):
    for s in slopes(TABLEAUS[name], autonomous, autonomous_jacobian, [1.0, 0.0, 0.0]):
        assert ORDER[name] - 0.15 < s < ORDER[name] + 0.5
    # blind to the time, as the integrators are: first order
    assert max(slopes(TABLEAUS[name], pendulum, pendulum_jacobian, [1.0, 0.0])) < 1.5


@pytest.mark.parametrize("name", TABLEAUS)
def test_the_nodes_are_the_row_sums(name):
    tab = TABLEAUS[name]
    assert tab.alpha.shape == tab.gammas.shape == (len(tab.b), len(tab.b))
    np.testing.assert_allclose(tab.c, tab.alpha.sum(axis=1), atol=1e-14)
    assert np.all(np.triu(tab.alpha) == 0.0) and np.all(np.triu(tab.gammas) == 0.0)


def test_an_unknown_name_is_refused_with_the_allowed_ones():
    with pytest.raises(ValueError, match="ROS34PW2"):
        tableau("RK4")
    with pytest.raises(ValueError, match="ROS34PRw"):
        run_tanh(20.0, 0.1, tableau="nope")


@pytest.mark.slow
def test_naming_the_default_changes_nothing_and_another_method_changes_little():
    """Each model's default (prb ROS34PW2, axial ROS34PW3) named or not: the same bits."""
    default = run_tanh(20.0, 1.0)
    np.testing.assert_array_equal(run_tanh(20.0, 1.0, tableau="ROS34PW2").q, default.q)
    other = run_tanh(20.0, 1.0, tableau="ROS34PRw").q
    assert 0.0 < np.abs(other - default.q).max() < 1e-3
    axial = RobotParams(model="axial")
    a = run_tanh(20.0, 0.5, params=axial)
    np.testing.assert_array_equal(run_tanh(20.0, 0.5, params=axial, tableau="ROS34PW3").q, a.q)
    fixed = run_tanh(20.0, 0.5, params=axial, dt=6.25e-4).q
    assert np.abs(run_tanh(20.0, 0.5, params=axial, dt=6.25e-4, tableau="ROSW6S4OS").q
                  - fixed).max() > 0.0
    with pytest.raises(ValueError, match="fixed step"):  # the controller's estimate is ROS34PW3's
        run_tanh(20.0, 0.5, params=axial, tableau="ROSW6S4OS")


def test_the_embedded_row_is_a_method_of_order_two():
    """ROS34PW3's b_hat (the controller's error estimate) as a W-method of its own: order 2
    for any Jacobian, so b - b_hat estimates the step's error to order 3."""
    base = TABLEAUS["ROS34PW3"]
    embedded = base._replace(b=EMBEDDED["ROS34PW3"])
    for jacobian in JACOBIANS.values():
        for s in slopes(embedded, pendulum, jacobian, [1.0, 0.0]):
            assert 2 - 0.15 < s < 2 + 0.5
