"""The model's fast path: M, Q and Dmp of `model` by the chain's recursions, for the integrator.

`model` follows model.md term by term with the link Jacobians H_i written out; the integrator
evaluates the model four times a step (a 60 s run is 60,000 steps), so it uses the same
equations by the chain's recursions instead: link velocities and forces accumulated along the
chain, O(links) per term rather than O(links^2), into arrays the caller owns (no allocation).
tests/unit/snake_sim/test_fast_model.py holds both equal to 1e-12. The joint springs are the
one piece of code the two share (`model.add_joint_springs`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from snake_sim.model import (
    C_K,
    ETA_N,
    ETA_T,
    J_B,
    M_B,
    MU_N,
    MU_TB,
    MU_TF,
    NQ,
    V_S,
    A,
    B,
    C,
    G,
    add_joint_springs,
)
from snake_sim.params import N_ACTUATORS, N_LINKS

#: From this |x| on (27 ln 2, the smallest double where it holds), expm1(-2 |x|) is exactly
#: -1.0 in double and so the formula exactly +-1.0: `fast_tanh` returns that without the expm1.
#: tests/unit/snake_sim/test_fast_model.py checks the shortcut against the formula around it.
TANH_SATURATES = 18.714973875118524


@njit(cache=True)
def fast_tanh(x: float) -> float:
    """tanh(x) to within 1e-16 by expm1, three times as fast as math.tanh here (it is called 72
    times a step); +-1.0 beyond `TANH_SATURATES`, where the formula gives exactly that (the
    friction's tanh(v / v_s) often is there: v_s is 1 mm/s)."""
    ax = abs(x)
    if ax >= TANH_SATURATES:
        return math.copysign(1.0, x)
    e = math.expm1(-2.0 * ax)
    return math.copysign(-e / (2.0 + e), x)


@njit(cache=True)
def fast_tanh_formula(x: float) -> float:
    """`fast_tanh` without its shortcut: what the tests hold the shortcut to."""
    e = math.expm1(-2.0 * abs(x))
    return math.copysign(-e / (2.0 + e), x)


# Elementary functions as polynomials over a whole array, for `forces_into`: the compiler
# vectorizes these loops (four doubles at a time here), where it calls the library one value at
# a time. Plain IEEE arithmetic, no fastmath: the same numbers in every process.
INV_PIO2 = 6.36619772367581382433e-01
PIO2_1 = 1.57079632673412561417e+00  # pi/2 in three parts (fdlibm's): the first two 33 bits
PIO2_2 = 6.07710050630396597660e-11
PIO2_2T = 2.02226624879595063154e-21
# fdlibm's __kernel_sin and __kernel_cos on [-pi/4, pi/4]
SIN_C = (-1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
         2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)
COS_C = (4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
         -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)
#: Largest |angle| `sincos_into` reduces itself (n pi/2 by parts stays exact while |n| < 2^20,
#: with margin); beyond it the library's sin and cos.
SINCOS_MAX = 1.0e5


@njit(cache=True, error_model="numpy")
def sincos_into(x: np.ndarray, cs: np.ndarray, sn: np.ndarray) -> None:
    """cs, sn := cos x, sin x elementwise, within 1 ulp of the library's for |x| <=
    `SINCOS_MAX` (fdlibm's reduction by pi/2 and kernels, the quadrant picked by arithmetic,
    not branches, so the loop vectorizes); the library's beyond it."""
    for i in range(x.shape[0]):
        xi = x[i]
        n = np.floor(xi * INV_PIO2 + 0.5)
        r = ((xi - n * PIO2_1) - n * PIO2_2) - n * PIO2_2T
        z = r * r
        s = r + z * r * (SIN_C[0] + z * (SIN_C[1] + z * (SIN_C[2] + z * (
            SIN_C[3] + z * (SIN_C[4] + z * SIN_C[5])))))
        hz = 0.5 * z
        w = 1.0 - hz
        c = w + (((1.0 - w) - hz) + z * z * (COS_C[0] + z * (COS_C[1] + z * (COS_C[2] + z * (
            COS_C[3] + z * (COS_C[4] + z * COS_C[5]))))))
        quadrant = n - 4.0 * np.floor(0.25 * n)  # 0, 1, 2 or 3
        odd = 1.0 if quadrant == 1.0 or quadrant == 3.0 else 0.0
        sign_s = -1.0 if quadrant >= 2.0 else 1.0
        sign_c = -1.0 if quadrant == 1.0 or quadrant == 2.0 else 1.0
        sn[i] = sign_s * (odd * c + (1.0 - odd) * s)  # each product exact: one term is 0
        cs[i] = sign_c * (odd * s + (1.0 - odd) * c)
    for i in range(x.shape[0]):
        if abs(x[i]) > SINCOS_MAX:
            cs[i], sn[i] = math.cos(x[i]), math.sin(x[i])


@njit(cache=True)
def mass_coefficients(coef: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """K_m = sum_i coef[i, m] and C2[m, n] = sum_i coef[i, m] coef[i, n]: M from the angles."""
    K = np.zeros(N_LINKS)
    C2 = np.zeros((N_LINKS, N_LINKS))
    for i in range(N_LINKS):
        for m in range(N_LINKS):
            K[m] += coef[i, m]
            for n in range(N_LINKS):
                C2[m, n] += coef[i, m] * coef[i, n]
    return K, C2


#: Rows of the scratch array `mass_and_forces_into` takes.
WORK_ROWS = 11


@njit(cache=True)
def add_friction_slope(coef: np.ndarray, cs: np.ndarray, sn: np.ndarray, gxx: np.ndarray,
                       gxy: np.ndarray, gyy: np.ndarray, Dmp: np.ndarray) -> None:
    """Add the friction's slope -sum_i H_i^T G_i H_i to Dmp, by suffix sums of the G_i.

    Column 2 + m of H_i is coef[i, m] n_m: d_m = coef[m, m] for i = m and c_m = coef[m + 1, m]
    for every i > m. So with S_n = sum_{i > n} G_i and u_n = (d_n G_n + c_n S_n) n_n the
    entries are -sum G_i (base block), -u_n (base row, column 2 + n), -c_m n_m . u_n (m < n)
    and -(d_n^2 n_n.G_n n_n + c_n^2 n_n.S_n n_n) on the diagonal: O(links^2) products in all,
    where the rank-2 updates term by term (`model.generalized_forces`) take O(links^3).
    """
    sxx, sxy, syy = 0.0, 0.0, 0.0  # S_n
    for n in range(N_LINKS - 1, -1, -1):
        d = coef[n, n]
        cn = coef[n + 1, n] if n + 1 < N_LINKS else 0.0
        nx, ny = -sn[n], cs[n]
        axx, axy, ayy = d * gxx[n] + cn * sxx, d * gxy[n] + cn * sxy, d * gyy[n] + cn * syy
        ux, uy = axx * nx + axy * ny, axy * nx + ayy * ny
        Dmp[0, 2 + n] -= ux
        Dmp[1, 2 + n] -= uy
        Dmp[2 + n, 0] -= ux
        Dmp[2 + n, 1] -= uy
        for mm in range(n):
            cm = coef[mm + 1, mm]
            e = cm * (-sn[mm] * ux + cs[mm] * uy)
            Dmp[2 + mm, 2 + n] -= e
            Dmp[2 + n, 2 + mm] -= e
        Dmp[2 + n, 2 + n] -= (d * d * (gxx[n] * nx * nx + 2.0 * gxy[n] * nx * ny + gyy[n] * ny * ny)
                              + cn * cn * (sxx * nx * nx + 2.0 * sxy * nx * ny + syy * ny * ny))
        sxx += gxx[n]
        sxy += gxy[n]
        syy += gyy[n]
    Dmp[0, 0] -= sxx
    Dmp[0, 1] -= sxy
    Dmp[1, 0] -= sxy
    Dmp[1, 1] -= syy


@njit(cache=True, error_model="numpy")
def mass_and_forces_into(q: np.ndarray, v: np.ndarray, drive: np.ndarray, par: np.ndarray,
                         coef: np.ndarray, K: np.ndarray, C2: np.ndarray, friction_on: bool,
                         want_damping: bool, M: np.ndarray, Q: np.ndarray, Dmp: np.ndarray,
                         work: np.ndarray) -> None:
    """Write M, Q and (if want_damping) Dmp of `mass_matrix` and `generalized_forces` into the
    given arrays, by the chain's recursions; `work` is scratch of shape (WORK_ROWS, NQ).

    K and C2 come from `mass_coefficients`. Output arrays instead of return values: the
    integrator calls this four times a step, and allocations would cost as much as the
    arithmetic.
    """
    forces_into(q, v, drive, par, coef, friction_on, want_damping, Q, Dmp, work)
    mass_matrix_into(work[0], work[1], par, K, C2, M)


@njit(cache=True, error_model="numpy")
def mass_matrix_into(cs: np.ndarray, sn: np.ndarray, par: np.ndarray, K: np.ndarray,
                     C2: np.ndarray, M: np.ndarray) -> None:
    """M of `mass_matrix` from the links' cos and sin: M_theta_ij = m C2_ij cos(theta_i -
    theta_j) (+ J_b on the diagonal), the base row m K_i n_i."""
    m = par[M_B]
    M[:, :] = 0.0
    M[0, 0] = M[1, 1] = m * N_LINKS
    for i in range(N_LINKS):
        M[0, 2 + i] = M[2 + i, 0] = -m * K[i] * sn[i]
        M[1, 2 + i] = M[2 + i, 1] = m * K[i] * cs[i]
        M[2 + i, 2 + i] = m * C2[i, i] + par[J_B]
        for j in range(i):
            M[2 + i, 2 + j] = M[2 + j, 2 + i] = m * C2[i, j] * (cs[i] * cs[j] + sn[i] * sn[j])


@njit(cache=True, error_model="numpy")
def forces_into(q: np.ndarray, v: np.ndarray, drive: np.ndarray, par: np.ndarray,
                coef: np.ndarray, friction_on: bool, want_damping: bool, Q: np.ndarray,
                Dmp: np.ndarray, work: np.ndarray) -> None:
    """Write Q and (if want_damping) Dmp of `generalized_forces`, and the links' cos and sin
    into work[0] and work[1] (`mass_matrix_into` takes them from there).

    Link velocities p_dot_i = p_dot_{i-1} + b w_{i-1} n_{i-1} + a w_i n_i, the velocity-product
    accelerations likewise; a force f_i at centroid i enters Q_theta_m as n_m . (b S_{m+1} + a
    S_m) with the suffix sums S_m = sum_{i >= m} f_i (the a term for m >= 1 only).
    """
    m, g, a, b, c = par[M_B], par[G], par[A], par[B], par[C]
    cs, sn, fx, fy = work[0], work[1], work[2], work[3]
    gxx, gxy, gyy = work[4], work[5], work[6]
    # the friction's tangential and normal velocities, then their smooth signs in a loop of
    # their own: independent calls the processor overlaps, a faster step than with the
    # calls in the chain's loop (docs/simulator-accuracy.md, Speed)
    vt, vn, st, snn = work[7], work[8], work[9], work[10]
    sincos_into(q[2:], cs, sn)
    if want_damping:
        Dmp[:, :] = 0.0
    # per-link forces at the centroids: velocity-product (centripetal) terms and friction
    vx, vy = v[0], v[1]
    ax, ay = 0.0, 0.0
    vs = par[V_S]
    for i in range(N_LINKS):
        wi = v[2 + i]
        if i > 0:
            wp = v[1 + i]
            vx += -b * wp * sn[i - 1] - a * wi * sn[i]
            vy += b * wp * cs[i - 1] + a * wi * cs[i]
            ax -= b * wp * wp * cs[i - 1] + a * wi * wi * cs[i]
            ay -= b * wp * wp * sn[i - 1] + a * wi * wi * sn[i]
        fx[i] = -m * ax
        fy[i] = -m * ay
        vt[i] = cs[i] * vx + sn[i] * vy
        vn[i] = -sn[i] * vx + cs[i] * vy
        st[i] = vt[i] / vs
        snn[i] = vn[i] / vs
    if friction_on:
        for i in range(N_LINKS):
            st[i] = fast_tanh(st[i])
            snn[i] = fast_tanh(snn[i])
        mu_sum = 0.5 * (par[MU_TF] + par[MU_TB])
        mu_dif = 0.5 * (par[MU_TF] - par[MU_TB])
        for i in range(N_LINKS):
            tx, ty = cs[i], sn[i]
            ft = -m * g * (mu_sum * st[i] + mu_dif * st[i] * st[i]) - par[ETA_T] * vt[i]
            fn = -m * g * par[MU_N] * snn[i] - par[ETA_N] * vn[i]
            fx[i] += ft * tx - fn * ty
            fy[i] += ft * ty + fn * tx
            if want_damping:
                # G_i = gt t t^T + gn n n^T, the slope of the friction force at centroid i
                gt = m * g * (mu_sum + 2.0 * mu_dif * st[i]) * (1.0 - st[i] * st[i]) / vs
                gt = max(gt, 0.0) + par[ETA_T]
                gn = m * g * par[MU_N] * (1.0 - snn[i] * snn[i]) / vs + par[ETA_N]
                gxx[i] = gt * tx * tx + gn * ty * ty
                gxy[i] = (gt - gn) * tx * ty
                gyy[i] = gt * ty * ty + gn * tx * tx
    if friction_on and want_damping:
        add_friction_slope(coef, cs, sn, gxx, gxy, gyy, Dmp)
    sx, sy = 0.0, 0.0  # S_{m+1}
    for mm in range(N_LINKS - 1, -1, -1):
        gx, gy = b * sx, b * sy
        sx += fx[mm]
        sy += fy[mm]
        if mm >= 1:
            gx += a * sx
            gy += a * sy
        Q[2 + mm] = -sn[mm] * gx + cs[mm] * gy
    Q[0], Q[1] = sx, sy
    add_joint_springs(q, v, par, want_damping, Q, Dmp)
    # actuators along their chords: d D_k / d theta_m for m = r .. h of segment s
    ab = a + b
    for k in range(N_ACTUATORS):
        r = 3 * (k // 2)
        h = r + 2
        sigma = c if k % 2 == 0 else -c
        dx = b * cs[r] + a * cs[r + 1] + b * cs[r + 1] + a * cs[h] + b * cs[h] + a * cs[r] \
            + sigma * (sn[r] - sn[h])
        dy = b * sn[r] + a * sn[r + 1] + b * sn[r + 1] + a * sn[h] + b * sn[h] + a * sn[r] \
            + sigma * (cs[h] - cs[r])
        inv_length = 1.0 / math.sqrt(dx * dx + dy * dy)  # a chord is never near 0 or 1e150
        ux, uy = dx * inv_length, dy * inv_length
        g0 = ux * (-ab * sn[r] + sigma * cs[r]) + uy * (ab * cs[r] + sigma * sn[r])
        g1 = ab * (-ux * sn[r + 1] + uy * cs[r + 1])
        g2 = ux * (-ab * sn[h] - sigma * cs[h]) + uy * (ab * cs[h] - sigma * sn[h])
        ck = par[C_K + k]
        f = drive[k] - ck * (g0 * v[2 + r] + g1 * v[3 + r] + g2 * v[2 + h])
        Q[2 + r] += g0 * f
        Q[3 + r] += g1 * f
        Q[2 + h] += g2 * f
        if want_damping:
            Dmp[2 + r, 2 + r] -= ck * g0 * g0
            Dmp[2 + r, 3 + r] -= ck * g0 * g1
            Dmp[2 + r, 2 + h] -= ck * g0 * g2
            Dmp[3 + r, 3 + r] -= ck * g1 * g1
            Dmp[3 + r, 2 + h] -= ck * g1 * g2
            Dmp[2 + h, 2 + h] -= ck * g2 * g2
            Dmp[3 + r, 2 + r] = Dmp[2 + r, 3 + r]
            Dmp[2 + h, 2 + r] = Dmp[2 + r, 2 + h]
            Dmp[2 + h, 3 + r] = Dmp[3 + r, 2 + h]


@njit(cache=True)
def mass_and_forces(q: np.ndarray, v: np.ndarray, drive: np.ndarray, par: np.ndarray,
                    coef: np.ndarray, friction_on: bool,
                    want_damping: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`mass_and_forces_into` returning (M, Q, Dmp): for tests and callers outside the loop."""
    K, C2 = mass_coefficients(coef)
    M = np.empty((NQ, NQ))
    Q = np.empty(NQ)
    Dmp = np.zeros((NQ, NQ))
    mass_and_forces_into(q, v, drive, par, coef, K, C2, friction_on, want_damping, M, Q, Dmp,
                         np.empty((WORK_ROWS, NQ)))
    return M, Q, Dmp
