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
in docs/simulator-accuracy.md). Each step costs four evaluations of the model (stage 1 with M
and Dmp by `fast_model.mass_and_forces_into`, stages 2 to 4 the forces alone by
`fast_model.forces_into`), one 11 x 11 Cholesky factorization (W) and three 9 x 9 ones (the
stages' accelerations by the Schur complement of the mass matrix's base block).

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
from collections.abc import Callable, Sequence
from typing import Any, cast

import numpy as np
from numba import njit
from numba.core import types
from numba.extending import intrinsic

from snake_sim.fast_model import (
    WORK_ROWS,
    fast_tanh,
    forces_into,
    mass_and_forces_into,
    mass_coefficients,
    schur_coefficients,
    schur_matrix_into,
)
from snake_sim.model import M_B, NQ, A, B, lever_arms
from snake_sim.params import N_ACTUATORS, N_LINKS, N_SEGMENTS
from snake_sim.tableaus import MAX_STAGES, ROS34PW2, Tableau

# The method: W k_i = h f(t + c_i h, y + sum_j alpha_ij k_j) + h T sum_j gamma_ij k_j,
# W = I - gamma h T, y_new = y + sum_i b_i k_i. A step takes a tableau of snake_sim.tableaus
# (`tab`), or None for the default, ROS34PW2, whose coefficients are then these module
# constants: numba compiles them into the code (an argument's coefficients cost 2.5 % more
# instructions a step, callgrind).
TABLEAU = ROS34PW2
GAMMA_DIAG = TABLEAU.gamma
STAGES = len(TABLEAU.b)
ALPHA, GAMMA, B_WEIGHTS, C_NODES = TABLEAU.alpha, TABLEAU.gammas, TABLEAU.b, TABLEAU.c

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


@njit(inline="always", error_model="numpy")
def _cholesky(A: np.ndarray, n: int) -> None:
    """`cholesky_in_place` of the leading n x n block; inlined, so that a caller's constant n
    gives the compiler fixed loop bounds. (By columns, as `_forward` is, it was slower: its
    updates go through memory, where these sums stay in registers.)
    """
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


@njit(inline="always", error_model="numpy")
def _forward(L: np.ndarray, x: np.ndarray, n: int) -> None:
    """x := L^-1 x (L from `_cholesky`, its reciprocal diagonal), leading n x n block.

    By columns: each final x_j updates every later x_i, in the same order as the textbook sums
    by rows, but the updates of different x_i are independent, so the processor overlaps them
    instead of waiting on one long sum at a time (a third faster here).
    """
    for j in range(n):
        x[j] *= L[j, j]
        xj = x[j]
        for i in range(j + 1, n):
            x[i] -= L[i, j] * xj


@njit(inline="always", error_model="numpy")
def _backward(L: np.ndarray, x: np.ndarray, n: int) -> None:
    """x := L^-T x (L from `_cholesky`, its reciprocal diagonal), leading n x n block; by rows
    of L, each final x_i updating every x_k, k < i, independently."""
    for i in range(n - 1, -1, -1):
        x[i] *= L[i, i]
        xi = x[i]
        for k in range(i):
            x[k] -= L[i, k] * xi


@njit(cache=True, error_model="numpy")
def cholesky_in_place(A: np.ndarray) -> None:
    """Overwrite the lower triangle of a symmetric positive definite A with L, L L^T = A, but
    with 1 / L_jj on the diagonal.

    In place and with reciprocals because the integrator factorizes four matrices a step and
    solves with them seven times: no allocation, multiplications instead of divisions.
    """
    _cholesky(A, A.shape[0])


@njit(cache=True, error_model="numpy")
def cholesky_solve_in_place(L: np.ndarray, x: np.ndarray) -> None:
    """Overwrite x (the right-hand side) with the solution of (L L^T) x = rhs, L from
    `cholesky_in_place`."""
    _forward(L, x, x.shape[0])
    _backward(L, x, x.shape[0])


@njit(inline="always", error_model="numpy")
def _accelerations(cs: np.ndarray, sn: np.ndarray, par: np.ndarray, K: np.ndarray,
                   S2: np.ndarray, Q: np.ndarray, S: np.ndarray) -> None:
    """Q := M^-1 Q by the Schur complement of M's base block M_bb = m N I (2 x 2).

    M = [[m N I, B], [B^T, D]], B's column i = m K_i n_i: the angles' part x_theta solves
    (D - B^T B / (m N)) x_theta = Q_theta - B^T Q_b / (m N), a 9 x 9 system whose matrix
    `fast_model.schur_matrix_into` forms directly, and x_b = (Q_b - B x_theta) / (m N). That
    is a 9 x 9 factorization instead of 11 x 11, and no M to assemble.
    """
    m = par[M_B]
    inv_mn = 1.0 / (m * N_LINKS)
    schur_matrix_into(cs, sn, par, S2, S)
    qx, qy = Q[0] * inv_mn, Q[1] * inv_mn
    x = Q[2:]
    for i in range(N_LINKS):
        x[i] -= m * K[i] * (cs[i] * qy - sn[i] * qx)
    _cholesky(S, N_LINKS)
    _forward(S, x, N_LINKS)
    _backward(S, x, N_LINKS)
    bx, by = 0.0, 0.0
    for i in range(N_LINKS):
        bx -= K[i] * sn[i] * x[i]
        by += K[i] * cs[i] * x[i]
    Q[0] = qx - m * bx * inv_mn
    Q[1] = qy - m * by * inv_mn


@njit(inline="always")
def stage_point(alpha: np.ndarray, gammas: np.ndarray, i: int, q: np.ndarray, v: np.ndarray,
                kq: np.ndarray, kv: np.ndarray, qs: np.ndarray, vs: np.ndarray, sv: np.ndarray,
                n: int) -> None:
    """Stage i's point (qs, vs) = y + sum_j alpha_ij k_j and sv = sum_j gamma_ij kv_j over the
    first n coordinates; shared with snake_sim.axial_integrator, inlined."""
    for c in range(n):
        qs[c] = q[c]
        vs[c] = v[c]
        sv[c] = 0.0
        for j in range(i):
            qs[c] += alpha[i, j] * kq[j, c]
            vs[c] += alpha[i, j] * kv[j, c]
            sv[c] += gammas[i, j] * kv[j, c]


@njit(inline="always")
def damping_product(gh: float, a: np.ndarray, sv: np.ndarray, Dmp: np.ndarray, y: np.ndarray,
                    u: np.ndarray, n: int) -> None:
    """u := Dmp (gamma h a_i + sv_i), the one product with Dmp a stage (`rosenbrock_w_step`),
    y its scratch; first n coordinates."""
    for c in range(n):
        y[c] = gh * a[c] + sv[c]
    for c in range(n):
        s = 0.0
        for j in range(n):
            s += Dmp[c, j] * y[j]
        u[c] = s


@njit(inline="always")
def stage_position_increment(h: float, gh: float, vs: np.ndarray, sv: np.ndarray,
                             kvi: np.ndarray, kqi: np.ndarray, n: int) -> None:
    """kq_i = h (v_i + sv_i) + gamma h kv_i: the positions' stage increment from the
    velocities'."""
    for c in range(n):
        kqi[c] = h * (vs[c] + sv[c]) + gh * kvi[c]


@njit(inline="always")
def combine_stages(b: np.ndarray, stages: int, q: np.ndarray, v: np.ndarray, kq: np.ndarray,
                   kv: np.ndarray, n: int) -> None:
    """The step's result y += sum_i b_i k_i over the first n coordinates, in place."""
    for i in range(stages):
        for c in range(n):
            q[c] += b[i] * kq[i, c]
            v[c] += b[i] * kv[i, c]


#: Rows of the scratch array a step works in (`step_buffer`).
BUFFER_ROWS = 3 * NQ + 2 * MAX_STAGES + 7 + WORK_ROWS


@njit(cache=True)
def step_buffer() -> np.ndarray:
    """Scratch for `rosenbrock_w_step`, allocated once per `integrate` call, not per step."""
    return np.empty((BUFFER_ROWS, NQ))


@njit(cache=True, error_model="numpy")
def rosenbrock_w_step(q: np.ndarray, v: np.ndarray, t: float, h: float, mode: int,
                      dp: np.ndarray, par: np.ndarray, coef: np.ndarray, K: np.ndarray,
                      C2: np.ndarray, S2: np.ndarray, friction_on: bool, buf: np.ndarray,
                      t_end: float, drive_ready: bool, tab: Tableau | None) -> None:
    """Advance (q, v) in place from t to t_end = t + h (t_end as the caller computes it, up to
    rounding) by one step of the method `tab` (None: ROS34PW2, the module's constants).

    A method whose last stage is at the step's end (c = 1: ROS34PW2's is) evaluates it at
    t_end, and its drive stays in `buf`: a caller whose next step starts at this t_end,
    bitwise, passes drive_ready there and the step skips its stage 1 drive (one of four
    evaluations of the tanh drive). For other methods drive_ready is ignored.

    With y = (q, q_dot) and the Jacobian approximated by T = [[0, I], [0, M0^-1 Dmp]] (M0, Dmp
    at the step's start), each stage's 22 x 22 system reduces to one 11 x 11 system:
    W kv_i = h M0 a_i + h Dmp sv_i with W = M0 - gamma h Dmp, a_i = M_i^-1 Q_i at the stage's
    point (q_i, v_i), sv_i = sum_j GAMMA_ij kv_j, and kq_i = h (v_i + sv_i) + gamma h kv_i.
    As M0 = W + gamma h Dmp, kv_i = h a_i + h W^-1 Dmp (gamma h a_i + sv_i): one product with
    Dmp a stage and no M0 after W is formed (stage 1: a_1 = M0^-1 Q_1, sv_1 = 0, so kv_1 = h
    W^-1 Q_1). a_i comes from `_accelerations` (9 x 9 Schur complement; S2 from
    `fast_model.schur_coefficients`).
    """
    if tab is None:  # numba prunes the branch not taken: the default's are constants
        alpha, gammas, b, c, gamma, stages = ALPHA, GAMMA, B_WEIGHTS, C_NODES, GAMMA_DIAG, STAGES
    else:
        alpha, gammas, b, c, gamma, stages = tab.alpha, tab.gammas, tab.b, tab.c, tab.gamma, \
            tab.b.shape[0]
    gh = gamma * h
    # every array of the step in `buf`: W, Dmp, Schur complement; k_i; Q, stage point, sums,
    # drive, a product; the model's scratch
    LW, Dmp, S = buf[:NQ], buf[NQ:2 * NQ], buf[2 * NQ:3 * NQ]
    row = 3 * NQ
    kq, kv = buf[row:row + stages], buf[row + MAX_STAGES:row + MAX_STAGES + stages]
    row += 2 * MAX_STAGES
    Q, qs, vs, sv, F = buf[row], buf[row + 1], buf[row + 2], buf[row + 3], buf[row + 4]
    y, u = buf[row + 5], buf[row + 6]
    work = buf[row + 7:]
    last_at_end = c[stages - 1] == 1.0
    if not (drive_ready and last_at_end):
        drive_forces_into(t, mode, dp, F)
    mass_and_forces_into(q, v, F, par, coef, K, C2, friction_on, True, LW, Q, Dmp, work)
    for r in range(NQ):
        for col in range(NQ):
            LW[r, col] -= gh * Dmp[r, col]
    _cholesky(LW, NQ)
    for i in range(stages):
        stage_point(alpha, gammas, i, q, v, kq, kv, qs, vs, sv, NQ)
        kvi = kv[i]
        if i == 0:
            for n in range(NQ):
                kvi[n] = h * Q[n]
            _forward(LW, kvi, NQ)
            _backward(LW, kvi, NQ)
        else:
            drive_forces_into(t_end if i == stages - 1 and last_at_end else t + c[i] * h, mode,
                              dp, F)
            forces_into(qs, vs, F, par, coef, friction_on, False, Q, Dmp, work)
            _accelerations(work[0], work[1], par, K, S2, Q, S)  # Q := M_i^-1 Q_i
            damping_product(gh, Q, sv, Dmp, y, u, NQ)
            _forward(LW, u, NQ)
            _backward(LW, u, NQ)
            for n in range(NQ):
                kvi[n] = h * (Q[n] + u[n])
        stage_position_increment(h, gh, vs, sv, kvi, kq[i], NQ)
    combine_stages(b, stages, q, v, kq, kv, NQ)


def _borrowed_typer(typingctx: Any, arr: Any) -> Any:
    """`borrowed`'s typing and code: arr's own struct with a null meminfo and parent."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        ary = context.make_array(arr)(context, builder, value=args[0])
        ary.meminfo = context.get_constant_null(types.voidptr)
        ary.parent = context.get_constant_null(types.voidptr)
        return ary._getvalue()

    return arr(arr), codegen


#: arr without its reference count, for the step loop's arrays (compiled code only).
#:
#: Compiled code counts references to an array by atomic (locked) increments and decrements:
#: each call with array arguments and each slice takes two per array, 272 a step, and each
#: is a barrier to the processor's reordering of memory accesses, in a step that is bound by
#: latency. A borrowed array's copies and slices carry a null count, which the calls skip.
#: The caller keeps arr alive while the borrowed one is used (`integrate`: its arguments, and
#: its own arrays by a use after the loop).
borrowed = cast(Callable[[np.ndarray], np.ndarray], intrinsic(_borrowed_typer))


@njit(cache=True)
def _alive(coef: np.ndarray, K: np.ndarray, C2: np.ndarray, S2: np.ndarray,
           buf: np.ndarray) -> None:
    """Nothing: a use of `integrate`'s own arrays after its loop, so that they live (and their
    borrowed views stay valid) until there."""


@njit(cache=True)
def integrate(q: np.ndarray, v: np.ndarray, t0: float, h: float, n_steps: int, mode: int,
              dp: np.ndarray, par: np.ndarray, friction_on: bool, sample_every: int,
              out_q: np.ndarray, out_v: np.ndarray, tab: Tableau | None) -> int:
    """Take n_steps steps of h from t0 by the method `tab` (None: ROS34PW2), updating (q, v)
    in place.

    Every `sample_every` steps the state is written to the next row of out_q / out_v (which
    must have n_steps // sample_every rows, or zero rows to record nothing). Returns the rows
    written. The steps run on `borrowed` arrays: the arguments live until the call returns,
    the arrays made here until `_alive`.
    """
    coef = lever_arms(par[A], par[B])
    K, C2 = mass_coefficients(coef)
    S2 = schur_coefficients(par, K, C2)
    buf = step_buffer()
    qb, vb, dpb, parb = borrowed(q), borrowed(v), borrowed(dp), borrowed(par)
    coefb, Kb, C2b, S2b, bufb = borrowed(coef), borrowed(K), borrowed(C2), borrowed(S2), \
        borrowed(buf)
    out_qb, out_vb = borrowed(out_q), borrowed(out_v)
    rows = 0
    for n in range(n_steps):
        # each step ends where the next starts, bitwise: the next reuses its last drive
        rosenbrock_w_step(qb, vb, t0 + n * h, h, mode, dpb, parb, coefb, Kb, C2b, S2b,
                          friction_on, bufb, t0 + (n + 1) * h, n > 0, tab)
        if sample_every > 0 and (n + 1) % sample_every == 0 and rows < out_qb.shape[0]:
            out_qb[rows, :] = qb
            out_vb[rows, :] = vb
            rows += 1
    _alive(coef, K, C2, S2, buf)
    return rows


@njit(cache=True)
def integrate_valve_pieces(q: np.ndarray, v: np.ndarray, h: float, bounds: np.ndarray,
                           targets: np.ndarray, setpoints: np.ndarray, lags: np.ndarray,
                           w: np.ndarray, P: np.ndarray, par: np.ndarray, friction_on: bool,
                           sample_every: int, first_rows: np.ndarray, out_q: np.ndarray,
                           out_v: np.ndarray) -> None:
    """A valve run's smooth pieces in one call: piece j from bounds[j] to bounds[j + 1] under
    the chamber targets targets[j] (+-1) and the regulator setpoints (Pa), taken exactly as
    `snake.ValveSnake.advance` takes one piece (the same steps, so the same numbers: the
    Python between the pieces' calls was 3 % of a valve run).

    lags = (chamber lag, regulator lag, k_A in N/Pa); w and P (chamber drives and regulator
    pressures) are updated in place; piece j's samples (every `sample_every` steps) go to the
    rows of out_q, out_v from first_rows[j].
    """
    dp = np.empty(N_VALVE_DP)
    for j in range(bounds.shape[0] - 1):
        t0 = bounds[j]
        duration = bounds[j + 1] - t0
        dp[V_T0], dp[V_TAU], dp[V_TAU_R], dp[V_KA] = t0, lags[0], lags[1], lags[2]
        for k in range(N_ACTUATORS):
            dp[V_TARGET + k] = targets[j, k]
            dp[V_W0 + k] = w[k]
        for s in range(N_SEGMENTS):
            dp[V_PSET + s] = setpoints[s]
            dp[V_P0 + s] = P[s]
        # as Snake._integrate: whole steps, then one shorter step if the piece needs it
        n_full = math.floor(duration / h + 1e-9)
        rest = duration - n_full * h
        r0 = first_rows[j]
        r1 = r0 + n_full // sample_every
        integrate(q, v, t0, h, n_full, VALVES, dp, par, friction_on, sample_every,
                  out_q[r0:r1], out_v[r0:r1], None)
        if rest > 1e-9:
            integrate(q, v, t0 + n_full * h, rest, 1, VALVES, dp, par, friction_on, 0,
                      out_q[:0], out_v[:0], None)
        w_end, P_end = chamber_state(t0 + duration, dp)
        w[:] = w_end
        P[:] = P_end
