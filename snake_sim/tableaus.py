"""Rosenbrock-W tableaux that the integrators (snake_sim.integrator, snake_sim.axial_integrator)
can take, by name.

A tableau gives the method W k_i = h f(t + c_i h, y + sum_j alpha_ij k_j) + h T sum_j
gamma_ij k_j, W = I - gamma h T, y_new = y + sum_i b_i k_i, with T an approximation of the
Jacobian. Only W-methods keep their order for any T; the integrators' T leaves out the
position slope of most forces and the drive's time derivative (docs/simulator-accuracy.md), so
the Rosenbrock methods here (exact-Jacobian order conditions only) are kept for comparison.
The coefficients are the published ones (sources below); `tests/unit/snake_sim/test_tableaus.py`
checks their orders by convergence on test problems.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Tableau(NamedTuple):
    """One method's coefficients: gamma (the diagonal), alpha and gammas (s x s, strictly lower
    triangular), b and c (s). A NamedTuple, so that compiled code takes it as an argument."""

    gamma: float
    alpha: np.ndarray
    gammas: np.ndarray
    b: np.ndarray
    c: np.ndarray


#: The most stages a tableau may have (the integrators' scratch is sized by it).
MAX_STAGES = 6


def _tableau(gamma: float, alpha: list[list[float]], gammas: list[list[float]],
             b: list[float]) -> Tableau:
    """A Tableau from alpha and gamma_ij (lower triangles, the diagonal of gammas ignored);
    c is alpha's row sums, as the methods' derivations take it."""
    a = np.tril(np.array(alpha, dtype=float), -1)
    g = np.tril(np.array(gammas, dtype=float), -1)
    return Tableau(float(gamma), a, g, np.array(b, dtype=float), a.sum(axis=1))


def _from_transformed(gamma: float, a: list[list[float]], C: list[list[float]],
                      m: list[float]) -> Tableau:
    """A Tableau from the transformed form of Hairer & Wanner (II, sec. IV.7: u_i = sum_j
    Gamma_ij k_j, a = alpha Gamma^-1, C = diag(1/gamma) - Gamma^-1, m = b^T Gamma^-1), in which
    some methods are published."""
    s = len(m)
    a_full, c_full = np.zeros((s, s)), np.zeros((s, s))
    a_full[:, :s - 1] = a
    c_full[:, :s - 1] = C
    inv_gamma = np.eye(s) / gamma - np.tril(c_full, -1)
    big_gamma = np.linalg.inv(inv_gamma)
    alpha = np.tril(a_full, -1) @ big_gamma
    return _tableau(gamma, alpha.tolist(), big_gamma.tolist(),
                    (np.array(m) @ big_gamma).tolist())


# Rang & Angermann, BIT 45 (2005) 761-787, table 4: order 3 as a W-method, L-stable, stiffly
# accurate. The integrators' default.
ROS34PW2 = Tableau(
    0.435866521508459,
    np.array([[0.0, 0.0, 0.0, 0.0],
              [0.87173304301691801, 0.0, 0.0, 0.0],
              [0.84457060015369423, -0.11299064236484185, 0.0, 0.0],
              [0.0, 0.0, 1.0, 0.0]]),
    np.array([[0.0, 0.0, 0.0, 0.0],
              [-0.87173304301691801, 0.0, 0.0, 0.0],
              [-0.90338057013044082, 0.054180672388095326, 0.0, 0.0],
              [0.24212380706095346, -1.2232505839045147, 0.54526025533510214, 0.0]]),
    np.array([0.24212380706095346, -1.2232505839045147, 1.5452602553351020,
              0.435866521508459]),
    np.array([0.0, 0.87173304301691801, 0.73157995778885238, 1.0]))

# Rang & Angermann 2005, tables 2 and 3: order 3 as W-methods, L-stable, not stiffly accurate.
ROS34PW1A = _tableau(
    0.4358665215084590,
    [[0, 0, 0, 0], [2.218787467653286, 0, 0, 0], [0, 0, 0, 0],
     [1.208587690772214, 7.511610241919324e-2, 0.5, 0]],
    [[0, 0, 0, 0], [-2.218787467653286, 0, 0, 0],
     [-9.461966143940745e-2, -7.913526735718213e-3, 0, 0],
     [-1.870323744195384, -9.624340112825115e-2, 2.726301276675511e-1, 0]],
    [3.285609536316354e-1, -5.785609536316354e-1, 0.25, 1.0])
ROS34PW1B = _tableau(
    0.4358665215084590,
    [[0, 0, 0, 0], [2.218787467653286, 0, 0, 0], [2.218787467653286, 0, 0, 0],
     [1.453923375357884, 0, 0.1, 0]],
    [[0, 0, 0, 0], [-2.218787467653286, 0, 0, 0],
     [-2.848610224639349, -5.267530183845237e-2, 0, 0],
     [-1.128167857898393, -1.677546870499461e-1, 5.452602553351021e-2, 0]],
    [5.495647928937977e-1, -5.507258170857301e-1, 0.25, 7.511610241919324e-1])
# Rang & Angermann 2005, table 5: order 3 as a W-method, 4 with the exact Jacobian; A-stable
# only (R(inf) = 0.63).
ROS34PW3 = _tableau(
    1.0685790213016289,
    [[0, 0, 0, 0], [2.5155456020628817, 0, 0, 0], [5.0777280103144085e-1, 0.75, 0, 0],
     [1.3959081404277204e-1, -3.3111001065419338e-1, 8.2040559712714178e-1, 0]],
    [[0, 0, 0, 0], [-2.5155456020628817, 0, 0, 0],
     [-8.7991339217106512e-1, -9.6014187766190695e-1, 0, 0],
     [-4.1731389379448741e-1, 4.1091047035857703e-1, -1.3558873204765276, 0]],
    [2.2047681286931747e-1, 2.7828278331185935e-3, 7.1844787635140066e-3,
     7.6955588053404989e-1])
# Rang, J. Comput. Appl. Math. 286 (2015) 128-144: order 3 as a W-method, stiffly accurate,
# built to keep its order on the Prothero-Robinson problem (against order reduction).
ROS34PRW = _tableau(
    0.43586652150845900,
    [[0, 0, 0, 0], [8.7173304301691801e-01, 0, 0, 0],
     [1.4722022879435914e+00, -3.1840250568090289e-01, 0, 0],
     [8.1505192016694938e-01, 0.5, -3.1505192016694938e-01, 0]],
    [[0, 0, 0, 0], [-8.7173304301691801e-01, 0, 0, 0],
     [-1.2855347382089872e+00, 5.0507005541550687e-01, 0, 0],
     [-4.8201449182864348e-01, 2.1793326075422950e-01, -1.7178529043404503e-01, 0]],
    [3.3303742833830591e-01, 7.1793326075422947e-01, -4.8683721060099439e-01,
     4.3586652150845900e-01])
# Rang, "The Prothero and Robinson example: convergence studies for Runge-Kutta and
# Rosenbrock-Wanner methods", TU Braunschweig (2014), doi:10.24355/dbbs.084-201408121139-0:
# order 3 Rosenbrock methods (the exact Jacobian), stiffly accurate, Prothero-Robinson order
# 2 (ROS3PRL) and 3 (ROS3PRL2).
ROS3PRL = _tableau(
    0.435866521508459,
    [[0, 0, 0, 0], [0.5, 0, 0, 0], [0.5, 0.5, 0, 0], [0.5, 0.5, 0, 0]],
    [[0, 0, 0, 0], [-0.5, 0, 0, 0], [-7.91564804204642e-01, 3.52442167927514e-01, 0, 0],
     [-4.97889699145187e-01, 3.86075154415805e-01, -3.24051976779077e-01, 0]],
    [2.11030085481324e-03, 8.86075154415805e-01, -3.24051976779077e-01,
     4.35866521508459e-01])
ROS3PRL2 = _tableau(
    0.435866521508459,
    [[0, 0, 0, 0], [1.30759956452538e+00, 0, 0, 0], [0.5, 0.5, 0, 0], [0.5, 0.5, 0, 0]],
    [[0, 0, 0, 0], [-1.30759956452538e+00, 0, 0, 0],
     [-7.09885758609722e-01, -5.59967359602778e-01, 0, 0],
     [-1.55508568075521e-01, -9.53885165751122e-01, 6.73527212318184e-01, 0]],
    [3.44491431924479e-01, -4.53885165751122e-01, 6.73527212318184e-01,
     4.35866521508459e-01])
# Rahunanthan & Stanescu, "High-order W-methods", J. Comput. Appl. Math. 233 (2010)
# 1798-1811: six stages, order 4 as a W-method (published in the transformed form).
ROSW6S4OS = _from_transformed(
    0.25,
    [[0, 0, 0, 0, 0],
     [0.5812383407115008, 0, 0, 0, 0],
     [0.9039624413714670, 1.8615191555345010, 0, 0, 0],
     [2.0765797196750000, 0.1884255381414796, 1.8701589674910320, 0, 0],
     [4.4355506384843120, 5.4571817986101890, 4.6163507880689300, 3.1181119524023610, 0],
     [10.791701698483260, -10.05691522584131, 14.995644854284190, 5.2743399543909430,
      1.4297308712611900]],
    [[0, 0, 0, 0, 0],
     [-2.661294105131369, 0, 0, 0, 0],
     [-3.128450202373838, 0.0, 0, 0, 0],
     [-6.920335474535658, -1.202675288266817, -9.733561811413620, 0, 0],
     [-28.09530629102695, 20.371262954793770, -41.04375275302869, -19.66373175620895, 0],
     [9.7998186780974000, 11.935792886603180, 3.6738749290132010, 14.807828541095500,
      0.8318583998690680]],
    [6.4562170746532350, -4.853141317768053, 9.7653183340692600, 2.0810841772787230,
     0.6603936866352417, 0.6000000000000000])

#: Embedded weights b_hat of the tableaux that publish them: an order-2 solution from the same
#: stages, so sum_i (b_i - b_hat_i) k_i estimates a step's local error for a step-size
#: controller (snake_sim.axial_integrator.integrate_controlled). ROS34PW3's: Rang & Angermann
#: 2005, table 5.
EMBEDDED: dict[str, np.ndarray] = {
    "ROS34PW3": np.array([3.1300297285209688e-01, -2.8946895245112692e-01,
                          9.7646597959903003e-01, 0.0]),
}

#: Every tableau by name, and whether it is a W-method (keeps its order with any T).
TABLEAUS: dict[str, Tableau] = {
    "ROS34PW2": ROS34PW2, "ROS34PW1a": ROS34PW1A, "ROS34PW1b": ROS34PW1B,
    "ROS34PW3": ROS34PW3, "ROS34PRw": ROS34PRW, "ROS3PRL": ROS3PRL, "ROS3PRL2": ROS3PRL2,
    "ROSW6S4OS": ROSW6S4OS,
}
W_METHODS = ("ROS34PW2", "ROS34PW1a", "ROS34PW1b", "ROS34PW3", "ROS34PRw", "ROSW6S4OS")


def tableau(name: str) -> Tableau:
    """The tableau of that name; a clear error for any other."""
    try:
        return TABLEAUS[name]
    except KeyError:
        raise ValueError(f"tableau {name!r}: allowed are {', '.join(TABLEAUS)}") from None
