"""A tight-tolerance solve of the axial model, to measure its integrator against: SciPy's
Radau (or LSODA) on y = (q, q_dot) with the term-by-term equations (snake_sim.axial_model, not
the integrator's snake_sim.axial_fast) and the same drive functions, the valve drive piece by
piece between the gait's switches as snake_sim.reference does for the prb model. Slow: for
benchmarks.
"""

from __future__ import annotations

import itertools

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

from snake_msgs_py.contract import PA_PER_MPA
from snake_msgs_py.directions import gait_direction_of
from snake_msgs_py.waveform import edge_times, valve_pattern
from snake_sim import axial_integrator as ax_integ
from snake_sim import axial_model as am
from snake_sim.params import RobotParams
from snake_sim.simulate import SAMPLE_DT, Result, _params_for, _samples

DEFAULT_RTOL = 1e-8


@njit(cache=True)
def state_derivative(t: float, y: np.ndarray, dp: np.ndarray, par: np.ndarray) -> np.ndarray:
    """dy/dt for y = (q, q_dot) under the valve drive, friction on."""
    nq = y.shape[0] // 2
    q, v = y[:nq], y[nq:]
    segs = int(par[am.SEGMENTS])
    M, Q, _ = am.mass_and_forces(q, v, ax_integ.drive_forces(t, ax_integ.VALVES, dp, segs), par,
                                 True, False)
    out = np.empty(2 * nq)
    out[:nq] = v
    out[nq:] = np.linalg.solve(M, Q)
    return out


def reference_valves(pressure_mpa: float, duration: float, direction: str = "forward",
                     params: RobotParams | None = None, mode: str = "undulation",
                     rtol: float = DEFAULT_RTOL, method: str = "Radau") -> Result:
    """What `simulate.run_valves` computes under the axial model, solved to rtol."""
    p = _params_for(params or RobotParams(model="axial"), direction)
    par = am.pack_params(p)
    order = gait_direction_of(direction)
    n = _samples(duration)
    t = np.arange(n + 1) * SAMPLE_DT
    t_end = float(t[-1])
    edges = edge_times(0.0, t_end, p.period, p.shift_percent, order, p.segments)
    bounds = [0.0, *[float(e) for e in edges if e < t_end - 1e-12], t_end]
    setpoints = np.full(p.segments, pressure_mpa * PA_PER_MPA)
    w = -np.ones(2 * p.segments)
    pressure = np.zeros(p.segments)
    nq = am.n_coordinates(p.segments)
    y = np.concatenate([am.straight_state(p.segments), np.zeros(nq)])
    rows: list[np.ndarray] = []
    for t0, t1 in itertools.pairwise(bounds):
        valves = valve_pattern(t0 + 1e-9, p.period, p.shift_percent, order, mode, p.segments)
        dp = np.array([t0, p.chamber_lag, p.regulator_lag, p.k_A / PA_PER_MPA,
                       *[1.0 if s else -1.0 for s in valves], *w, *setpoints, *pressure])
        inside = t[(t >= t0 - 1e-12) & ((t < t1 - 1e-12) | (t1 == t_end))]
        times = np.append(inside, t1) if not len(inside) or inside[-1] < t1 else inside
        with np.errstate(over="ignore"):  # SciPy's difference Jacobian probes huge steps
            sol = solve_ivp(lambda tt, yy, dp=dp: state_derivative(tt, yy, dp, par), (t0, t1),
                            y, method=method, t_eval=times, rtol=rtol, atol=rtol * 1e-3)
        if not sol.success:
            raise RuntimeError(f"reference solve failed on [{t0:g}, {t1:g}] s: {sol.message}")
        ys = np.asarray(sol.y.T)
        rows.append(ys[:len(inside)])
        y = ys[-1]
        w, pressure = ax_integ.chamber_state(t1, dp, p.segments)
    q = np.concatenate(rows)[:, :nq]
    if q.shape[0] != n + 1:
        raise RuntimeError(f"reference sampled {q.shape[0]} rows, expected {n + 1}")
    info = {"drive": "valves", "pressure_MPa": float(pressure_mpa), "direction": direction,
            "mode": mode, "rtol": rtol, "method": method}
    return Result(t, q, p, info)
