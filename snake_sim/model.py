"""The pseudo-rigid-body model of docs/model.md, written term by term: kinematics, Jacobians
and generalized forces.

This is the readable model: each function follows one equation of model.md, with the link
Jacobians H_i written out (O(links^2) per term). The integrator runs `fast_model` instead, the
same equations by the chain's recursions; the tests hold the two equal to 1e-12, and the
reference solve (`reference.py`) integrates this one. Compiled by numba so that the reference
and the tests are not slow; everything is callable from Python (the tests check each Jacobian
against finite differences of the kinematics).

Indices are 0-based: q = [x_1, y_1, theta_1 .. theta_9] has theta of link i at q[2 + i];
link 0 is the tail. Actuator k = 2 s + side (segment s = 0 tail .. 2 head, side 0 left).
Model parameters travel as one float array `par`, indexed by the constants below.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from snake_sim.params import N_ACTUATORS, N_JOINTS, N_LINKS, RobotParams

NQ = 2 + N_LINKS

# Layout of the parameter array `par`.
M_B, A, B, C, G, MU_TF, MU_TB, MU_N, ETA_T, ETA_N, V_S, J_B = range(12)
C_K = 12                     # 6 actuator dampers
K_W = C_K + N_ACTUATORS      # 8 joint stiffnesses
ZETA_W = K_W + N_JOINTS      # 8 joint dampers
N_PAR = ZETA_W + N_JOINTS


def pack_params(p: RobotParams) -> np.ndarray:
    """The parameter array the compiled functions take."""
    par = np.empty(N_PAR)
    par[:J_B + 1] = [p.m_b, p.a, p.b, p.c, p.g, p.mu_tf, p.mu_tb, p.mu_n, p.eta_t, p.eta_n,
                     p.v_s, p.link_inertia]
    par[C_K:K_W] = p.c_k
    par[K_W:ZETA_W] = p.k_w
    par[ZETA_W:] = p.zeta_w
    return par


def straight_state(p1: tuple[float, float] = (0.0, 0.0), heading: float = 0.0) -> np.ndarray:
    """q of a straight robot with its tail centroid at p1, pointing along `heading`."""
    q = np.zeros(NQ)
    q[0], q[1] = p1
    q[2:] = heading
    return q


@njit(cache=True)
def lever_arms(a: float, b: float) -> np.ndarray:
    """coef[i, m]: how fast link i's centroid moves along n_m when theta_m turns.

    p_i = p_1 + sum_{j<i} (b t_j + a t_{j+1}), so d p_i / d theta_m = coef[i, m] n_m.
    """
    coef = np.zeros((N_LINKS, N_LINKS))
    for i in range(N_LINKS):
        for m in range(N_LINKS):
            if m < i:
                coef[i, m] += b
            if 1 <= m <= i:
                coef[i, m] += a
    return coef


@njit(cache=True)
def link_positions(q: np.ndarray, par: np.ndarray) -> np.ndarray:
    """Centroids p_i (9 x 2)."""
    a, b = par[A], par[B]
    p = np.empty((N_LINKS, 2))
    p[0, 0], p[0, 1] = q[0], q[1]
    for i in range(1, N_LINKS):
        th0, th1 = q[1 + i], q[2 + i]
        p[i, 0] = p[i - 1, 0] + b * math.cos(th0) + a * math.cos(th1)
        p[i, 1] = p[i - 1, 1] + b * math.sin(th0) + a * math.sin(th1)
    return p


@njit(cache=True)
def link_jacobians(q: np.ndarray, par: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """H_i = d p_i / d q (9 x 2 x 11): link velocities are H_i q_dot."""
    H = np.zeros((N_LINKS, 2, NQ))
    for m in range(N_LINKS):
        cm, sm = math.cos(q[2 + m]), math.sin(q[2 + m])
        for i in range(m, N_LINKS):
            H[i, 0, 2 + m] = -coef[i, m] * sm
            H[i, 1, 2 + m] = coef[i, m] * cm
    for i in range(N_LINKS):
        H[i, 0, 0] = 1.0
        H[i, 1, 1] = 1.0
    return H


@njit(cache=True)
def joint_angles(q: np.ndarray) -> np.ndarray:
    """phi_j = theta_{j+1} - theta_j (8)."""
    phi = np.empty(N_JOINTS)
    for j in range(N_JOINTS):
        phi[j] = q[3 + j] - q[2 + j]
    return phi


def joint_jacobian() -> np.ndarray:
    """J_w = d phi / d q (8 x 11), constant."""
    Jw = np.zeros((N_JOINTS, NQ))
    for j in range(N_JOINTS):
        Jw[j, 2 + j] = -1.0
        Jw[j, 3 + j] = 1.0
    return Jw


@njit(cache=True)
def chords(q: np.ndarray, par: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Actuator chords D_k = P2 - P1 (6 x 2) and their Jacobians S_k = d D_k / d q (6 x 2 x 11).

    P1 = p_r - a t_r + sigma c n_r at the segment's rear, P2 = p_h + b t_h + sigma c n_h at its
    front; sigma = +1 on the left, -1 on the right.
    """
    a, b, c = par[A], par[B], par[C]
    D = np.empty((N_ACTUATORS, 2))
    S = np.zeros((N_ACTUATORS, 2, NQ))
    cos_th = np.empty(N_LINKS)
    sin_th = np.empty(N_LINKS)
    for i in range(N_LINKS):
        cos_th[i], sin_th[i] = math.cos(q[2 + i]), math.sin(q[2 + i])
    for k in range(N_ACTUATORS):
        s = k // 2
        sigma = 1.0 if k % 2 == 0 else -1.0
        r, h = 3 * s, 3 * s + 2
        cr, sr = cos_th[r], sin_th[r]
        ch, sh = cos_th[h], sin_th[h]
        # p_h - p_r from the links in between
        dx, dy = 0.0, 0.0
        for j in range(r, h):
            dx += b * cos_th[j] + a * cos_th[j + 1]
            dy += b * sin_th[j] + a * sin_th[j + 1]
        D[k, 0] = dx + b * ch + a * cr + sigma * c * (-sh + sr)
        D[k, 1] = dy + b * sh + a * sr + sigma * c * (ch - cr)
        # p_h - p_r depends on theta_r .. theta_h only: the other columns of S_k are zero
        for col in range(2 + r, 3 + h):
            S[k, 0, col] = H[h, 0, col] - H[r, 0, col]
            S[k, 1, col] = H[h, 1, col] - H[r, 1, col]
        # d/dtheta_h of (b t_h + sigma c n_h) and d/dtheta_r of (a t_r - sigma c n_r)
        S[k, 0, 2 + h] += -b * sh - sigma * c * ch
        S[k, 1, 2 + h] += b * ch - sigma * c * sh
        S[k, 0, 2 + r] += -a * sr + sigma * c * cr
        S[k, 1, 2 + r] += a * cr + sigma * c * sr
    return D, S


@njit(cache=True)
def mass_matrix(par: np.ndarray, H: np.ndarray) -> np.ndarray:
    """M = sum_i m_b H_i^T H_i + J_b e_i^T e_i."""
    m = par[M_B]
    M = np.zeros((NQ, NQ))
    for i in range(N_LINKS):
        top = 3 + i  # H_i is zero beyond column 2 + i
        for r in range(top):
            hr0, hr1 = H[i, 0, r], H[i, 1, r]
            for col in range(r, top):
                M[r, col] += m * (hr0 * H[i, 0, col] + hr1 * H[i, 1, col])
        M[2 + i, 2 + i] += par[J_B]
    for r in range(NQ):
        for col in range(r):
            M[r, col] = M[col, r]
    return M


@njit(cache=True, inline="always")  # inlined: the callers' constants unroll its loop
def add_chain_joint_springs(q: np.ndarray, v: np.ndarray, par: np.ndarray, k_w: int,
                            zeta_w: int, joints: int, want_damping: bool, Q: np.ndarray,
                            Dmp: np.ndarray) -> None:
    """Add the springs and dampers of a chain's `joints` joints, -J_w^T (k phi + zeta phi_dot),
    to Q and (if want_damping) their slope -J_w^T zeta J_w to Dmp.

    Joint j joins links j and j + 1 (angles q[2 + j], q[3 + j]); its stiffness is
    par[k_w + j] and its damper par[zeta_w + j]. Written once for every model: the paper's
    (`add_joint_springs`, which `fast_model` takes as it is) and the axial one, whose chain
    length and parameter layout follow its segment count.
    """
    for j in range(joints):
        zeta = par[zeta_w + j]
        fw = par[k_w + j] * (q[3 + j] - q[2 + j]) + zeta * (v[3 + j] - v[2 + j])
        Q[2 + j] += fw
        Q[3 + j] -= fw
        if want_damping:
            Dmp[2 + j, 2 + j] -= zeta
            Dmp[3 + j, 3 + j] -= zeta
            Dmp[2 + j, 3 + j] += zeta
            Dmp[3 + j, 2 + j] += zeta


@njit(cache=True)
def add_joint_springs(q: np.ndarray, v: np.ndarray, par: np.ndarray, want_damping: bool,
                      Q: np.ndarray, Dmp: np.ndarray) -> None:
    """The paper's robot's joint springs and dampers (its eight joints, `pack_params`'s
    layout), added to Q and (if want_damping) Dmp by `add_chain_joint_springs`."""
    add_chain_joint_springs(q, v, par, K_W, ZETA_W, N_JOINTS, want_damping, Q, Dmp)


@njit(cache=True)
def generalized_forces(q: np.ndarray, v: np.ndarray, drive: np.ndarray, par: np.ndarray,
                       coef: np.ndarray, H: np.ndarray, friction_on: bool,
                       want_damping: bool) -> tuple[np.ndarray, np.ndarray]:
    """Right-hand side Q of M q_ddot = Q, and Dmp = dQ/dq_dot from the dissipative terms.

    Q = -C(q, q_dot) q_dot - J_w^T F_w + f + u, with `drive` the six actuator forces A w_k (N).
    Dmp (negative semi-definite) is what the integrator treats implicitly: joint dampers,
    friction (its smooth sign is steep: m g mu / v_s) and actuator dampers.
    """
    m, g = par[M_B], par[G]
    Q = np.zeros(NQ)
    Dmp = np.zeros((NQ, NQ))
    cos_th = np.empty(N_LINKS)
    sin_th = np.empty(N_LINKS)
    for i in range(N_LINKS):
        cos_th[i], sin_th[i] = math.cos(q[2 + i]), math.sin(q[2 + i])
    # centripetal terms: p_ddot_i = H_i q_ddot + a_i, a_i = -sum_m coef[i,m] theta_dot_m^2 t_m
    for i in range(N_LINKS):
        ax, ay = 0.0, 0.0
        for mm in range(i + 1):
            w2 = coef[i, mm] * v[2 + mm] * v[2 + mm]
            ax -= w2 * cos_th[mm]
            ay -= w2 * sin_th[mm]
        for col in range(3 + i):
            Q[col] -= m * (H[i, 0, col] * ax + H[i, 1, col] * ay)
    # ground friction at each centroid
    if friction_on:
        mu_sum = 0.5 * (par[MU_TF] + par[MU_TB])
        mu_dif = 0.5 * (par[MU_TF] - par[MU_TB])
        vs = par[V_S]
        for i in range(N_LINKS):
            top = 3 + i
            vx, vy = 0.0, 0.0
            for col in range(top):
                vx += H[i, 0, col] * v[col]
                vy += H[i, 1, col] * v[col]
            tx, ty = cos_th[i], sin_th[i]
            vt = tx * vx + ty * vy
            vn = -ty * vx + tx * vy
            st = math.tanh(vt / vs)
            sn = math.tanh(vn / vs)
            ft = -m * g * (mu_sum * st + mu_dif * st * st) - par[ETA_T] * vt
            fn = -m * g * par[MU_N] * sn - par[ETA_N] * vn
            fx = ft * tx - fn * ty
            fy = ft * ty + fn * tx
            for col in range(top):
                Q[col] += H[i, 0, col] * fx + H[i, 1, col] * fy
            if want_damping:
                gt = m * g * (mu_sum + 2.0 * mu_dif * st) * (1.0 - st * st) / vs
                gt = max(gt, 0.0) + par[ETA_T]
                gn = m * g * par[MU_N] * (1.0 - sn * sn) / vs + par[ETA_N]
                # 2x2 G = gt t t^T + gn n n^T
                gxx = gt * tx * tx + gn * ty * ty
                gxy = (gt - gn) * tx * ty
                gyy = gt * ty * ty + gn * tx * tx
                for r in range(top):
                    b0 = gxx * H[i, 0, r] + gxy * H[i, 1, r]
                    b1 = gxy * H[i, 0, r] + gyy * H[i, 1, r]
                    for col in range(top):
                        Dmp[r, col] -= b0 * H[i, 0, col] + b1 * H[i, 1, col]
    add_joint_springs(q, v, par, want_damping, Q, Dmp)
    # actuators: drive and damper along the chord, S_k^T u_k (F_k - c_k u_k . D_dot_k)
    # (S_k is nonzero only in the columns of its segment's three angles, 2 + 3 s .. 4 + 3 s)
    D, S = chords(q, par, H)
    gvec = np.empty(NQ)
    for k in range(N_ACTUATORS):
        first, stop = 2 + 3 * (k // 2), 5 + 3 * (k // 2)
        length = math.hypot(D[k, 0], D[k, 1])
        ux, uy = D[k, 0] / length, D[k, 1] / length
        rate = 0.0
        for col in range(first, stop):
            gvec[col] = S[k, 0, col] * ux + S[k, 1, col] * uy
            rate += gvec[col] * v[col]
        ck = par[C_K + k]
        f = drive[k] - ck * rate
        for col in range(first, stop):
            Q[col] += gvec[col] * f
        if want_damping:
            for r in range(first, stop):
                for col in range(first, stop):
                    Dmp[r, col] -= ck * gvec[r] * gvec[col]
    return Q, Dmp


@njit(cache=True)
def kinetic_energy(v: np.ndarray, M: np.ndarray) -> float:
    return float(0.5 * (v @ (M @ v)))


@njit(cache=True)
def spring_energy(q: np.ndarray, par: np.ndarray) -> float:
    e = 0.0
    for j in range(N_JOINTS):
        phi = q[3 + j] - q[2 + j]
        e += 0.5 * par[K_W + j] * phi * phi
    return e


@njit(cache=True)
def momenta(q: np.ndarray, v: np.ndarray, par: np.ndarray,
            H: np.ndarray) -> tuple[float, float, float]:
    """Linear momentum (x, y) and angular momentum about the origin of the whole robot."""
    m = par[M_B]
    p = link_positions(q, par)
    px, py, L = 0.0, 0.0, 0.0
    for i in range(N_LINKS):
        vx, vy = 0.0, 0.0
        for col in range(NQ):
            vx += H[i, 0, col] * v[col]
            vy += H[i, 1, col] * v[col]
        px += m * vx
        py += m * vy
        L += m * (p[i, 0] * vy - p[i, 1] * vx) + par[J_B] * v[2 + i]
    return px, py, L
