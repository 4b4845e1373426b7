"""The axial model of docs/model.md ("The axial model"): the pseudo-rigid-body chain with a
stretch degree of freedom at every soft joint inside a segment, for a chain of 1..9 segments.

Why a separate module: the paper's model (snake_sim.model) has the robot's fixed sizes compiled
in; this one takes the number of segments S from its parameter array, so the paper's section
3.2 test (one actuator) and the three-segment robot run on the same equations.

Indices are 0-based. A chain of S segments has N = 3 S links (0 the tail), N - 1 joints and
2 S chambers (k = 2 s + side, side 0 left). Joint j is a soft joint inside segment j // 3 when
j % 3 < 2, and it stretches by e along the mean of its two links' tangents; joints with
j % 3 == 2 join two segments and stay pin joints. Coordinates:

    q = [x_0, y_0, theta_0 .. theta_{N-1}, e_0 .. e_{2S-1}]   (2 + N + 2 S numbers)

with e of soft joint j at q[2 + N + 2 (j // 3) + j % 3]. Everything is written with the
Jacobians H_i spelled out (readable, O(N * NQ^2) for M): at nine links that is cheap next to
the integrator's factorizations. Model parameters travel as one float array `par`
(`pack_params`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from snake_sim.fast_model import fast_tanh
from snake_sim.model import (
    ETA_N,
    ETA_T,
    J_B,
    M_B,
    MU_N,
    MU_TB,
    MU_TF,
    V_S,
    A,
    B,
    C,
    G,
    add_chain_joint_springs,
)
from snake_sim.params import RobotParams

# Layout of `par` beyond the prb model's first twelve scalars (snake_sim.model's indices).
K_AX, ZETA_AX, SEGMENTS = 12, 13, 14
C_K = 15  # then 2 S chamber dampers, N - 1 joint stiffnesses, N - 1 joint dampers


def pack_params(p: RobotParams) -> np.ndarray:
    """The parameter array the compiled functions take (its length follows p.segments)."""
    head = [p.m_b, p.a, p.b, p.c, p.g, p.mu_tf, p.mu_tb, p.mu_n, p.eta_t, p.eta_n, p.v_s,
            p.link_inertia, p.k_axial, p.zeta_axial, float(p.segments)]
    return np.array([*head, *p.c_k, *p.k_w, *p.zeta_w], dtype=float)


def n_coordinates(segments: int) -> int:
    """Length of q for a chain of `segments` segments."""
    return 2 + 3 * segments + 2 * segments


def straight_state(segments: int, p1: tuple[float, float] = (0.0, 0.0),
                   heading: float = 0.0) -> np.ndarray:
    """q of a straight, unstretched chain with its tail centroid at p1."""
    q = np.zeros(n_coordinates(segments))
    q[0], q[1] = p1
    q[2:2 + 3 * segments] = heading
    return q


@njit(cache=True)
def _sizes(par: np.ndarray) -> tuple[int, int, int]:
    """(S, N, NQ) of the chain `par` describes."""
    s = int(par[SEGMENTS])
    n = 3 * s
    return s, n, 2 + n + 2 * s


@njit(cache=True)
def stretch_column(j: int, n_links: int) -> int:
    """Column of joint j's stretch in q, or -1 for a joint between segments (no stretch)."""
    if j % 3 == 2:
        return -1
    return 2 + n_links + 2 * (j // 3) + j % 3


@njit(cache=True)
def link_columns(i: int, n_links: int, cols: np.ndarray) -> int:
    """Write the columns where H_i can be nonzero into cols; return how many: x, y, the angles
    of links 0..i and the stretches of the soft joints behind link i (contiguous in q)."""
    count = 0
    for col in range(3 + i):
        cols[count] = col
        count += 1
    for col in range(2 + n_links, 2 + n_links + 2 * (i // 3) + min(i % 3, 2)):
        cols[count] = col
        count += 1
    return count


@njit(cache=True)
def segment_columns(s: int, n_links: int, cols: np.ndarray) -> int:
    """Write the columns a chord of segment s depends on (its three angles and two
    stretches) into cols; return 5."""
    for m in range(3):
        cols[m] = 2 + 3 * s + m
    cols[3] = 2 + n_links + 2 * s
    cols[4] = cols[3] + 1
    return 5


@njit(cache=True)
def half_lengths(q: np.ndarray, par: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """rear[i], front[i]: link i's centroid to its rear and front joint, each lengthened by
    half the stretch of the soft joint there."""
    _, n, _ = _sizes(par)
    rear = np.full(n, par[A])
    front = np.full(n, par[B])
    for j in range(n - 1):
        col = stretch_column(j, n)
        if col >= 0:
            front[j] += 0.5 * q[col]
            rear[j + 1] += 0.5 * q[col]
    return rear, front


@njit(cache=True)
def link_positions(q: np.ndarray, par: np.ndarray) -> np.ndarray:
    """Centroids p_i (N x 2): p_{i+1} = p_i + front_i t_i + rear_{i+1} t_{i+1}."""
    _, n, _ = _sizes(par)
    rear, front = half_lengths(q, par)
    p = np.empty((n, 2))
    p[0, 0], p[0, 1] = q[0], q[1]
    for i in range(n - 1):
        th0, th1 = q[2 + i], q[3 + i]
        p[i + 1, 0] = p[i, 0] + front[i] * math.cos(th0) + rear[i + 1] * math.cos(th1)
        p[i + 1, 1] = p[i, 1] + front[i] * math.sin(th0) + rear[i + 1] * math.sin(th1)
    return p


@njit(cache=True)
def link_jacobians(q: np.ndarray, par: np.ndarray) -> np.ndarray:
    """H_i = d p_i / d q (N x 2 x NQ).

    Column theta_m: l_im n_m, l_im = front_m [m < i] + rear_m [1 <= m <= i]; column e_j of a
    soft joint j: (t_j + t_{j+1}) / 2 for every link i > j.
    """
    _, n, nq = _sizes(par)
    rear, front = half_lengths(q, par)
    cs, sn = np.cos(q[2:2 + n]), np.sin(q[2:2 + n])
    H = np.zeros((n, 2, nq))
    for i in range(n):
        H[i, 0, 0] = 1.0
        H[i, 1, 1] = 1.0
        for m in range(i + 1):
            lever = (front[m] if m < i else 0.0) + (rear[m] if m >= 1 else 0.0)
            H[i, 0, 2 + m] = -lever * sn[m]
            H[i, 1, 2 + m] = lever * cs[m]
        for j in range(i):
            col = stretch_column(j, n)
            if col >= 0:
                H[i, 0, col] = 0.5 * (cs[j] + cs[j + 1])
                H[i, 1, col] = 0.5 * (sn[j] + sn[j + 1])
    return H


@njit(cache=True)
def velocity_product_accelerations(q: np.ndarray, v: np.ndarray, par: np.ndarray) -> np.ndarray:
    """a_i = H_i' q_dot (N x 2): p_ddot_i = H_i q_ddot + a_i, by the chain's recursion
    a_{i+1} = a_i + sum over the two half links of (-l w^2 t + 2 l_dot w n)."""
    _, n, _ = _sizes(par)
    rear, front = half_lengths(q, par)
    rear_dot = np.zeros(n)
    front_dot = np.zeros(n)
    for j in range(n - 1):
        col = stretch_column(j, n)
        if col >= 0:
            front_dot[j] = 0.5 * v[col]
            rear_dot[j + 1] = 0.5 * v[col]
    acc = np.zeros((n, 2))
    for i in range(n - 1):
        ax, ay = acc[i, 0], acc[i, 1]
        for half in range(2):  # link i's front half, then link i + 1's rear half
            m = i + half
            lever = front[i] if half == 0 else rear[i + 1]
            rate = front_dot[i] if half == 0 else rear_dot[i + 1]
            w = v[2 + m]
            c, s = math.cos(q[2 + m]), math.sin(q[2 + m])
            ax += -lever * w * w * c - 2.0 * rate * w * s
            ay += -lever * w * w * s + 2.0 * rate * w * c
        acc[i + 1, 0], acc[i + 1, 1] = ax, ay
    return acc


@njit(cache=True)
def mass_matrix(par: np.ndarray, H: np.ndarray) -> np.ndarray:
    """M = sum_i m_b H_i^T H_i + J_b on every angle (positive definite: each stretch moves the
    links ahead of it, which no other coordinate does)."""
    _, n, nq = _sizes(par)
    M = np.zeros((nq, nq))
    for i in range(n):
        Hi = np.ascontiguousarray(H[i])
        M += par[M_B] * (Hi.T @ Hi)
        M[2 + i, 2 + i] += par[J_B]
    return M


@njit(cache=True)
def chords(q: np.ndarray, par: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Chamber chords D_k = P2 - P1 (2S x 2) and S_k = d D_k / d q (2S x 2 x NQ), as in the prb
    model: from the segment's rear tip, moved c to the chamber's side, to its front tip. The
    joints between segments do not stretch, so the tips stay a and b from the end centroids;
    the soft joints in between lengthen the chord through H."""
    segs, n, nq = _sizes(par)
    a, b, c = par[A], par[B], par[C]
    p = link_positions(q, par)
    D = np.empty((2 * segs, 2))
    S = np.zeros((2 * segs, 2, nq))
    for k in range(2 * segs):
        sigma = c if k % 2 == 0 else -c
        r = 3 * (k // 2)
        h = r + 2
        cr, sr = math.cos(q[2 + r]), math.sin(q[2 + r])
        ch, sh = math.cos(q[2 + h]), math.sin(q[2 + h])
        D[k, 0] = p[h, 0] - p[r, 0] + b * ch + a * cr + sigma * (sr - sh)
        D[k, 1] = p[h, 1] - p[r, 1] + b * sh + a * sr + sigma * (ch - cr)
        for col in range(2 + r, 3 + h):  # H_h - H_r: this segment's angles and stretches only
            S[k, 0, col] = H[h, 0, col] - H[r, 0, col]
            S[k, 1, col] = H[h, 1, col] - H[r, 1, col]
        for col in range(2 + n + 2 * (k // 2), 4 + n + 2 * (k // 2)):
            S[k, 0, col] = H[h, 0, col] - H[r, 0, col]
            S[k, 1, col] = H[h, 1, col] - H[r, 1, col]
        S[k, 0, 2 + h] += -b * sh - sigma * ch
        S[k, 1, 2 + h] += b * ch - sigma * sh
        S[k, 0, 2 + r] += -a * sr + sigma * cr
        S[k, 1, 2 + r] += a * cr + sigma * sr
    return D, S


@njit(cache=True)
def friction_at(tx: float, ty: float, vx: float, vy: float,
                par: np.ndarray) -> tuple[float, float, float, float, float]:
    """Ground friction on a link of tangent (tx, ty) whose centroid moves at (vx, vy): the
    force (fx, fy) of docs/model.md and its slope in the velocity, G = gt t t^T + gn n n^T, as
    (gxx, gxy, gyy)."""
    m, g, vs = par[M_B], par[G], par[V_S]
    mu_sum = 0.5 * (par[MU_TF] + par[MU_TB])
    mu_dif = 0.5 * (par[MU_TF] - par[MU_TB])
    vt = tx * vx + ty * vy
    vn = -ty * vx + tx * vy
    st = fast_tanh(vt / vs)
    sn = fast_tanh(vn / vs)
    ft = -m * g * (mu_sum * st + mu_dif * st * st) - par[ETA_T] * vt
    fn = -m * g * par[MU_N] * sn - par[ETA_N] * vn
    gt = m * g * (mu_sum + 2.0 * mu_dif * st) * (1.0 - st * st) / vs
    gt = max(gt, 0.0) + par[ETA_T]
    gn = m * g * par[MU_N] * (1.0 - sn * sn) / vs + par[ETA_N]
    return (ft * tx - fn * ty, ft * ty + fn * tx, gt * tx * tx + gn * ty * ty,
            (gt - gn) * tx * ty, gt * ty * ty + gn * tx * tx)


@njit(cache=True)
def add_springs(q: np.ndarray, v: np.ndarray, par: np.ndarray, want_damping: bool,
                Q: np.ndarray, Dmp: np.ndarray) -> None:
    """Add the joint springs and dampers, -J_w^T (k_w phi + zeta_w phi_dot), and the axial
    ones, -k_axial e - zeta_axial e_dot, to Q (and their slope in q_dot to Dmp). The joints
    are the paper's model's code (`model.add_chain_joint_springs`) on this chain's layout."""
    segs, n, nq = _sizes(par)
    kw, zw = C_K + 2 * segs, C_K + 2 * segs + n - 1
    add_chain_joint_springs(q, v, par, kw, zw, n - 1, want_damping, Q, Dmp)
    for col in range(2 + n, nq):
        Q[col] -= par[K_AX] * q[col] + par[ZETA_AX] * v[col]
        if want_damping:
            Dmp[col, col] -= par[ZETA_AX]


@njit(cache=True)
def generalized_forces(q: np.ndarray, v: np.ndarray, drive: np.ndarray, par: np.ndarray,
                       H: np.ndarray, friction_on: bool,
                       want_damping: bool) -> tuple[np.ndarray, np.ndarray]:
    """Q of M q_ddot = Q and Dmp = dQ/dq_dot of the dissipative terms, as the prb model's plus
    the axial springs and dampers: -k_axial e - zeta_axial e_dot on every stretch.

    `drive` holds the 2S chamber forces A_s w_k (N), along their chords as in the prb model.
    The axial springs' slope (-k_axial on each stretch) is what the integrator adds
    implicitly besides Dmp.
    """
    segs, n, nq = _sizes(par)
    m = par[M_B]
    Q = np.zeros(nq)
    Dmp = np.zeros((nq, nq))
    acc = velocity_product_accelerations(q, v, par)
    cols = np.empty(nq, dtype=np.int64)
    for i in range(n):
        count = link_columns(i, n, cols)
        fx, fy = -m * acc[i, 0], -m * acc[i, 1]
        if friction_on:
            vx, vy = 0.0, 0.0
            for a_ in range(count):
                col = cols[a_]
                vx += H[i, 0, col] * v[col]
                vy += H[i, 1, col] * v[col]
            ffx, ffy, gxx, gxy, gyy = friction_at(math.cos(q[2 + i]), math.sin(q[2 + i]), vx, vy,
                                                  par)
            fx += ffx
            fy += ffy
            if want_damping:
                for a_ in range(count):
                    r = cols[a_]
                    b0 = gxx * H[i, 0, r] + gxy * H[i, 1, r]
                    b1 = gxy * H[i, 0, r] + gyy * H[i, 1, r]
                    for b_ in range(count):
                        col = cols[b_]
                        Dmp[r, col] -= b0 * H[i, 0, col] + b1 * H[i, 1, col]
        for a_ in range(count):
            col = cols[a_]
            Q[col] += H[i, 0, col] * fx + H[i, 1, col] * fy
    add_springs(q, v, par, want_damping, Q, Dmp)
    D, S = chords(q, par, H)
    gvec = np.empty(5)
    for k in range(2 * segs):
        count = segment_columns(k // 2, n, cols)
        length = math.hypot(D[k, 0], D[k, 1])
        ux, uy = D[k, 0] / length, D[k, 1] / length
        rate = 0.0
        for a_ in range(count):
            col = cols[a_]
            gvec[a_] = S[k, 0, col] * ux + S[k, 1, col] * uy
            rate += gvec[a_] * v[col]
        ck = par[C_K + k]
        f = drive[k] - ck * rate
        for a_ in range(count):
            Q[cols[a_]] += gvec[a_] * f
        if want_damping:
            for a_ in range(count):
                for b_ in range(count):
                    Dmp[cols[a_], cols[b_]] -= ck * gvec[a_] * gvec[b_]
    return Q, Dmp


@njit(cache=True)
def mass_and_forces(q: np.ndarray, v: np.ndarray, drive: np.ndarray, par: np.ndarray,
                    friction_on: bool,
                    want_damping: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M, Q, Dmp) at one state: what the integrator evaluates at each stage."""
    H = link_jacobians(q, par)
    Q, Dmp = generalized_forces(q, v, drive, par, H, friction_on, want_damping)
    return mass_matrix(par, H), Q, Dmp


@njit(cache=True)
def energy(q: np.ndarray, v: np.ndarray, par: np.ndarray) -> float:
    """Kinetic energy plus the joint springs' and the axial springs' (J)."""
    segs, n, nq = _sizes(par)
    M = mass_matrix(par, link_jacobians(q, par))
    e = 0.5 * (v @ (M @ v))
    for j in range(n - 1):
        phi = q[3 + j] - q[2 + j]
        e += 0.5 * par[C_K + 2 * segs + j] * phi * phi
    for col in range(2 + n, nq):
        e += 0.5 * par[K_AX] * q[col] * q[col]
    return float(e)


@njit(cache=True)
def momenta(q: np.ndarray, v: np.ndarray, par: np.ndarray) -> tuple[float, float, float]:
    """Linear momentum (x, y) and angular momentum about the origin of the whole chain: the
    link velocities H_i q_dot, summed with the links' mass and their moments."""
    _, n, _ = _sizes(par)
    m = par[M_B]
    p = link_positions(q, par)
    H = link_jacobians(q, par)
    vel = np.empty((n, 2))
    for i in range(n):
        vel[i, 0] = np.dot(H[i, 0], v)
        vel[i, 1] = np.dot(H[i, 1], v)
    moment = np.sum(p[:, 0] * vel[:, 1] - p[:, 1] * vel[:, 0])
    return (m * float(np.sum(vel[:, 0])), m * float(np.sum(vel[:, 1])),
            m * float(moment) + par[J_B] * float(np.sum(v[2:2 + n])))
