"""A tight-tolerance solve of the same equations, to measure the integrator against.

SciPy's Radau IIA (order 5, error-controlled; or LSODA, `method`) on y = (q, q_dot), q_ddot =
M(q)^-1 Q(q, q_dot, t), with the model written term by term (`model.generalized_forces` and
`model.mass_matrix`, not the integrator's fast path) and the same drive functions. The valve
drive is solved piece by piece between the gait's switching times, so no step of the reference
straddles a switch; each piece starts from the chamber and regulator state at its switching
time, as `ValveSnake` does. Slow (Radau: seconds of wall time per simulated second; LSODA, whose
loop is compiled, a few times faster): for tests and benchmarks.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

from snake_msgs_py.contract import PA_PER_MPA
from snake_msgs_py.directions import gait_direction_of
from snake_msgs_py.waveform import actuator_phases, edge_times, valve_pattern
from snake_sim import integrator as integ
from snake_sim import model
from snake_sim.params import N_ACTUATORS, N_SEGMENTS, RobotParams
from snake_sim.simulate import SAMPLE_DT, Result, _params_for, _samples

DEFAULT_RTOL = 1e-8


@njit(cache=True)
def state_derivative(t: float, y: np.ndarray, mode: int, dp: np.ndarray, par: np.ndarray,
                     coef: np.ndarray) -> np.ndarray:
    """dy/dt for y = (q, q_dot), friction on."""
    q, v = y[:model.NQ], y[model.NQ:]
    H = model.link_jacobians(q, par, coef)
    Q, _ = model.generalized_forces(q, v, integ.drive_forces(t, mode, dp), par, coef, H, True,
                                    False)
    out = np.empty(2 * model.NQ)
    out[:model.NQ] = v
    out[model.NQ:] = np.linalg.solve(model.mass_matrix(par, H), Q)
    return out


def solve_piece(fun: Callable[[float, np.ndarray], np.ndarray], y0: np.ndarray, t0: float,
                t1: float, t_eval: np.ndarray, rtol: float,
                method: str) -> tuple[np.ndarray, np.ndarray]:
    """(y at t1, y at each of t_eval) of y' = fun(t, y) over one smooth piece [t0, t1]; t_eval
    within it. Shared with the axial model's reference (snake_sim.axial_reference)."""
    times = np.append(t_eval, t1) if not len(t_eval) or t_eval[-1] < t1 else t_eval
    with np.errstate(over="ignore"):  # SciPy's difference Jacobian probes huge steps
        sol = solve_ivp(fun, (t0, t1), y0, method=method, t_eval=times, rtol=rtol,
                        atol=rtol * 1e-3)
    if not sol.success:
        raise RuntimeError(f"reference solve failed on [{t0:g}, {t1:g}] s: {sol.message}")
    ys = np.asarray(sol.y.T)
    return ys[-1], ys[:len(t_eval)]


def pieces(t: np.ndarray,
           edges: Sequence[float] | np.ndarray) -> list[tuple[float, float, np.ndarray]]:
    """The smooth pieces [t0, t1] of a valve run sampled at t, between its switching times
    `edges`, each with its samples in [t0, t1) (the last piece also takes t1)."""
    t_end = float(t[-1])
    bounds = [0.0, *[float(e) for e in edges if e < t_end - 1e-12], t_end]
    return [(t0, t1, t[(t >= t0 - 1e-12) & ((t < t1 - 1e-12) | (t1 == t_end))])
            for t0, t1 in itertools.pairwise(bounds)]


def reference_tanh(amplitude: float, duration: float, direction: str = "forward",
                   params: RobotParams | None = None, rtol: float = DEFAULT_RTOL,
                   method: str = "Radau") -> Result:
    """What `run_tanh` computes, solved to rtol by SciPy's `method`."""
    p = _params_for(params or RobotParams(), direction)
    par = model.pack_params(p)
    coef = model.lever_arms(p.a, p.b)
    dp = integ.tanh_drive_params(amplitude, p.epsilon, p.period,
                                 actuator_phases(p.shift_percent, gait_direction_of(direction)))
    n = _samples(duration)
    t = np.arange(n + 1) * SAMPLE_DT
    y0 = np.concatenate([model.straight_state(), np.zeros(model.NQ)])
    _, ys = solve_piece(lambda tt, y: state_derivative(tt, y, integ.TANH, dp, par, coef), y0,
                        0.0, float(t[-1]), t, rtol, method)
    info = {"drive": "tanh", "amplitude_N": float(amplitude), "direction": direction,
            "rtol": rtol, "method": method}
    return Result(t, ys[:, :model.NQ], p, info)


def reference_valves(pressure_mpa: float, duration: float, direction: str = "forward",
                     params: RobotParams | None = None, rtol: float = DEFAULT_RTOL,
                     method: str = "Radau") -> Result:
    """What `run_valves` computes, solved to rtol by SciPy's `method` piece by piece between
    the switches."""
    p = _params_for(params or RobotParams(), direction)
    par = model.pack_params(p)
    coef = model.lever_arms(p.a, p.b)
    order = gait_direction_of(direction)
    n = _samples(duration)
    t = np.arange(n + 1) * SAMPLE_DT
    edges = edge_times(0.0, float(t[-1]), p.period, p.shift_percent, order)
    setpoints = np.full(N_SEGMENTS, pressure_mpa * PA_PER_MPA)
    w = -np.ones(N_ACTUATORS)
    pressure = np.zeros(N_SEGMENTS)
    y = np.concatenate([model.straight_state(), np.zeros(model.NQ)])
    rows: list[np.ndarray] = []
    for t0, t1, inside in pieces(t, edges):
        valves = valve_pattern(t0 + 1e-9, p.period, p.shift_percent, order)
        targets = [1.0 if s else -1.0 for s in valves]
        dp = np.array([t0, p.chamber_lag, p.regulator_lag, p.k_A / PA_PER_MPA, *targets, *w,
                       *setpoints, *pressure])

        def fun(tt: float, yy: np.ndarray, dp: np.ndarray = dp) -> np.ndarray:
            return state_derivative(tt, yy, integ.VALVES, dp, par, coef)
        y_end, ys = solve_piece(fun, y, t0, t1, inside, rtol, method)
        rows.append(ys)
        y = y_end
        w, pressure = integ.chamber_state(t1, dp)
    q = np.concatenate(rows)[:, :model.NQ]
    if q.shape[0] != n + 1:
        raise RuntimeError(f"reference sampled {q.shape[0]} rows, expected {n + 1}")
    info = {"drive": "valves", "pressure_MPa": float(pressure_mpa), "direction": direction,
            "rtol": rtol, "method": method}
    return Result(t, q, p, info)

