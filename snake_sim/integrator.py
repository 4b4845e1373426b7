"""Fixed-step integration of the model: the four-stage Rosenbrock-W method ROS34PW2.

Why this scheme: joints 3 and 6 carry a damper of 1000 N*m*s/rad on links of inertia ~1e-5
kg*m^2, and the smooth-sign friction has a slope of m g mu / v_s ~ 100 N*s/m on 0.02 kg, so an
explicit method would need steps of nanoseconds. A Rosenbrock-W method treats the dissipative
terms implicitly through one matrix per step, W = M - gamma h Dmp (Dmp = dQ/dq_dot), solves
only linear systems, and keeps its order for any approximation of the Jacobian, so the soft
joint springs and the velocity-product terms can stay explicit. ROS34PW2 (Rang & Angermann,
BIT 45, 2005) is of order 3 as a W-method, L-stable and stiffly accurate. It replaced the
two-stage, order-2 Rosenbrock-W method of Verwer et al. (SIAM J. Sci. Comput. 1999) because at
the same 1 ms step it is within 0.25 % of a tight-tolerance solve where the two-stage method
was 1.9 % off; an error-controlled step did not pay for itself (the measurements are
in docs/simulator-accuracy.md). Each step costs four evaluations of the model (by
`fast_model.mass_and_forces_into`), one of Dmp and four 11 x 11 Cholesky factorizations (W and
the mass matrices of stages 2 to 4).

The drive enters as six actuator forces A_s w_k(t), evaluated by `drive_forces_into` from a small
array `dp` whose meaning depends on `mode`:
- TANH: dp = [A, epsilon, T, cos psi_0 .. cos psi_5, sin psi_0 .. sin psi_5] (the paper's
  eq. 13, from `tanh_drive_params`: sin(2 pi t / T + psi_k) by the angle sum, one sine
  and one cosine a call instead of six sines)
- VALVES: dp = [t0, tau, tau_r, k_A (N/Pa), v_0..v_5, w_0..w_5, P*_0..P*_2, P_0..P_2]
  chamber drive w_k and regulator pressure P_s follow their targets v_k, P*_s (held constant
  from t0) with first-order lags, solved exactly. The targets change only between calls (the
  gait's switching times, or a new command), so every step sees a smooth right-hand side.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from snake_sim.fast_model import WORK_ROWS, fast_tanh, mass_and_forces_into, mass_coefficients
from snake_sim.model import NQ, A, B, lever_arms
from snake_sim.params import N_ACTUATORS, N_SEGMENTS

# ROS34PW2: W k_i = h f(t + c_i h, y + sum_j ALPHA_ij k_j) + h T sum_j GAMMA_ij k_j,
# W = I - GAMMA_DIAG h T, y_new = y + sum_i B_i k_i (Rang & Angermann 2005, table 4).
GAMMA_DIAG = 0.435866521508459
STAGES = 4
ALPHA = np.array([[0.0, 0.0, 0.0],
                  [0.87173304301691801, 0.0, 0.0],
                  [0.84457060015369423, -0.11299064236484185, 0.0],
                  [0.0, 0.0, 1.0]])
GAMMA = np.array([[0.0, 0.0, 0.0],
                  [-0.87173304301691801, 0.0, 0.0],
                  [-0.90338057013044082, 0.054180672388095326, 0.0],
                  [0.24212380706095346, -1.2232505839045147, 0.54526025533510214]])
B_WEIGHTS = np.array([0.24212380706095346, -1.2232505839045147, 1.5452602553351020,
                      0.435866521508459])
C_NODES = np.array([0.0, 0.87173304301691801, 0.73157995778885238, 1.0])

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


def tanh_drive_params(amplitude: float, epsilon: float, period: float,
                      phases: Sequence[float] | np.ndarray) -> np.ndarray:
    """dp of the TANH mode: F_k = A tanh(epsilon sin(2 pi t / T + psi_k))."""
    psi = np.asarray(phases, dtype=float)
    if psi.shape != (N_ACTUATORS,):
        raise ValueError(f"phases has shape {psi.shape}; exactly {N_ACTUATORS} values allowed")
    return np.concatenate([[amplitude, epsilon, period], np.cos(psi), np.sin(psi)])


@njit(cache=True)
def drive_forces_into(t: float, mode: int, dp: np.ndarray, F: np.ndarray) -> None:
    """Write the six actuator forces F_k = A_s w_k(t) (N, positive pushes the tips apart)."""
    if mode == TANH:
        wt = 2.0 * math.pi * t / dp[2]
        c, s = math.cos(wt), math.sin(wt)
        for k in range(N_ACTUATORS):
            F[k] = dp[0] * fast_tanh(dp[1] * (s * dp[3 + k] + c * dp[3 + N_ACTUATORS + k]))
    elif mode == VALVES:  # chamber_state, without its arrays (four calls a step)
        dt = t - dp[V_T0]
        ec = math.exp(-dt / dp[V_TAU])
        er = math.exp(-dt / dp[V_TAU_R])
        for k in range(N_ACTUATORS):
            w = dp[V_TARGET + k] + (dp[V_W0 + k] - dp[V_TARGET + k]) * ec
            s = k // 2
            P = dp[V_PSET + s] + (dp[V_P0 + s] - dp[V_PSET + s]) * er
            F[k] = dp[V_KA] * P * w
    else:
        F[:] = 0.0


@njit(cache=True)
def drive_forces(t: float, mode: int, dp: np.ndarray) -> np.ndarray:
    """The six actuator forces F_k = A_s w_k(t) in newtons (positive pushes the tips apart)."""
    F = np.empty(N_ACTUATORS)
    drive_forces_into(t, mode, dp, F)
    return F


@njit(cache=True, error_model="numpy")
def cholesky_in_place(A: np.ndarray) -> None:
    """Overwrite the lower triangle of a symmetric positive definite A with L, L L^T = A, but
    with 1 / L_jj on the diagonal.

    In place and with reciprocals because the integrator factorizes four matrices a step and
    solves with them seven times: no allocation, multiplications instead of divisions.
    """
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        inv = 1.0 / math.sqrt(s)
        A[j, j] = inv
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s * inv


@njit(cache=True, error_model="numpy")
def cholesky_solve_in_place(L: np.ndarray, x: np.ndarray) -> None:
    """Overwrite x (the right-hand side) with the solution of (L L^T) x = rhs, L from
    `cholesky_in_place`."""
    n = x.shape[0]
    for i in range(n):
        s = x[i]
        for j in range(i):
            s -= L[i, j] * x[j]
        x[i] = s * L[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, n):
            s -= L[j, i] * x[j]
        x[i] = s * L[i, i]


#: Rows of the scratch array a step works in (`step_buffer`).
BUFFER_ROWS = 4 * NQ + 2 * STAGES + 5 + WORK_ROWS


@njit(cache=True)
def step_buffer() -> np.ndarray:
    """Scratch for `rosenbrock_w_step`, allocated once per `integrate` call, not per step."""
    return np.empty((BUFFER_ROWS, NQ))


@njit(cache=True, error_model="numpy")
def rosenbrock_w_step(q: np.ndarray, v: np.ndarray, t: float, h: float, mode: int,
                      dp: np.ndarray, par: np.ndarray, coef: np.ndarray, K: np.ndarray,
                      C2: np.ndarray, friction_on: bool, buf: np.ndarray) -> None:
    """Advance (q, v) in place from t to t + h by one ROS34PW2 step.

    With y = (q, q_dot) and the Jacobian approximated by T = [[0, I], [0, M0^-1 Dmp]] (M0, Dmp
    at the step's start), each stage's 22 x 22 system reduces to one 11 x 11 system:
    (M0 - gamma h Dmp) kv_i = h M0 M_i^-1 Q_i + h Dmp sv_i, kq_i = h (v_i + sv_i) + gamma h kv_i,
    with sv_i = sum_j GAMMA_ij kv_j and (q_i, v_i, M_i, Q_i) at the stage's point.
    """
    gh = GAMMA_DIAG * h
    # every array of the step in `buf`: M0, Dmp, M_i, W; k_i; Q, stage point, sums, drive
    M0, Dmp, Ms, LW = buf[:NQ], buf[NQ:2 * NQ], buf[2 * NQ:3 * NQ], buf[3 * NQ:4 * NQ]
    row = 4 * NQ
    kq, kv = buf[row:row + STAGES], buf[row + STAGES:row + 2 * STAGES]
    row += 2 * STAGES
    Q, qs, vs, sv, F = buf[row], buf[row + 1], buf[row + 2], buf[row + 3], buf[row + 4]
    work = buf[row + 5:]
    drive_forces_into(t, mode, dp, F)
    mass_and_forces_into(q, v, F, par, coef, K, C2, friction_on, True, M0, Q, Dmp, work)
    for r in range(NQ):
        for col in range(NQ):
            LW[r, col] = M0[r, col] - gh * Dmp[r, col]
    cholesky_in_place(LW)
    for i in range(STAGES):
        for n in range(NQ):
            qs[n] = q[n]
            vs[n] = v[n]
            sv[n] = 0.0
            for j in range(i):
                qs[n] += ALPHA[i, j] * kq[j, n]
                vs[n] += ALPHA[i, j] * kv[j, n]
                sv[n] += GAMMA[i, j] * kv[j, n]
        kvi = kv[i]
        if i == 0:
            for n in range(NQ):
                kvi[n] = h * Q[n]
        else:
            drive_forces_into(t + C_NODES[i] * h, mode, dp, F)
            mass_and_forces_into(qs, vs, F, par, coef, K, C2, friction_on, False, Ms, Q, Dmp,
                                 work)
            cholesky_in_place(Ms)
            cholesky_solve_in_place(Ms, Q)  # Q := M_i^-1 Q_i
            for n in range(NQ):
                s = 0.0
                for j in range(NQ):
                    s += M0[n, j] * Q[j] + Dmp[n, j] * sv[j]
                kvi[n] = h * s
        cholesky_solve_in_place(LW, kvi)
        for n in range(NQ):
            kq[i, n] = h * (vs[n] + sv[n]) + gh * kvi[n]
    for i in range(STAGES):
        for n in range(NQ):
            q[n] += B_WEIGHTS[i] * kq[i, n]
            v[n] += B_WEIGHTS[i] * kv[i, n]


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
    K, C2 = mass_coefficients(coef)
    buf = step_buffer()
    rows = 0
    for n in range(n_steps):
        rosenbrock_w_step(q, v, t0 + n * h, h, mode, dp, par, coef, K, C2, friction_on, buf)
        if sample_every > 0 and (n + 1) % sample_every == 0 and rows < out_q.shape[0]:
            out_q[rows, :] = q
            out_v[rows, :] = v
            rows += 1
    return rows
