"""Integration of the axial model (snake_sim.axial_model) by four-stage Rosenbrock-W steps, as
the prb model (snake_sim.integrator, whose stage and Cholesky helpers this module imports), but
of its ODE form, q'' = M(q)^-1 Q (the prb model's is the index-1 form), with another tableau by
default (ROS34PW3, `TABLEAU`), for a chain of any number of
segments: at fixed steps (`integrate`) or at steps a controller picks from the tableau's
embedded error estimate (`integrate_controlled`, the default's: the stretches' transients
after a valve switch need small steps, the motion between them does not).

What differs from snake_sim.integrator, and why: the axial springs are stiff (a stretch
oscillates at sqrt(k_axial / m_b) ~ 10^3 rad/s, faster than the 1 ms step can follow), so the
method's Jacobian approximation takes their slope -k_axial as well as the dissipative Dmp:
T = [[0, I], [M0^-1 Kq, M0^-1 Dmp]], Kq = -k_axial on every stretch. Each stage's system then
reduces to (M0 - gamma h Dmp + gamma^2 h^2 k_axial I_e) kv_i = h M0 M_i^-1 Q_i + h Dmp sv_i
+ h Kq sq_i + gamma h^2 Kq (v_i + sv_i), and kq_i = h (v_i + sv_i) + gamma h kv_i. The
drive's arrays are sized by the chain (2S chambers, S regulators):
- TANH: dp = [A, epsilon, T, psi_0 .. psi_{2S-1}]
- VALVES: dp = [t0, tau, tau_r, k_A (N/Pa), v_k (2S), w_k at t0 (2S), P*_s (S), P_s at t0 (S)]
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from snake_sim.axial_fast import WORK_ROWS, mass_and_forces_into
from snake_sim.axial_model import K_AX, SEGMENTS, n_coordinates
from snake_sim.fast_model import fast_tanh
from snake_sim.integrator import (
    NONE,
    TANH,
    VALVES,
    _backward,
    _cholesky,
    _forward,
    alive,
    borrowed,
    combine_stages,
    damping_product,
    stage_point,
    stage_position_increment,
)
from snake_sim.params import N_SEGMENTS
from snake_sim.tableaus import EMBEDDED, MAX_STAGES, ROS34PW3, Tableau

__all__ = ["NONE", "TABLEAU", "TANH", "VALVES", "chamber_state", "drive_forces", "integrate",
           "integrate_controlled"]

V_T0, V_TAU, V_TAU_R, V_KA, V_TARGET = 0, 1, 2, 3, 4
ROBOT_NQ = n_coordinates(N_SEGMENTS)  # the robot's three segments: 17 coordinates

#: The axial model's default method: ROS34PW3 (Rang & Angermann 2005, order 3 as a W-method,
#: A-stable), not the prb model's ROS34PW2: at a fixed 0.625 ms it is within 0.12 % of a tight
#: solve where ROS34PW2 at 0.5 ms was 0.42 % off (docs/simulator-accuracy.md, "Other
#: methods"), and it has an embedded row for the controller. A step takes it when its `tab` is
#: None, as compile-time constants (snake_sim.integrator).
TABLEAU = ROS34PW3
STAGES = len(TABLEAU.b)
ALPHA, GAMMA, B_WEIGHTS, C_NODES = TABLEAU.alpha, TABLEAU.gammas, TABLEAU.b, TABLEAU.c
GAMMA_DIAG = TABLEAU.gamma
#: b - b_hat of the default method: the stages' combination that estimates a step's error.
ERROR_WEIGHTS = TABLEAU.b - EMBEDDED["ROS34PW3"]
#: The step-size controller's safety factor, bounds on a step's growth and shrinking, and
#: its PI rule's exponents (0.7 / k and 0.4 / k for an error of order k = 3).
SAFETY, GROW_MAX, SHRINK_MAX = 0.9, 4.0, 0.2
PI_ALPHA, PI_BETA = 0.7 / 3.0, 0.4 / 3.0
#: A step within this fraction of the next sample or the piece's end is stretched to it.
STRETCH = 0.05


@njit(cache=True)
def chamber_state(t: float, dp: np.ndarray, segments: int) -> tuple[np.ndarray, np.ndarray]:
    """Chamber drives w_k (2S) and regulator pressures P_s (S, Pa) at time t >= t0: the
    first-order lags of docs/model.md, solved exactly."""
    na = 2 * segments
    ec = math.exp(-(t - dp[V_T0]) / dp[V_TAU])
    er = math.exp(-(t - dp[V_T0]) / dp[V_TAU_R])
    w = np.empty(na)
    P = np.empty(segments)
    for k in range(na):
        target = dp[V_TARGET + k]
        w[k] = target + (dp[V_TARGET + na + k] - target) * ec
    for s in range(segments):
        target = dp[V_TARGET + 2 * na + s]
        P[s] = target + (dp[V_TARGET + 2 * na + segments + s] - target) * er
    return w, P


@njit(cache=True)
def drive_forces_into(t: float, mode: int, dp: np.ndarray, segments: int,
                      F: np.ndarray) -> None:
    """Write the 2S chamber forces F_k = A_s w_k(t) (N, positive pushes the chord's tips apart)
    into F[:2S], without the arrays of `chamber_state` (four calls a step)."""
    na = 2 * segments
    if mode == TANH:
        for k in range(na):
            F[k] = dp[0] * fast_tanh(dp[1] * math.sin(2.0 * math.pi * t / dp[2] + dp[3 + k]))
    elif mode == VALVES:
        ec = math.exp(-(t - dp[V_T0]) / dp[V_TAU])
        er = math.exp(-(t - dp[V_T0]) / dp[V_TAU_R])
        for k in range(na):
            target = dp[V_TARGET + k]
            w = target + (dp[V_TARGET + na + k] - target) * ec
            s = V_TARGET + 2 * na + k // 2
            P = dp[s] + (dp[s + segments] - dp[s]) * er
            F[k] = dp[V_KA] * P * w
    else:
        F[:na] = 0.0


@njit(cache=True)
def drive_forces(t: float, mode: int, dp: np.ndarray, segments: int) -> np.ndarray:
    """The 2S chamber forces F_k = A_s w_k(t) (N, positive pushes the chord's tips apart)."""
    F = np.empty(2 * segments)
    drive_forces_into(t, mode, dp, segments, F)
    return F


@njit(inline="always")
def _k_row(nq: int) -> int:
    """The first row of the stages' k_i in a step's buffer (`step_buffer`): kq_i at this row
    + i, kv_i at this row + MAX_STAGES + i (after W, Dmp, M_i and the Schur complement)."""
    return 4 * nq


@njit(cache=True)
def step_buffer(nq: int) -> np.ndarray:
    """Scratch for `rosenbrock_w_step`, allocated once per `integrate` call, not per step."""
    return np.empty((_k_row(nq) + 2 * MAX_STAGES + 8 + WORK_ROWS, nq))


@njit(inline="always", error_model="numpy")
def _accelerations(M: np.ndarray, Q: np.ndarray, S: np.ndarray, nq: int) -> None:
    """Q := M^-1 Q by the Schur complement of M's base block M_bb = m N I (2 x 2), as
    snake_sim.integrator does for the prb model: with B = M[:2, 2:] the rest solves
    (D - B^T B / (m N)) x_r = Q_r - B^T Q_b / (m N), an (nq - 2) square system, and
    x_b = (Q_b - B x_r) / (m N). M[0, 0] is m N exactly (axial_fast: every link moves with
    the base), so no 2 x 2 solve either."""
    inv_mn = 1.0 / M[0, 0]
    nr = nq - 2
    for r in range(nr):
        b0r, b1r = M[0, 2 + r] * inv_mn, M[1, 2 + r] * inv_mn
        for col in range(r + 1):
            S[r, col] = M[2 + r, 2 + col] - (b0r * M[0, 2 + col] + b1r * M[1, 2 + col])
    qx, qy = Q[0] * inv_mn, Q[1] * inv_mn
    x = Q[2:]
    for r in range(nr):
        x[r] -= M[0, 2 + r] * qx + M[1, 2 + r] * qy
    _cholesky(S, nr)
    _forward(S, x, nr)
    _backward(S, x, nr)
    bx, by = 0.0, 0.0
    for r in range(nr):
        bx += M[0, 2 + r] * x[r]
        by += M[1, 2 + r] * x[r]
    Q[0] = qx - bx * inv_mn
    Q[1] = qy - by * inv_mn


@njit(inline="always", error_model="numpy")
def _factor(LW: np.ndarray, nq: int) -> None:
    """`_cholesky` of W, with the robot's size as a constant where it is the robot (fixed
    loop bounds for the compiler, as snake_sim.integrator has them)."""
    if nq == ROBOT_NQ:
        _cholesky(LW, ROBOT_NQ)
    else:
        _cholesky(LW, nq)


@njit(inline="always", error_model="numpy")
def _solve(LW: np.ndarray, x: np.ndarray, nq: int) -> None:
    """x := W^-1 x by the factor of `_factor`, the robot's size a constant likewise."""
    if nq == ROBOT_NQ:
        _forward(LW, x, ROBOT_NQ)
        _backward(LW, x, ROBOT_NQ)
    else:
        _forward(LW, x, nq)
        _backward(LW, x, nq)


@njit(inline="always", error_model="numpy")
def _stage_accelerations(M: np.ndarray, Q: np.ndarray, S: np.ndarray, nq: int) -> None:
    """`_accelerations`, the robot's size a constant likewise."""
    if nq == ROBOT_NQ:
        _accelerations(M, Q, S, ROBOT_NQ)
    else:
        _accelerations(M, Q, S, nq)


@njit(cache=True, error_model="numpy")
def rosenbrock_w_step(q: np.ndarray, v: np.ndarray, t: float, h: float, mode: int,
                      dp: np.ndarray, par: np.ndarray, friction_on: bool,
                      buf: np.ndarray, tab: Tableau | None) -> None:
    """Advance (q, v) in place from t to t + h by one step of the method `tab` (None: the
    default, `TABLEAU`; module docstring).

    As in snake_sim.integrator: M0 = W + gamma h Dmp - gamma^2 h^2 k_axial I_e, so stage i's
    kv_i = h a_i + h W^-1 [Dmp (gamma h a_i + sv_i) - k_axial I_e (gamma^2 h^2 a_i + sq_i
    + gamma h (v_i + sv_i))]: one product with Dmp a stage and no M0 after W is formed;
    a_i = M_i^-1 Q_i by the Schur complement of M_i's base block (`_accelerations`). The stage
    sums and the step's result are integrator.py's own pieces."""
    segs = int(par[SEGMENTS])
    nq = q.shape[0]
    first_e = nq - 2 * segs
    if tab is None:  # numba prunes the branch not taken: the default's are constants
        alpha, gammas, b, c, gamma, stages = ALPHA, GAMMA, B_WEIGHTS, C_NODES, GAMMA_DIAG, STAGES
    else:
        alpha, gammas, b, c, gamma, stages = tab.alpha, tab.gammas, tab.b, tab.c, tab.gamma, \
            tab.b.shape[0]
    kax = par[K_AX]
    gh = gamma * h
    # every array of the step in `buf`: W, Dmp, M_i, Schur complement; k_i; Q, stage point,
    # sums, drive, a product; the model's scratch
    LW, Dmp, Ms, S = buf[:nq], buf[nq:2 * nq], buf[2 * nq:3 * nq], buf[3 * nq:4 * nq]
    row = _k_row(nq)
    kq, kv = buf[row:row + stages], buf[row + MAX_STAGES:row + MAX_STAGES + stages]
    row += 2 * MAX_STAGES
    Q, qs, vs, sq, sv, F = buf[row], buf[row + 1], buf[row + 2], buf[row + 3], buf[row + 4], \
        buf[row + 5]
    y, u = buf[row + 6], buf[row + 7]
    work = buf[row + 8:]
    drive_forces_into(t, mode, dp, segs, F)
    mass_and_forces_into(q, v, F, par, friction_on, True, LW, Q, Dmp, work)
    for r in range(nq):
        for col in range(nq):
            LW[r, col] -= gh * Dmp[r, col]
    for col in range(first_e, nq):
        LW[col, col] += gh * gh * kax
    _factor(LW, nq)
    for i in range(stages):
        stage_point(alpha, gammas, i, q, v, kq, kv, qs, vs, sv, nq)
        for col in range(first_e, nq):  # sq_i, needed on the stretches only
            sq[col] = 0.0
            for j in range(i):
                sq[col] += gammas[i, j] * kq[j, col]
        kvi = kv[i]
        if i == 0:  # a_1 = M0^-1 Q_1, sv_1 = sq_1 = 0: kv_1 = W^-1 h (Q_1 - k gamma h v_e)
            for n in range(nq):
                kvi[n] = h * Q[n]
            for col in range(first_e, nq):
                kvi[col] -= kax * gh * h * v[col]
            _solve(LW, kvi, nq)
        else:
            drive_forces_into(t + c[i] * h, mode, dp, segs, F)
            mass_and_forces_into(qs, vs, F, par, friction_on, False, Ms, Q, Dmp, work)
            _stage_accelerations(Ms, Q, S, nq)  # Q := M_i^-1 Q_i
            damping_product(gh, Q, sv, Dmp, y, u, nq)
            for col in range(first_e, nq):  # the axial springs' part of T
                u[col] -= kax * (gh * gh * Q[col] + sq[col] + gh * (vs[col] + sv[col]))
            _solve(LW, u, nq)
            for n in range(nq):
                kvi[n] = h * (Q[n] + u[n])
        stage_position_increment(h, gh, vs, sv, kvi, kq[i], nq)
    combine_stages(b, stages, q, v, kq, kv, nq)


@njit(cache=True)
def integrate(q: np.ndarray, v: np.ndarray, t0: float, h: float, n_steps: int, mode: int,
              dp: np.ndarray, par: np.ndarray, friction_on: bool, sample_every: int,
              out_q: np.ndarray, out_v: np.ndarray, tab: Tableau | None) -> int:
    """Take n_steps steps of h from t0 by the method `tab` (None: `TABLEAU`), updating (q, v)
    in place; every
    `sample_every` steps the state goes to the next row of out_q / out_v (as
    snake_sim.integrator.integrate). Returns the rows written."""
    buf = step_buffer(q.shape[0])
    # the steps on `borrowed` arrays, as integrator.integrate's (no reference counting)
    qb, vb, dpb, parb, bufb = borrowed(q), borrowed(v), borrowed(dp), borrowed(par), \
        borrowed(buf)
    out_qb, out_vb = borrowed(out_q), borrowed(out_v)
    rows = 0
    for n in range(n_steps):
        rosenbrock_w_step(qb, vb, t0 + n * h, h, mode, dpb, parb, friction_on, bufb, tab)
        if sample_every > 0 and (n + 1) % sample_every == 0 and rows < out_qb.shape[0]:
            out_qb[rows, :] = qb
            out_vb[rows, :] = vb
            rows += 1
    alive(buf)
    return rows


@njit(cache=True)
def error_norm(buf: np.ndarray, nq: int, weights: np.ndarray) -> float:
    """The last step's error estimate sum_i (b_i - b_hat_i) k_i (the default method's), each
    coordinate's and velocity's times its weight (1 / its absolute tolerance: weights[:nq] the
    coordinates', weights[nq:] the velocities'), as a root mean square: at most 1 accepts the
    step. Reads the stages `rosenbrock_w_step` left in `buf`."""
    row = _k_row(nq)
    total = 0.0
    for n in range(nq):
        eq, ev = 0.0, 0.0
        for i in range(STAGES):
            eq += ERROR_WEIGHTS[i] * buf[row + i, n]
            ev += ERROR_WEIGHTS[i] * buf[row + MAX_STAGES + i, n]
        total += (eq * weights[n]) ** 2 + (ev * weights[nq + n]) ** 2
    return math.sqrt(total / (2 * nq))


@njit(cache=True)
def integrate_controlled(q: np.ndarray, v: np.ndarray, t0: float, duration: float,
                         h_max: float, interval: float, mode: int, dp: np.ndarray,
                         par: np.ndarray, friction_on: bool, weights: np.ndarray,
                         out_q: np.ndarray, out_v: np.ndarray, ctrl: np.ndarray) -> None:
    """Advance (q, v) from t0 by `duration` in steps of the default method whose size a
    controller picks from the embedded error estimate (`error_norm` at most 1), up to h_max.
    Steps land exactly on t0 + k interval (k = 1, 2, ..: the rows of out_q / out_v, as many as
    they hold; interval 0: none) and on the end.

    ctrl carries the controller from call to call: [the step to try next, the last accepted
    step's error, steps accepted, steps rejected]. The step size follows Gustafsson's PI rule
    (Hairer & Wanner II, IV.8), which rejects fewer steps than the plain rule where stability
    limits the step. Deterministic: the same calls give the same numbers, bit for bit."""
    nq = q.shape[0]
    buf_own = step_buffer(nq)
    q0_own, v0_own = np.empty(nq), np.empty(nq)
    # the steps on `borrowed` arrays, as integrator.integrate's (no reference counting); the
    # arrays made here live until `alive`, the arguments until the call returns
    buf, q0, v0 = borrowed(buf_own), borrowed(q0_own), borrowed(v0_own)
    q, v, dp, par = borrowed(q), borrowed(v), borrowed(dp), borrowed(par)
    weights, out_q, out_v = borrowed(weights), borrowed(out_q), borrowed(out_v)
    t_end = t0 + duration
    rows = out_q.shape[0] if interval > 0.0 else 0
    row = 0
    t = t0
    h = min(ctrl[0], h_max)
    err_old = ctrl[1]
    while t_end - t > 1e-12 * max(1.0, abs(t_end)):
        sampling = row < rows
        target = min(t0 + (row + 1) * interval, t_end) if sampling else t_end
        step = h
        landing = t + step * (1.0 + STRETCH) >= target
        if landing:
            step = target - t
        q0[:] = q
        v0[:] = v
        rosenbrock_w_step(q, v, t, step, mode, dp, par, friction_on, buf, None)
        err = max(error_norm(buf, nq, weights), 1e-10)
        if err <= 1.0:
            ctrl[2] += 1
            factor = SAFETY * err ** (-PI_ALPHA) * err_old ** PI_BETA
            proposal = step * min(GROW_MAX, max(SHRINK_MAX, factor))
            if landing and step < h:  # cut short to land: the step tried before still holds
                proposal = max(proposal, h)
            h = min(proposal, h_max)
            err_old = err
            if landing:
                t = target
                if sampling:
                    out_q[row, :] = q
                    out_v[row, :] = v
                    row += 1
            else:
                t += step
        else:
            ctrl[3] += 1
            q[:] = q0
            v[:] = v0
            h = step * max(SHRINK_MAX, SAFETY * err ** (-1.0 / 3.0))
    ctrl[0] = h
    ctrl[1] = err_old
    alive(buf_own, q0_own, v0_own)
