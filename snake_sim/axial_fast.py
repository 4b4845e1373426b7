"""The axial model's M, Q and Dmp (snake_sim.axial_model) without building the Jacobians: what
the integrator evaluates four times a step.

Why it can: every column c of H_i is zero for links before a first link s_c, one vector u_c at
link s_c, and one vector w_c for every link after it. (x and y: s = 0, u = w = the unit
vectors; theta_m: s = m, u = r_m n_m, w = (f_m + r_m) n_m, with r_0 = 0 for the tail; the
stretch of soft joint j: s = j + 1, u = w = (t_j + t_{j+1}) / 2.) So a sum over links
sum_i h_c(i)^T X_i h_d(i) is one term at link s = max(s_c, s_d) plus w_c^T (sum_{i>s} X_i) w_d,
and suffix sums over the links give M, Q and the friction's Dmp in O(NQ^2) small products,
with no N x 2 x NQ array. The link velocities and the velocity-product accelerations follow
the chain's recursion, O(N). Everything is written into arrays the caller owns (as
snake_sim.fast_model does): at 17 coordinates the allocations of a returning version cost
as much as the arithmetic. `tests/unit/snake_sim/test_axial_fast.py` checks every entry
against axial_model's term-by-term form.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from snake_sim.axial_model import C_K, SEGMENTS, add_springs, stretch_column
from snake_sim.fast_model import fast_tanh, sincos_into
from snake_sim.model import ETA_N, ETA_T, J_B, M_B, MU_N, MU_TB, MU_TF, V_S, A, B, C, G
from snake_sim.params import N_SEGMENTS

#: Rows (each NQ long) of the scratch array `mass_and_forces_into` takes.
WORK_ROWS = 22
_CS, _SN, _REAR, _FRONT, _UX, _UY, _WX, _WY, _FX, _FY = range(10)
_GXX, _GXY, _GYY, _FAX, _FAY, _GAXX, _GAXY, _GAYY = range(10, 18)
_VT, _VN, _ST, _SNN = range(18, 22)


@njit(cache=True)
def column_start(col: int, n: int) -> int:
    """s_c: the first link whose centroid column `col` of q moves (module docstring)."""
    if col < 2:
        return 0
    if col < 2 + n:
        return col - 2
    k = col - 2 - n  # stretch k: soft joint 3 (k // 2) + k % 2
    return 3 * (k // 2) + k % 2 + 1


@njit(cache=True, error_model="numpy")
def mass_and_forces_into(q: np.ndarray, v: np.ndarray, drive: np.ndarray, par: np.ndarray,
                         friction_on: bool, want_damping: bool, M: np.ndarray, Q: np.ndarray,
                         Dmp: np.ndarray, work: np.ndarray) -> None:
    """Write M, Q and (if want_damping) Dmp of snake_sim.axial_model.mass_and_forces into the
    given arrays, by the columns' suffix sums; `work` is scratch of shape (WORK_ROWS, NQ).
    The robot's three segments take a copy with their sizes as constants (fixed loop bounds
    for the compiler)."""
    segs = int(par[SEGMENTS])
    if segs == N_SEGMENTS:
        _mass_and_forces(q, v, drive, par, friction_on, want_damping, M, Q, Dmp, work,
                         N_SEGMENTS)
    else:
        _mass_and_forces(q, v, drive, par, friction_on, want_damping, M, Q, Dmp, work, segs)


@njit(inline="always", error_model="numpy")
def _mass_and_forces(q: np.ndarray, v: np.ndarray, drive: np.ndarray, par: np.ndarray,
                     friction_on: bool, want_damping: bool, M: np.ndarray, Q: np.ndarray,
                     Dmp: np.ndarray, work: np.ndarray, segs: int) -> None:
    """`mass_and_forces_into` for a chain of `segs` segments."""
    n = 3 * segs
    nq = 2 + n + 2 * segs
    m_b, a, b, c = par[M_B], par[A], par[B], par[C]
    cs, sn, rear, front = work[_CS], work[_SN], work[_REAR], work[_FRONT]
    ux, uy, wx, wy = work[_UX], work[_UY], work[_WX], work[_WY]
    fx, fy = work[_FX], work[_FY]
    gxx, gxy, gyy = work[_GXX], work[_GXY], work[_GYY]
    fax, fay, gaxx, gaxy, gayy = work[_FAX], work[_FAY], work[_GAXX], work[_GAXY], work[_GAYY]
    vt, vn, st, snn = work[_VT], work[_VN], work[_ST], work[_SNN]
    sincos_into(q[2:2 + n], cs, sn)  # the prb model's vectorized polynomials (fast_model)
    for i in range(n):
        rear[i], front[i] = a, b
    for j in range(n - 1):
        col = stretch_column(j, n)
        if col >= 0:
            front[j] += 0.5 * q[col]
            rear[j + 1] += 0.5 * q[col]
    # the columns' two vectors u and w
    ux[0] = wx[0] = 1.0
    uy[0] = wy[0] = 0.0
    ux[1] = wx[1] = 0.0
    uy[1] = wy[1] = 1.0
    for mm in range(n):
        r = rear[mm] if mm >= 1 else 0.0
        ux[2 + mm], uy[2 + mm] = -r * sn[mm], r * cs[mm]
        wx[2 + mm], wy[2 + mm] = -(front[mm] + r) * sn[mm], (front[mm] + r) * cs[mm]
    for j in range(n - 1):
        col = stretch_column(j, n)
        if col >= 0:
            ux[col] = wx[col] = 0.5 * (cs[j] + cs[j + 1])
            uy[col] = wy[col] = 0.5 * (sn[j] + sn[j + 1])
    # forces at the centroids: velocity-product terms and friction, tail to head, with the
    # link velocities p_dot_{i+1} = p_dot_i + (e_dot_i / 2)(t_i + t_{i+1}) + f_i w_i n_i
    # + r_{i+1} w_{i+1} n_{i+1} and the accelerations' recursion of axial_model
    vx, vy = v[0], v[1]
    ax, ay = 0.0, 0.0
    mg, v_s, mu_n = m_b * par[G], par[V_S], par[MU_N]
    mu_sum = 0.5 * (par[MU_TF] + par[MU_TB])
    mu_dif = 0.5 * (par[MU_TF] - par[MU_TB])
    eta_t, eta_n = par[ETA_T], par[ETA_N]
    for i in range(n):
        if i > 0:
            col = stretch_column(i - 1, n)
            rate = 0.5 * v[col] if col >= 0 else 0.0
            for half in range(2):  # link i-1's front half, then link i's rear half
                mm = i - 1 + half
                lever = front[i - 1] if half == 0 else rear[i]
                om = v[2 + mm]
                vx += rate * cs[mm] - lever * om * sn[mm]
                vy += rate * sn[mm] + lever * om * cs[mm]
                ax += -lever * om * om * cs[mm] - 2.0 * rate * om * sn[mm]
                ay += -lever * om * om * sn[mm] + 2.0 * rate * om * cs[mm]
        fx[i], fy[i] = -m_b * ax, -m_b * ay
        vt[i] = cs[i] * vx + sn[i] * vy
        vn[i] = -sn[i] * vx + cs[i] * vy
    if friction_on:  # axial_model.friction_at, inline: its slope only when wanted
        # the smooth signs in a loop of their own: independent calls the processor overlaps
        # (as fast_model.forces_into does)
        for i in range(n):
            st[i] = fast_tanh(vt[i] / v_s)
            snn[i] = fast_tanh(vn[i] / v_s)
        for i in range(n):
            tx, ty = cs[i], sn[i]
            ft = -mg * (mu_sum * st[i] + mu_dif * st[i] * st[i]) - eta_t * vt[i]
            fn = -mg * mu_n * snn[i] - eta_n * vn[i]
            fx[i] += ft * tx - fn * ty
            fy[i] += ft * ty + fn * tx
            if want_damping:
                gt = max(mg * (mu_sum + 2.0 * mu_dif * st[i]) * (1.0 - st[i] * st[i]) / v_s,
                         0.0) + eta_t
                gn = mg * mu_n * (1.0 - snn[i] * snn[i]) / v_s + eta_n
                gxx[i] = gt * tx * tx + gn * ty * ty
                gxy[i] = (gt - gn) * tx * ty
                gyy[i] = gt * ty * ty + gn * tx * tx
    # suffix sums over the links after k: forces and friction slopes
    fax[n - 1] = fay[n - 1] = gaxx[n - 1] = gaxy[n - 1] = gayy[n - 1] = 0.0
    for k in range(n - 2, -1, -1):
        fax[k], fay[k] = fax[k + 1] + fx[k + 1], fay[k + 1] + fy[k + 1]
        gaxx[k] = gaxx[k + 1] + gxx[k + 1]
        gaxy[k] = gaxy[k + 1] + gxy[k + 1]
        gayy[k] = gayy[k + 1] + gyy[k + 1]
    for col in range(nq):
        s = column_start(col, n)
        Q[col] = ux[col] * fx[s] + uy[col] * fy[s] + wx[col] * fax[s] + wy[col] * fay[s]
    slope = want_damping and friction_on
    for c1 in range(nq):
        s1 = column_start(c1, n)
        u1x, u1y, w1x, w1y = ux[c1], uy[c1], wx[c1], wy[c1]
        for c2 in range(c1, nq):
            s2 = column_start(c2, n)
            # h_c(s) is u_c at the column's own start link, w_c after it
            if s1 == s2:
                s, h1x, h1y, h2x, h2y = s1, u1x, u1y, ux[c2], uy[c2]
            elif s1 > s2:
                s, h1x, h1y, h2x, h2y = s1, u1x, u1y, wx[c2], wy[c2]
            else:
                s, h1x, h1y, h2x, h2y = s2, w1x, w1y, ux[c2], uy[c2]
            ww = w1x * wx[c2] + w1y * wy[c2]
            M[c1, c2] = M[c2, c1] = m_b * (h1x * h2x + h1y * h2y + (n - 1 - s) * ww)
            if slope:
                d = h1x * (gxx[s] * h2x + gxy[s] * h2y) + h1y * (gxy[s] * h2x + gyy[s] * h2y)
                d += w1x * (gaxx[s] * wx[c2] + gaxy[s] * wy[c2]) \
                    + w1y * (gaxy[s] * wx[c2] + gayy[s] * wy[c2])
                Dmp[c1, c2] = Dmp[c2, c1] = -d
            elif want_damping:
                Dmp[c1, c2] = Dmp[c2, c1] = 0.0
    for i in range(n):
        M[2 + i, 2 + i] += par[J_B]
    add_springs(q, v, par, want_damping, Q, Dmp)
    # chambers along their chords: d D_k / d q on the segment's 3 angles and 2 stretches, the
    # columns 2 + r + a_ (a_ < 3) and e0 + a_ - 3
    for k in range(2 * segs):
        sigma = c if k % 2 == 0 else -c
        r = 3 * (k // 2)
        h = r + 2
        e0 = 2 + n + 2 * (k // 2)
        dx = front[r] * cs[r] + (rear[r + 1] + front[r + 1]) * cs[r + 1] + rear[h] * cs[h] \
            + b * cs[h] + a * cs[r] + sigma * (sn[r] - sn[h])
        dy = front[r] * sn[r] + (rear[r + 1] + front[r + 1]) * sn[r + 1] + rear[h] * sn[h] \
            + b * sn[h] + a * sn[r] + sigma * (cs[h] - cs[r])
        inv_length = 1.0 / math.sqrt(dx * dx + dy * dy)  # never near 0 or 1e150
        ex, ey = dx * inv_length, dy * inv_length
        # theta_r: f_r n_r + a n_r + sigma t_r; theta_{r+1}: w; theta_h: r_h n_h + b n_h
        # - sigma t_h; the stretches: w
        g0 = ex * (-(front[r] + a) * sn[r] + sigma * cs[r]) \
            + ey * ((front[r] + a) * cs[r] + sigma * sn[r])
        g1 = ex * wx[3 + r] + ey * wy[3 + r]
        g2 = ex * (-(rear[h] + b) * sn[h] - sigma * cs[h]) \
            + ey * ((rear[h] + b) * cs[h] - sigma * sn[h])
        g3 = ex * wx[e0] + ey * wy[e0]
        g4 = ex * wx[e0 + 1] + ey * wy[e0 + 1]
        rate = g0 * v[2 + r] + g1 * v[3 + r] + g2 * v[4 + r] + g3 * v[e0] + g4 * v[e0 + 1]
        ck = par[C_K + k]
        force = drive[k] - ck * rate
        Q[2 + r] += g0 * force
        Q[3 + r] += g1 * force
        Q[4 + r] += g2 * force
        Q[e0] += g3 * force
        Q[e0 + 1] += g4 * force
        if want_damping:
            gv = (g0, g1, g2, g3, g4)
            for a_ in range(5):
                ca = 2 + r + a_ if a_ < 3 else e0 + a_ - 3
                for b_ in range(5):
                    cb = 2 + r + b_ if b_ < 3 else e0 + b_ - 3
                    Dmp[ca, cb] -= ck * gv[a_] * gv[b_]


@njit(cache=True)
def mass_and_forces(q: np.ndarray, v: np.ndarray, drive: np.ndarray, par: np.ndarray,
                    friction_on: bool,
                    want_damping: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`mass_and_forces_into` returning (M, Q, Dmp): for tests and callers outside the loop."""
    nq = q.shape[0]
    M = np.empty((nq, nq))
    Q = np.empty(nq)
    Dmp = np.zeros((nq, nq))
    mass_and_forces_into(q, v, drive, par, friction_on, want_damping, M, Q, Dmp,
                         np.empty((WORK_ROWS, nq)))
    return M, Q, Dmp
