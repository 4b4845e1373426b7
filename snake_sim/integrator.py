"""Fixed-step integration of the model: a two-stage Rosenbrock-W method (ROS2).

Why this scheme: joints 3 and 6 carry a damper of 1000 N*m*s/rad on links of inertia ~1e-5
kg*m^2, and the smooth-sign friction has a slope of m g mu / v_s ~ 100 N*s/m on 0.02 kg, so an
explicit method would need steps of nanoseconds. ROS2 (Verwer et al., SIAM J. Sci. Comput.
1999) treats the dissipative terms implicitly through W = M - gamma h dQ/dq_dot, is L-stable
with gamma = 1 + 1/sqrt(2), and keeps order 2 for any approximation of the Jacobian, so the
soft joint springs and the centripetal terms can stay explicit. Each step costs two force
evaluations and two 11 x 11 Cholesky factorizations; measured accuracy is in the README.

The drive enters as six actuator forces A_s w_k(t), evaluated by `drive_forces` from a small
array `dp` whose meaning depends on `mode`:
- TANH: dp = [A, epsilon, T, psi_0 .. psi_5]  (the paper's eq. 13)
- VALVES: dp = [t0, tau, tau_r, k_A (N/Pa), v_0..v_5, w_0..w_5, P*_0..P*_2, P_0..P_2]
  chamber drive w_k and regulator pressure P_s follow their targets v_k, P*_s (held constant
  from t0) with first-order lags, solved exactly.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from snake_sim.model import (
    NQ,
    A,
    B,
    generalized_forces,
    lever_arms,
    link_jacobians,
    mass_matrix,
)
from snake_sim.params import N_ACTUATORS, N_SEGMENTS

GAMMA = 1.0 + 1.0 / math.sqrt(2.0)

TANH = 0
VALVES = 1
NONE = 2

# Layout of dp in VALVES mode.
V_T0, V_TAU, V_TAU_R, V_KA = 0, 1, 2, 3
V_TARGET = 4
V_W0 = V_TARGET + N_ACTUATORS
V_PSET = V_W0 + N_ACTUATORS
V_P0 = V_PSET + N_SEGMENTS
N_VALVE_DP = V_P0 + N_SEGMENTS


@njit(cache=True)
def chamber_state(t: float, dp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Chamber drives w_k (6) and regulator pressures P_s (3, Pa) at time t >= t0."""
    dt = t - dp[V_T0]
    ec = math.exp(-dt / dp[V_TAU])
    er = math.exp(-dt / dp[V_TAU_R])
    w = np.empty(N_ACTUATORS)
    P = np.empty(N_SEGMENTS)
    for k in range(N_ACTUATORS):
        target = dp[V_TARGET + k]
        w[k] = target + (dp[V_W0 + k] - target) * ec
    for s in range(N_SEGMENTS):
        target = dp[V_PSET + s]
        P[s] = target + (dp[V_P0 + s] - target) * er
    return w, P


@njit(cache=True)
def drive_forces(t: float, mode: int, dp: np.ndarray) -> np.ndarray:
    """The six actuator forces F_k = A_s w_k(t) in newtons (positive pushes the tips apart)."""
    F = np.zeros(N_ACTUATORS)
    if mode == TANH:
        for k in range(N_ACTUATORS):
            F[k] = dp[0] * math.tanh(dp[1] * math.sin(2.0 * math.pi * t / dp[2] + dp[3 + k]))
    elif mode == VALVES:
        w, P = chamber_state(t, dp)
        for k in range(N_ACTUATORS):
            F[k] = dp[V_KA] * P[k // 2] * w[k]
    return F


@njit(cache=True)
def cholesky_solve(L: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve (L L^T) x = rhs for x, L from `cholesky`."""
    n = rhs.shape[0]
    y = np.empty(n)
    for i in range(n):
        s = rhs[i]
        for j in range(i):
            s -= L[i, j] * y[j]
        y[i] = s / L[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        s = y[i]
        for j in range(i + 1, n):
            s -= L[j, i] * x[j]
        x[i] = s / L[i, i]
    return x


@njit(cache=True)
def cholesky(A: np.ndarray) -> np.ndarray:
    """Lower-triangular L with L L^T = A, for a symmetric positive definite A."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    return L


@njit(cache=True)
def ros2_step(q: np.ndarray, v: np.ndarray, t: float, h: float, mode: int, dp: np.ndarray,
              par: np.ndarray, coef: np.ndarray, friction_on: bool) -> None:
    """Advance (q, v) in place from t to t + h.

    With y = (q, v) and the Jacobian approximated by [[0, I], [0, M^-1 Dmp]], each stage's
    22 x 22 system reduces to one 11 x 11 system with W = M - gamma h Dmp.
    """
    gh = GAMMA * h
    H = link_jacobians(q, par, coef)
    M = mass_matrix(par, H)
    Q, Dmp = generalized_forces(q, v, drive_forces(t, mode, dp), par, coef, H, friction_on,
                                True)
    LW = cholesky(M - gh * Dmp)
    kv1 = cholesky_solve(LW, Q)
    kq1 = v + gh * kv1
    q2 = q + h * kq1
    v2 = v + h * kv1
    H2 = link_jacobians(q2, par, coef)
    M2 = mass_matrix(par, H2)
    Q2, _ = generalized_forces(q2, v2, drive_forces(t + h, mode, dp), par, coef, H2,
                               friction_on, False)
    acc2 = cholesky_solve(cholesky(M2), Q2)
    kv2 = cholesky_solve(LW, M @ (acc2 - 2.0 * kv1))
    kq2 = (v2 - 2.0 * kq1) + gh * kv2
    for i in range(NQ):
        q[i] += h * (1.5 * kq1[i] + 0.5 * kq2[i])
        v[i] += h * (1.5 * kv1[i] + 0.5 * kv2[i])


@njit(cache=True)
def integrate(q: np.ndarray, v: np.ndarray, t0: float, h: float, n_steps: int, mode: int,
              dp: np.ndarray, par: np.ndarray, friction_on: bool, sample_every: int,
              out_q: np.ndarray, out_v: np.ndarray) -> int:
    """Take n_steps steps of h from t0, updating (q, v) in place.

    Every `sample_every` steps the state is written to the next row of out_q / out_v (which
    must have n_steps // sample_every rows, or zero rows to record nothing). Returns the rows
    written.
    """
    coef = lever_arms(par[A], par[B])
    rows = 0
    for n in range(n_steps):
        ros2_step(q, v, t0 + n * h, h, mode, dp, par, coef, friction_on)
        if sample_every > 0 and (n + 1) % sample_every == 0 and rows < out_q.shape[0]:
            out_q[rows, :] = q
            out_v[rows, :] = v
            rows += 1
    return rows
