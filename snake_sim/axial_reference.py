"""A tight-tolerance solve of the axial model, to measure its integrator against: SciPy's
Radau (or LSODA) on y = (q, q_dot) with the term-by-term equations (snake_sim.axial_model, not
the integrator's snake_sim.axial_fast) and the same drive functions; the valve drive piece by
piece between the gait's switches, by snake_sim.reference's pieces and solver. Slow: for
benchmarks.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from snake_msgs_py.contract import PA_PER_MPA
from snake_msgs_py.directions import gait_direction_of
from snake_msgs_py.waveform import actuator_phases, edge_times, valve_pattern
from snake_sim import axial_integrator as ax_integ
from snake_sim import axial_model as am
from snake_sim.params import RobotParams
from snake_sim.reference import DEFAULT_RTOL, pieces, solve_piece
from snake_sim.simulate import SAMPLE_DT, Result, _params_for, _samples


@njit(cache=True)
def state_derivative(t: float, y: np.ndarray, mode: int, dp: np.ndarray,
                     par: np.ndarray) -> np.ndarray:
    """dy/dt for y = (q, q_dot), friction on."""
    nq = y.shape[0] // 2
    q, v = y[:nq], y[nq:]
    segs = int(par[am.SEGMENTS])
    M, Q, _ = am.mass_and_forces(q, v, ax_integ.drive_forces(t, mode, dp, segs), par, True,
                                 False)
    out = np.empty(2 * nq)
    out[:nq] = v
    out[nq:] = np.linalg.solve(M, Q)
    return out


def reference_tanh(amplitude: float, duration: float, direction: str = "forward",
                   params: RobotParams | None = None, rtol: float = DEFAULT_RTOL,
                   method: str = "Radau") -> Result:
    """What `simulate.run_tanh` computes under the axial model, solved to rtol."""
    p = _params_for(params or RobotParams(model="axial"), direction)
    par = am.pack_params(p)
    phases = actuator_phases(p.shift_percent, gait_direction_of(direction), p.segments)
    dp = np.array([amplitude, p.epsilon, p.period, *phases], dtype=float)
    t = np.arange(_samples(duration) + 1) * SAMPLE_DT
    nq = am.n_coordinates(p.segments)
    y0 = np.concatenate([am.straight_state(p.segments), np.zeros(nq)])
    _, ys = solve_piece(lambda tt, y: state_derivative(tt, y, ax_integ.TANH, dp, par), y0, 0.0,
                        float(t[-1]), t, rtol, method)
    info = {"drive": "tanh", "amplitude_N": float(amplitude), "direction": direction,
            "rtol": rtol, "method": method}
    return Result(t, ys[:, :nq], p, info)


def reference_valves(pressure_mpa: float, duration: float, direction: str = "forward",
                     params: RobotParams | None = None, mode: str = "undulation",
                     rtol: float = DEFAULT_RTOL, method: str = "Radau") -> Result:
    """What `simulate.run_valves` computes under the axial model, solved to rtol."""
    p = _params_for(params or RobotParams(model="axial"), direction)
    par = am.pack_params(p)
    order = gait_direction_of(direction)
    t = np.arange(_samples(duration) + 1) * SAMPLE_DT
    edges = edge_times(0.0, float(t[-1]), p.period, p.shift_percent, order, p.segments)
    setpoints = np.full(p.segments, pressure_mpa * PA_PER_MPA)
    w = -np.ones(2 * p.segments)
    pressure = np.zeros(p.segments)
    nq = am.n_coordinates(p.segments)
    y = np.concatenate([am.straight_state(p.segments), np.zeros(nq)])
    rows: list[np.ndarray] = []
    for t0, t1, inside in pieces(t, edges):
        valves = valve_pattern(t0 + 1e-9, p.period, p.shift_percent, order, mode, p.segments)
        dp = np.array([t0, p.chamber_lag, p.regulator_lag, p.k_A / PA_PER_MPA,
                       *[1.0 if s else -1.0 for s in valves], *w, *setpoints, *pressure])

        def fun(tt: float, yy: np.ndarray, dp: np.ndarray = dp) -> np.ndarray:
            return state_derivative(tt, yy, ax_integ.VALVES, dp, par)
        y, ys = solve_piece(fun, y, t0, t1, inside, rtol, method)
        rows.append(ys)
        w, pressure = ax_integ.chamber_state(t1, dp, p.segments)
    q = np.concatenate(rows)[:, :nq]
    if q.shape[0] != len(t):
        raise RuntimeError(f"reference sampled {q.shape[0]} rows, expected {len(t)}")
    info = {"drive": "valves", "pressure_MPa": float(pressure_mpa), "direction": direction,
            "mode": mode, "rtol": rtol, "method": method}
    return Result(t, q, p, info)
