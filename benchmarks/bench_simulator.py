"""Simulator speed and accuracy; prints figures (targets from the simulator issue).

1. Wall seconds per simulated second of a 60 s forward run at A = 20 N, default settings, on
   one core (target <= 0.01).
2. That run's speed against the same equations solved by SciPy's Radau at rtol 1e-8
   (target: within 1 %), and against other steps of the same integrator.
3. Wall time of the default sweep, 2 directions x 8 amplitudes x 20 s (target <= 20 s).

Run: python benchmarks/bench_simulator.py [--quick]   (--quick skips the Radau reference)
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from scipy.integrate import solve_ivp

from snake_sim import integrator as integ
from snake_sim import model
from snake_sim.gait import actuator_phases
from snake_sim.metrics import undulation_speed
from snake_sim.params import RobotParams
from snake_sim.simulate import SAMPLE_DT, run_tanh
from snake_sim.sweep import sweep

AMPLITUDE, DURATION = 20.0, 60.0


def reference_speed(rtol: float) -> tuple[float, float]:
    """Speed from SciPy Radau on y = (q, q_dot), q_ddot = M^-1 Q; returns (speed, wall s)."""
    par = model.pack_params(RobotParams())
    coef = model.lever_arms(par[model.A], par[model.B])
    dp = np.array([AMPLITUDE, 2.0, 2.0, *actuator_phases(33.0)])

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        q, v = y[:11], y[11:]
        H = model.link_jacobians(q, par, coef)
        Q, _ = model.generalized_forces(q, v, integ.drive_forces(t, integ.TANH, dp), par, coef,
                                        H, True, False)
        return np.concatenate([v, np.linalg.solve(model.mass_matrix(par, H), Q)])

    t_eval = np.arange(round(DURATION / SAMPLE_DT) + 1) * SAMPLE_DT
    y0 = np.concatenate([model.straight_state(), np.zeros(11)])
    start = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, DURATION), y0, method="Radau", t_eval=t_eval, rtol=rtol,
                    atol=rtol * 1e-3)
    wall = time.perf_counter() - start
    p = np.stack([model.link_positions(q, par) for q in sol.y[:11].T])
    return undulation_speed(t_eval, p.mean(axis=1), p[:, 0], p[:, -1], 2.0), wall


def timed_run(dt: float, repeats: int = 3) -> tuple[float, float]:
    best = np.inf
    speed = np.nan
    for _ in range(repeats):
        start = time.perf_counter()
        speed = run_tanh(AMPLITUDE, DURATION, dt=dt).speed_m_s
        best = min(best, time.perf_counter() - start)
    return speed, best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the Radau reference")
    args = parser.parse_args()

    run_tanh(AMPLITUDE, 6.0)  # compile (or load numba's cache) outside the timings
    cores = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(cores)})
    speed, wall = timed_run(1e-3)
    os.sched_setaffinity(0, cores)
    print(f"60 s forward run, A = 20 N, dt = 1 ms, one core: {wall:.3f} s wall, "
          f"{wall / DURATION:.4f} wall-s per simulated s (target <= 0.01); "
          f"speed {speed * 100:.4f} cm/s")

    steps = {dt: timed_run(dt, 1)[0] for dt in (2e-3, 5e-4, 1e-4)}
    if not args.quick:
        ref, ref_wall = reference_speed(1e-8)
        print(f"reference: SciPy Radau rtol 1e-8, {ref_wall:.1f} s wall: "
              f"speed {ref * 100:.5f} cm/s")
        for dt, s in [(1e-3, speed), *steps.items()]:
            print(f"  dt = {dt * 1e3:g} ms: speed {s * 100:.5f} cm/s, "
                  f"error {abs(s - ref) / abs(ref) * 100:.3f} % (target < 1 % at 1 ms)")
    else:
        for dt, s in steps.items():
            print(f"  dt = {dt * 1e3:g} ms: speed {s * 100:.5f} cm/s")

    start = time.perf_counter()
    points = sweep(jobs=len(cores))
    wall = time.perf_counter() - start
    print(f"default sweep, {len(points)} runs x 20 s on {len(cores)} cores: {wall:.1f} s wall "
          f"(target <= 20 s)")


if __name__ == "__main__":
    main()
