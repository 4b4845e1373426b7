"""Fixed-step integration of the model: the four-stage Rosenbrock-W method ROS34PW2.

Why this scheme: joints 3 and 6 carry a damper of 1000 N*m*s/rad on links of inertia ~1e-5
kg*m^2, and the smooth-sign friction has a slope of m g mu / v_s ~ 100 N*s/m on 0.02 kg, so an
explicit method would need steps of nanoseconds. A Rosenbrock-W method treats the dissipative
terms implicitly through one matrix per step, W = M - gamma h Dmp (Dmp = dQ/dq_dot), solves
only linear systems, and keeps its order for any approximation of the Jacobian, so the soft
joint springs and the velocity-product terms can stay explicit. ROS34PW2 (Rang & Angermann,
BIT 45, 2005) is of order 3 as a W-method, L-stable and stiffly accurate, and built for
index-1 differential-algebraic equations. It is applied to the equations of motion in their
index-1 form, M(q) a = Q with the accelerations a as a variable of their own
(`rosenbrock_w_step`): each stage then multiplies by its mass matrix where the ODE form,
q'' = M(q)^-1 Q, solved with it, and at the default 1 ms step the runs are three times closer
to a tight-tolerance solve than the ODE form's (docs/simulator-accuracy.md). It replaced the
two-stage, order-2 Rosenbrock-W method of Verwer et al. (SIAM J. Sci. Comput. 1999), 1.9 %
off in speed at the same step; an error-controlled step did not pay for itself. Each step
costs four evaluations of the model (stage 1 with M and Dmp by
`fast_model.mass_and_forces_into`, stages 2 to 4 the forces alone by
`fast_model.forces_into`), one 11 x 11 Cholesky factorization (W) and four solves with it.

The drive enters as six actuator forces A_s w_k(t), evaluated by `drive_forces_into` from a small
array `dp` whose meaning depends on `mode`:
- TANH: dp = [A, epsilon, T, cos psi_0 .. cos psi_5, sin psi_0 .. sin psi_5, o_0 .. o_2]
  (the paper's eq. 13, from `tanh_drive_params`: sin(2 pi t / T + psi_k) by the angle sum,
  one sine and one cosine a call instead of six sines; o_s = 1 where segment s's right
  chamber is in antiphase with its left, psi_2s+1 = psi_2s + pi, as in the gait: its force is
  then the left one's negated, tanh and sine being odd, and one tanh serves the pair)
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
)
from snake_sim.model import J_B, M_B, NQ, A, B, lever_arms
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

# Where the TANH mode's dp has its antiphase flags; a pair counts as antiphase within this.
T_OPPOSED = 3 + 2 * N_ACTUATORS
ANTIPHASE_RAD = 1e-12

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
    opposed = [float(abs(math.remainder(psi[2 * s + 1] - psi[2 * s] - math.pi, 2.0 * math.pi))
                     < ANTIPHASE_RAD) for s in range(N_ACTUATORS // 2)]
    return np.concatenate([[amplitude, epsilon, period], np.cos(psi), np.sin(psi), opposed])


@njit(cache=True)
def drive_forces_into(t: float, mode: int, dp: np.ndarray, F: np.ndarray) -> None:
    """Write the six actuator forces F_k = A_s w_k(t) (N, positive pushes the tips apart)."""
    if mode == TANH:
        wt = 2.0 * math.pi * t / dp[2]
        c, s = math.cos(wt), math.sin(wt)
        for k in range(N_ACTUATORS):
            if k % 2 == 1 and dp[T_OPPOSED + k // 2] != 0.0:
                F[k] = -F[k - 1]
            else:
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
    updates go through memory, where these sums stay in registers.) L^T goes to the upper
    triangle too, which the factorization never reads: there `_forward` finds L's columns as
    rows, in consecutive memory, which the compiler vectorizes.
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
            A[j, i] = A[i, j]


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
            x[i] -= L[j, i] * xj  # L[i, j], from the upper triangle's copy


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
    with 1 / L_jj on the diagonal, and the upper triangle with L^T.

    In place and with reciprocals because the integrator factorizes W every step and solves
    with it four times: no allocation, multiplications instead of divisions.
    """
    _cholesky(A, A.shape[0])


@njit(cache=True, error_model="numpy")
def cholesky_solve_in_place(L: np.ndarray, x: np.ndarray) -> None:
    """Overwrite x (the right-hand side) with the solution of (L L^T) x = rhs, L from
    `cholesky_in_place`."""
    _forward(L, x, x.shape[0])
    _backward(L, x, x.shape[0])


@njit(inline="always", error_model="numpy")
def mass_times_into(cs: np.ndarray, sn: np.ndarray, par: np.ndarray, K: np.ndarray,
                    C2: np.ndarray, z: np.ndarray, scratch: np.ndarray, out: np.ndarray) -> None:
    """out := M(q) z from the links' cos and sin, without forming M (`mass_matrix_into`'s
    entries): M_theta z_theta = m (c .* C2 (c .* z_theta) + s .* C2 (s .* z_theta)) + J_b
    z_theta, as cos(theta_i - theta_j) = c_i c_j + s_i s_j; the base rows m N z_b + B z_theta.

    A product where the ODE form solved with M_i: 162 multiply-adds in place of a 9 x 9
    factorization and its solves. C2 is symmetric, so its rows are read as columns (the
    compiler vectorizes over i); `scratch` holds two rows of N_LINKS.
    """
    m = par[M_B]
    zx, zy = z[0], z[1]
    wc, ws = scratch[0], scratch[1]
    bx, by = 0.0, 0.0
    for i in range(N_LINKS):
        bx -= K[i] * sn[i] * z[2 + i]
        by += K[i] * cs[i] * z[2 + i]
        wc[i] = 0.0
        ws[i] = 0.0
    for j in range(N_LINKS):
        zc, zs = cs[j] * z[2 + j], sn[j] * z[2 + j]
        for i in range(N_LINKS):
            wc[i] += C2[j, i] * zc
            ws[i] += C2[j, i] * zs
    out[0] = m * (N_LINKS * zx + bx)
    out[1] = m * (N_LINKS * zy + by)
    for i in range(N_LINKS):
        out[2 + i] = m * (K[i] * (cs[i] * zy - sn[i] * zx) + cs[i] * wc[i] + sn[i] * ws[i]) \
            + par[J_B] * z[2 + i]


@njit(inline="always")
def stage_sums(alpha: np.ndarray, gammas: np.ndarray, i: int, x: np.ndarray, kx: np.ndarray,
               xs: np.ndarray, sx: np.ndarray, n: int) -> None:
    """Stage i's xs = x + sum_j alpha_ij kx_j and sx = sum_j gamma_ij kx_j over the first n
    coordinates (the velocities' and the accelerations'). The coordinates in the inner loop:
    each sum in the order of j, and the compiler vectorizes over them."""
    for c in range(n):
        xs[c] = x[c]
        sx[c] = 0.0
    for j in range(i):
        aij, gij = alpha[i, j], gammas[i, j]
        for c in range(n):
            xs[c] += aij * kx[j, c]
            sx[c] += gij * kx[j, c]


@njit(inline="always")
def stage_point(alpha: np.ndarray, gammas: np.ndarray, i: int, q: np.ndarray, v: np.ndarray,
                kq: np.ndarray, kv: np.ndarray, qs: np.ndarray, vs: np.ndarray, sv: np.ndarray,
                n: int) -> None:
    """Stage i's point (qs, vs) = y + sum_j alpha_ij k_j and sv = sum_j gamma_ij kv_j over the
    first n coordinates; shared with snake_sim.axial_integrator, inlined."""
    for c in range(n):
        qs[c] = q[c]
    for j in range(i):
        aij = alpha[i, j]
        for c in range(n):
            qs[c] += aij * kq[j, c]
    stage_sums(alpha, gammas, i, v, kv, vs, sv, n)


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
BUFFER_ROWS = 2 * NQ + 3 * MAX_STAGES + 12 + WORK_ROWS


@njit(cache=True)
def step_buffer() -> np.ndarray:
    """Scratch for `rosenbrock_w_step`, allocated once per `integrate` call, not per step."""
    return np.empty((BUFFER_ROWS, NQ))


@njit(inline="always")
def _buffer_rows(buf: np.ndarray, stages: int) -> tuple[np.ndarray, ...]:
    """The step's arrays in `buf`: W, Dmp; the stage increments kq, kv, ka; Q, the stage point
    (qs, vs, zs), the gamma sums (sv, sa), drive, M zs, two products and the model's scratch."""
    LW, Dmp = buf[:NQ], buf[NQ:2 * NQ]
    row = 2 * NQ
    kq = buf[row:row + stages]
    kv = buf[row + MAX_STAGES:row + MAX_STAGES + stages]
    ka = buf[row + 2 * MAX_STAGES:row + 2 * MAX_STAGES + stages]
    row += 3 * MAX_STAGES
    return (LW, Dmp, kq, kv, ka, buf[row], buf[row + 1], buf[row + 2], buf[row + 3],
            buf[row + 4], buf[row + 5], buf[row + 6], buf[row + 7], buf[row + 8], buf[row + 9],
            buf[row + 10:row + 12], buf[row + 12:])


@njit(cache=True, error_model="numpy")
def consistent_accelerations(q: np.ndarray, v: np.ndarray, t: float, mode: int, dp: np.ndarray,
                             par: np.ndarray, coef: np.ndarray, K: np.ndarray, C2: np.ndarray,
                             friction_on: bool, buf: np.ndarray, a: np.ndarray) -> None:
    """a := M(q)^-1 Q(q, q_dot, t): the accelerations that belong to the state, where the
    step's algebraic variable starts (`integrate`, when the caller has none)."""
    LW, Dmp, _, _, _, Q, _, _, _, _, _, F, _, _, _, _, work = _buffer_rows(buf, 1)
    drive_forces_into(t, mode, dp, F)
    mass_and_forces_into(q, v, F, par, coef, K, C2, friction_on, False, LW, Q, Dmp, work)
    _cholesky(LW, NQ)
    _forward(LW, Q, NQ)
    _backward(LW, Q, NQ)
    a[:] = Q


@njit(cache=True, error_model="numpy")
def rosenbrock_w_step(q: np.ndarray, v: np.ndarray, a: np.ndarray, t: float, h: float,
                      mode: int, dp: np.ndarray, par: np.ndarray, coef: np.ndarray,
                      K: np.ndarray, C2: np.ndarray, friction_on: bool, buf: np.ndarray,
                      t_end: float, drive_ready: bool, tab: Tableau | None) -> None:
    """Advance (q, v, a) in place from t to t_end = t + h (t_end as the caller computes it, up
    to rounding) by one step of the method `tab` (None: ROS34PW2, the module's constants).

    The method is applied to the equations of motion in their index-1 form, the accelerations
    a an algebraic variable of their own:

        q' = v,   v' = a,   0 = M(q) a - Q(q, v, t).

    With the Jacobian approximated as the ODE form's T (the slope of -Q by v, Dmp, kept; by
    q, dropped; the constraint's slope by a, M0 = M(q) at the step's start, exact), stage i
    solves one 11 x 11 system, with the same W = M0 - gamma h Dmp for every stage:

        W L_i = Q_i - M_i zs_i + Dmp (gamma h zs_i + sv_i),   L_i = gamma ka_i + sa_i,
        kv_i = h (zs_i + L_i),   kq_i = h (vs_i + sv_i) + gamma h kv_i,

    at the stage point (qs_i, vs_i, zs_i) = (q, v, a) + sum_j alpha_ij k_j, with the sums
    sv_i, sa_i = sum_j gamma_ij (kv_j, ka_j). A stage needs the product M_i zs_i, where the
    ODE form, q'' = M(q)^-1 Q, needs a solve with M_i: three 9 x 9 factorizations a step
    fewer, and the step is more accurate (docs/simulator-accuracy.md). Stage 1's kv_1 = h W^-1
    Q_1, whatever a is. a must belong to (q, v) (`consistent_accelerations`); the method
    carries it from step to step and across calls, as it does q and v.

    A method whose last stage is at the step's end (c = 1: ROS34PW2's is) evaluates it at
    t_end, and its drive stays in `buf`: a caller whose next step starts at this t_end,
    bitwise, passes drive_ready there and the step skips its stage 1 drive (one of four
    evaluations of the tanh drive). For other methods drive_ready is ignored.
    """
    if tab is None:  # numba prunes the branch not taken: the default's are constants
        alpha, gammas, b, c, gamma, stages = ALPHA, GAMMA, B_WEIGHTS, C_NODES, GAMMA_DIAG, STAGES
    else:
        alpha, gammas, b, c, gamma, stages = tab.alpha, tab.gammas, tab.b, tab.c, tab.gamma, \
            tab.b.shape[0]
    gh = gamma * h
    inv_gamma = 1.0 / gamma
    LW, Dmp, kq, kv, ka, Q, qs, vs, zs, sv, sa, F, Mz, y, u, scratch, work = \
        _buffer_rows(buf, stages)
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
        kvi, kai = kv[i], ka[i]
        if i == 0:  # zs = a, sv = sa = 0: W L_1 = Q_1 - W a
            for n in range(NQ):
                kvi[n] = Q[n]
            _forward(LW, kvi, NQ)
            _backward(LW, kvi, NQ)
            for n in range(NQ):
                kai[n] = (kvi[n] - a[n]) * inv_gamma
                kvi[n] *= h
        else:
            stage_sums(alpha, gammas, i, a, ka, zs, sa, NQ)  # the accelerations' point
            drive_forces_into(t_end if i == stages - 1 and last_at_end else t + c[i] * h, mode,
                              dp, F)
            forces_into(qs, vs, F, par, coef, friction_on, False, Q, Dmp, work)
            mass_times_into(work[0], work[1], par, K, C2, zs, scratch, Mz)
            damping_product(gh, zs, sv, Dmp, y, u, NQ)
            for n in range(NQ):
                u[n] += Q[n] - Mz[n]
            _forward(LW, u, NQ)
            _backward(LW, u, NQ)
            for n in range(NQ):
                kai[n] = (u[n] - sa[n]) * inv_gamma
                kvi[n] = h * (zs[n] + u[n])
        stage_position_increment(h, gh, vs, sv, kvi, kq[i], NQ)
    combine_stages(b, stages, q, v, kq, kv, NQ)
    for i in range(stages):
        for n in range(NQ):
            a[n] += b[i] * ka[i, n]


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
def alive(*arrays: np.ndarray) -> None:
    """Nothing: a use of a step loop's own arrays after the loop, so that they live (and their
    `borrowed` views stay valid) until there; this module's and snake_sim.axial_integrator's
    loops call it."""


@njit(cache=True)
def integrate(q: np.ndarray, v: np.ndarray, a: np.ndarray, a_known: bool, t0: float, h: float,
              n_steps: int, mode: int, dp: np.ndarray, par: np.ndarray, friction_on: bool,
              sample_every: int, out_q: np.ndarray, out_v: np.ndarray,
              tab: Tableau | None) -> int:
    """Take n_steps steps of h from t0 by the method `tab` (None: ROS34PW2), updating (q, v)
    and the accelerations a (the method's algebraic variable, `rosenbrock_w_step`) in place.

    a_known says that a belongs to (q, v), as the last call left it; if not, a starts from
    `consistent_accelerations`. Every `sample_every` steps the state is written to the next
    row of out_q / out_v (which must have n_steps // sample_every rows, or zero rows to record
    nothing). Returns the rows written. The steps run on `borrowed` arrays: the arguments live
    until the call returns, the arrays made here until `alive`.
    """
    coef = lever_arms(par[A], par[B])
    K, C2 = mass_coefficients(coef)
    buf = step_buffer()
    if not a_known:
        consistent_accelerations(q, v, t0, mode, dp, par, coef, K, C2, friction_on, buf, a)
    qb, vb, ab, dpb, parb = borrowed(q), borrowed(v), borrowed(a), borrowed(dp), borrowed(par)
    coefb, Kb, C2b, bufb = borrowed(coef), borrowed(K), borrowed(C2), borrowed(buf)
    out_qb, out_vb = borrowed(out_q), borrowed(out_v)
    rows = 0
    for n in range(n_steps):
        # each step ends where the next starts, bitwise: the next reuses its last drive
        rosenbrock_w_step(qb, vb, ab, t0 + n * h, h, mode, dpb, parb, coefb, Kb, C2b,
                          friction_on, bufb, t0 + (n + 1) * h, n > 0, tab)
        if sample_every > 0 and (n + 1) % sample_every == 0 and rows < out_qb.shape[0]:
            out_qb[rows, :] = qb
            out_vb[rows, :] = vb
            rows += 1
    alive(coef, K, C2, buf)
    return rows


@njit(cache=True)
def integrate_valve_pieces(q: np.ndarray, v: np.ndarray, a: np.ndarray, a_known: bool,
                           h: float, bounds: np.ndarray, targets: np.ndarray,
                           setpoints: np.ndarray, lags: np.ndarray,
                           w: np.ndarray, P: np.ndarray, par: np.ndarray, friction_on: bool,
                           sample_every: int, first_rows: np.ndarray, out_q: np.ndarray,
                           out_v: np.ndarray) -> None:
    """A valve run's smooth pieces in one call: piece j from bounds[j] to bounds[j + 1] under
    the chamber targets targets[j] (+-1) and the regulator setpoints (Pa), taken exactly as
    `snake.ValveSnake.advance` takes one piece (the same steps, so the same numbers: the
    Python between the pieces' calls was 3 % of a valve run).

    lags = (chamber lag, regulator lag, k_A in N/Pa); a (accelerations, as `integrate`'s), w
    and P (chamber drives and regulator pressures) are updated in place; piece j's samples
    (every `sample_every` steps) go to the rows of out_q, out_v from first_rows[j].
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
        integrate(q, v, a, a_known or j > 0, t0, h, n_full, VALVES, dp, par, friction_on,
                  sample_every, out_q[r0:r1], out_v[r0:r1], None)
        if rest > 1e-9:
            integrate(q, v, a, True, t0 + n_full * h, rest, 1, VALVES, dp, par, friction_on, 0,
                      out_q[:0], out_v[:0], None)
        w_end, P_end = chamber_state(t0 + duration, dp)
        w[:] = w_end
        P[:] = P_end
