"""The axial model's M, Q and Dmp (snake_sim.axial_model) without building the Jacobians: what
the integrator evaluates four times a step.

Why it can: every column c of H_i is zero for links before a first link s_c, one vector u_c at
link s_c, and one vector w_c for every link after it. (x and y: s = 0, u = w = the unit
vectors; theta_m: s = m, u = r_m n_m, w = (f_m + r_m) n_m, with r_0 = 0 for the tail; the
stretch of soft joint j: s = j + 1, u = w = (t_j + t_{j+1}) / 2.) So a sum over links
sum_i h_c(i)^T X_i h_d(i) is one term at link s = max(s_c, s_d) plus w_c^T (sum_{i>s} X_i) w_d,
and suffix sums over the links give M, Q and the friction's Dmp in O(NQ^2) small products,
with no N x 2 x NQ array. `tests/unit/snake_sim/test_axial_fast.py` checks every entry
against axial_model's term-by-term form.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from snake_sim.axial_model import (
    C_K,
    SEGMENTS,
    add_springs,
    friction_at,
    half_lengths,
    stretch_column,
)
from snake_sim.model import J_B, M_B, A, B, C


@njit(cache=True)
def _columns(q: np.ndarray, n: int, nq: int, cs: np.ndarray, sn: np.ndarray, rear: np.ndarray,
             front: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """start (nq), u (nq x 2), w (nq x 2) of every column of the H_i (module docstring)."""
    start = np.zeros(nq, dtype=np.int64)
    u = np.zeros((nq, 2))
    w = np.zeros((nq, 2))
    u[0, 0] = w[0, 0] = 1.0
    u[1, 1] = w[1, 1] = 1.0
    for m in range(n):
        r = rear[m] if m >= 1 else 0.0
        start[2 + m] = m
        u[2 + m, 0], u[2 + m, 1] = -r * sn[m], r * cs[m]
        w[2 + m, 0], w[2 + m, 1] = -(front[m] + r) * sn[m], (front[m] + r) * cs[m]
    for j in range(n - 1):
        col = stretch_column(j, n)
        if col >= 0:
            start[col] = j + 1
            u[col, 0] = w[col, 0] = 0.5 * (cs[j] + cs[j + 1])
            u[col, 1] = w[col, 1] = 0.5 * (sn[j] + sn[j + 1])
    return start, u, w


@njit(cache=True, error_model="numpy")
def mass_and_forces(q: np.ndarray, v: np.ndarray, drive: np.ndarray, par: np.ndarray,
                    friction_on: bool,
                    want_damping: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M, Q, Dmp) of snake_sim.axial_model.mass_and_forces, by the columns' suffix sums."""
    segs = int(par[SEGMENTS])
    n = 3 * segs
    nq = q.shape[0]
    m_b, a, b, c = par[M_B], par[A], par[B], par[C]
    cs, sn = np.cos(q[2:2 + n]), np.sin(q[2:2 + n])
    rear, front = half_lengths(q, par)
    start, u, w = _columns(q, n, nq, cs, sn, rear, front)
    # link velocities and velocity-product accelerations, tail to head
    lv = np.zeros((n, 2))
    la = np.zeros((n, 2))
    run_v = np.zeros(2)  # sum of w_c v_c over the columns that started before this link
    for i in range(n):
        vx, vy = run_v[0], run_v[1]
        for col in range(nq):
            if start[col] == i:
                vx += u[col, 0] * v[col]
                vy += u[col, 1] * v[col]
                run_v[0] += w[col, 0] * v[col]
                run_v[1] += w[col, 1] * v[col]
        lv[i, 0], lv[i, 1] = vx, vy
    for i in range(n - 1):
        ax, ay = la[i, 0], la[i, 1]
        col = stretch_column(i, n)
        rate = 0.5 * v[col] if col >= 0 else 0.0
        for half in range(2):  # link i's front half, then link i + 1's rear half
            mm = i + half
            lever = front[i] if half == 0 else rear[i + 1]
            om = v[2 + mm]
            ax += -lever * om * om * cs[mm] - 2.0 * rate * om * sn[mm]
            ay += -lever * om * om * sn[mm] + 2.0 * rate * om * cs[mm]
        la[i + 1, 0], la[i + 1, 1] = ax, ay
    # forces at the centroids, and the friction's slope G_i (2 x 2 per link)
    f = np.empty((n, 2))
    Gl = np.zeros((n, 3))  # gxx, gxy, gyy
    for i in range(n):
        fx, fy = -m_b * la[i, 0], -m_b * la[i, 1]
        if friction_on:
            ffx, ffy, Gl[i, 0], Gl[i, 1], Gl[i, 2] = friction_at(cs[i], sn[i], lv[i, 0],
                                                                 lv[i, 1], par)
            fx += ffx
            fy += ffy
        f[i, 0], f[i, 1] = fx, fy
    # suffix sums over the links after k: forces, link counts, friction slopes
    f_after = np.zeros((n, 2))
    g_after = np.zeros((n, 3))
    for k in range(n - 2, -1, -1):
        for d in range(2):
            f_after[k, d] = f_after[k + 1, d] + f[k + 1, d]
        for d in range(3):
            g_after[k, d] = g_after[k + 1, d] + Gl[k + 1, d]
    Q = np.empty(nq)
    for col in range(nq):
        s = start[col]
        Q[col] = u[col, 0] * f[s, 0] + u[col, 1] * f[s, 1] \
            + w[col, 0] * f_after[s, 0] + w[col, 1] * f_after[s, 1]
    M = np.empty((nq, nq))
    Dmp = np.zeros((nq, nq))
    for c1 in range(nq):
        for c2 in range(c1, nq):
            s = max(start[c1], start[c2])
            h1x, h1y = (u[c1, 0], u[c1, 1]) if start[c1] == s else (w[c1, 0], w[c1, 1])
            h2x, h2y = (u[c2, 0], u[c2, 1]) if start[c2] == s else (w[c2, 0], w[c2, 1])
            ww = w[c1, 0] * w[c2, 0] + w[c1, 1] * w[c2, 1]
            M[c1, c2] = M[c2, c1] = m_b * (h1x * h2x + h1y * h2y + (n - 1 - s) * ww)
            if want_damping and friction_on:
                d = h1x * (Gl[s, 0] * h2x + Gl[s, 1] * h2y) + h1y * (Gl[s, 1] * h2x
                                                                   + Gl[s, 2] * h2y)
                d += w[c1, 0] * (g_after[s, 0] * w[c2, 0] + g_after[s, 1] * w[c2, 1]) \
                    + w[c1, 1] * (g_after[s, 1] * w[c2, 0] + g_after[s, 2] * w[c2, 1])
                Dmp[c1, c2] = Dmp[c2, c1] = -d
    for i in range(n):
        M[2 + i, 2 + i] += par[J_B]
    add_springs(q, v, par, want_damping, Q, Dmp)
    # chambers along their chords: d D_k / d q on the segment's 3 angles and 2 stretches
    cols = np.empty(5, dtype=np.int64)
    sx = np.empty(5)
    sy = np.empty(5)
    gvec = np.empty(5)
    for k in range(2 * segs):
        sigma = c if k % 2 == 0 else -c
        r = 3 * (k // 2)
        h = r + 2
        e0 = 2 + n + 2 * (k // 2)
        dx = front[r] * cs[r] + (rear[r + 1] + front[r + 1]) * cs[r + 1] + rear[h] * cs[h] \
            + b * cs[h] + a * cs[r] + sigma * (sn[r] - sn[h])
        dy = front[r] * sn[r] + (rear[r + 1] + front[r + 1]) * sn[r + 1] + rear[h] * sn[h] \
            + b * sn[h] + a * sn[r] + sigma * (cs[h] - cs[r])
        cols[0], cols[1], cols[2], cols[3], cols[4] = 2 + r, 3 + r, 2 + h, e0, e0 + 1
        # theta_r: f_r n_r + a n_r + sigma t_r; theta_{r+1}: w; theta_h: r_h n_h + b n_h - sigma t_h
        sx[0] = -(front[r] + a) * sn[r] + sigma * cs[r]
        sy[0] = (front[r] + a) * cs[r] + sigma * sn[r]
        sx[1], sy[1] = w[3 + r, 0], w[3 + r, 1]
        sx[2] = -(rear[h] + b) * sn[h] - sigma * cs[h]
        sy[2] = (rear[h] + b) * cs[h] - sigma * sn[h]
        sx[3], sy[3] = w[e0, 0], w[e0, 1]
        sx[4], sy[4] = w[e0 + 1, 0], w[e0 + 1, 1]
        length = math.hypot(dx, dy)
        ux, uy = dx / length, dy / length
        rate = 0.0
        for a_ in range(5):
            gvec[a_] = sx[a_] * ux + sy[a_] * uy
            rate += gvec[a_] * v[cols[a_]]
        ck = par[C_K + k]
        force = drive[k] - ck * rate
        for a_ in range(5):
            Q[cols[a_]] += gvec[a_] * force
        if want_damping:
            for a_ in range(5):
                for b_ in range(5):
                    Dmp[cols[a_], cols[b_]] -= ck * gvec[a_] * gvec[b_]
    return M, Q, Dmp
