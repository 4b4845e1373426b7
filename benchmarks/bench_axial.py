"""The axial model's cost and step accuracy next to the prb model's; prints figures.

1. Cost: CPU seconds per simulated second of the valve drive (0.55 MPa, 20 s runs) under the
   prb model (1 ms) and the axial model (three segments) at fixed steps of the prb model's
   1 ms, at its default (error-controlled steps, snake_sim.axial_snake.AXIAL_DEFAULT_DT, method
   axial_integrator.TABLEAU) and at the fixed step before it (ROS34PW3 at 0.625 ms),
   interleaved in one process, and the ratios; the controlled run's steps a simulated second.
   Target (issue 19): at most 1.5.
2. Where an axial step's time goes: each piece of one step of the default method timed alone
   in a compiled loop (as benchmarks/bench_simulator.py section 4 does for the prb model), at
   a state of a running gait, at 1.5 ms (about the controlled run's mean step).
3. Accuracy: the speed at fixed steps of 1 ms and 0.625 ms and at the axial default
   (controlled) against a tight-tolerance
   solve of the term-by-term equations (snake_sim.axial_reference, LSODA at rtol 1e-8), 20 s:
   the tanh drive (20 N) and the valve drive (0.55 MPa) in every direction, and peristalsis
   (one actuator, T = 4 s, both scales' directions; the three-segment robot, T = 2 s). Target:
   within 0.5 %. A minute or so per case.

Run: python -m benchmarks.bench_axial [--repeats N] [--quick]   (--quick: sections 1 and 2)
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
from numba import njit

from benchmarks import described
from benchmarks.load import load_reported, mark
from snake_msgs_py.directions import SIM_DIRECTIONS
from snake_sim import axial_fast as af
from snake_sim import axial_integrator as ax_integ
from snake_sim import integrator as integ
from snake_sim.axial_model import K_AX
from snake_sim.axial_reference import reference_tanh, reference_valves
from snake_sim.axial_snake import AxialSnake, AxialValveSnake
from snake_sim.params import RobotParams
from snake_sim.simulate import Result, run_tanh, run_valves
from snake_sim.tableaus import Tableau

PRESSURE_MPA, AMPLITUDE_N, COST_S, ACCURACY_S = 0.55, 20.0, 20.0, 20.0
PRB = RobotParams()
AXIAL = RobotParams(model="axial")
ONE_ACTUATOR = AXIAL.with_segments(1).replace(period=4.0)


FIXED_BEFORE = 6.25e-4  # the axial model's fixed default step before the controlled one
PROFILE_STEP = 1.5e-3


def cpu_per_sim_s(params: RobotParams, dt: float | None = None,
                  tableau: str | None = None) -> float:
    start = time.process_time()
    run_valves(PRESSURE_MPA, COST_S, params=params, dt=dt, tableau=tableau)
    return (time.process_time() - start) / COST_S


class _Counted:
    """Collects the axial snakes made meanwhile, to read their controllers' step counts."""

    def __enter__(self) -> list[AxialSnake]:
        self.made: list[AxialSnake] = []
        self.init = AxialSnake.__init__
        made, init = self.made, self.init

        def counted(snake: AxialSnake, *args: object, **kwargs: object) -> None:
            init(snake, *args, **kwargs)  # type: ignore[arg-type]
            made.append(snake)
        AxialSnake.__init__ = counted  # type: ignore[method-assign, assignment]
        return self.made

    def __exit__(self, *exc: object) -> None:
        AxialSnake.__init__ = self.init  # type: ignore[method-assign]


def cost(repeats: int) -> None:
    cases = (("prb 1 ms", PRB, None, None), ("axial 1 ms fixed", AXIAL, 1e-3, None),
             ("axial controlled (default)", AXIAL, None, None),
             (f"axial {FIXED_BEFORE * 1000:g} ms fixed (before)", AXIAL, FIXED_BEFORE, None))
    with _Counted() as made:
        for _, params, dt, tab in cases:  # compile and warm up
            cpu_per_sim_s(params, dt, tab)
    accepted, rejected = made[1].controller[2:] / COST_S
    times: list[list[float]] = [[] for _ in cases]
    for _ in range(repeats):
        for runs, (_, params, dt, tab) in zip(times, cases, strict=True):
            runs.append(cpu_per_sim_s(params, dt, tab))
    med = [statistics.median(runs) for runs in times]
    print(f"1. cost (CPU s per simulated s, median of {repeats}, interleaved){mark()}")
    for (name, _, _, _), m in zip(cases, med, strict=True):
        print(f"   {name:30s} {m:.4f}  ratio to prb {m / med[0]:.2f} (target <= 1.5)",
              flush=True)
    print(f"   the controlled run's steps a simulated second: {accepted:.0f} accepted, "
          f"{rejected:.0f} rejected (mean step {1000 / accepted:.2f} ms)")


@njit
def _time_evaluations(n: int, q: np.ndarray, v: np.ndarray, F: np.ndarray, par: np.ndarray,
                      damping: bool) -> float:
    nq = q.shape[0]
    M, Q, D = np.empty((nq, nq)), np.empty(nq), np.zeros((nq, nq))
    work = np.empty((af.WORK_ROWS, nq))
    total = 0.0
    for k in range(n):
        q[2 + k % 9] += 1e-15  # a new point each call, nothing for the compiler to hoist
        af.mass_and_forces_into(q, v, F, par, True, damping, M, Q, D, work)
        total += Q[3]
    return total


@njit
def _time_steps(n: int, q: np.ndarray, v: np.ndarray, dp: np.ndarray, par: np.ndarray,
                h: float, tab: Tableau | None) -> float:
    buf = ax_integ.step_buffer(q.shape[0])
    for k in range(n):
        ax_integ.rosenbrock_w_step(q, v, k * h, h, ax_integ.VALVES, dp, par, True, buf, tab)
    return float(q[0])


@njit
def _time_cholesky(n: int, W: np.ndarray, size: int) -> float:
    """n factorizations of W's leading size x size block (the axial chain's size)."""
    L = np.empty_like(W)
    total = 0.0
    for _ in range(n):
        L[:, :] = W
        integ._cholesky(L, size)
        total += L[5, 5]
    return total


@njit
def _time_solves(n: int, W: np.ndarray, size: int) -> float:
    """n solve pairs with W's Cholesky factor (the axial chain's size)."""
    L = W.copy()
    integ.cholesky_in_place(L)
    x = np.ones(W.shape[0])
    for _ in range(n):
        integ._forward(L, x, size)
        integ._backward(L, x, size)
    return float(x[0])


@njit
def _time_accelerations(n: int, M: np.ndarray, Q: np.ndarray) -> float:
    nq = Q.shape[0]
    S = np.empty((nq, nq))
    x = np.empty(nq)
    total = 0.0
    for _ in range(n):
        x[:] = Q
        ax_integ._accelerations(M, x, S, nq)
        total += x[3]
    return total


def _cpu_s(call: Callable[[int], object], n: int) -> float:
    start = time.process_time()
    call(n)
    return time.process_time() - start


def step_profile(calls: int = 50_000) -> None:
    """Microseconds of CPU per call of each piece of an axial step, three segments."""
    snake = AxialValveSnake(AXIAL, FIXED_BEFORE)
    snake.command((1, 0, 0, 1, 1, 0), (5.5e5,) * 3)
    snake.advance(1.0)
    snake.command((0, 1, 1, 0, 0, 1), (5.5e5,) * 3)
    snake.advance(0.05)
    q, v, par = snake.q, snake.v, snake._par
    dp = snake._drive_params()
    F = ax_integ.drive_forces(snake.time, ax_integ.VALVES, dp, 3)
    M, _, Dmp = af.mass_and_forces(q, v, F, par, True, True)
    gamma = ax_integ.TABLEAU.gamma
    h = PROFILE_STEP
    W = M - gamma * h * Dmp

    def us(call: Callable[[int], object], n: int = calls) -> float:
        call(10)  # compile
        return min(_cpu_s(call, n) for _ in range(3)) / n * 1e6

    nq = q.shape[0]
    step = us(lambda n: _time_steps(n, q.copy(), v.copy(), dp, par, h, None),
              calls // 10)
    W = W + (gamma * h) ** 2 * par[K_AX] * np.diag(
        (np.arange(nq) >= nq - 6).astype(float))
    _, Qs, _ = af.mass_and_forces(q, v, F, par, True, False)
    pieces = (
        ("model with Dmp (stage 1)", 1, us(lambda n: _time_evaluations(n, q.copy(), v, F, par,
                                                                      True))),
        ("model without Dmp (stages 2-4)", 3, us(lambda n: _time_evaluations(n, q.copy(), v, F,
                                                                            par, False))),
        (f"{nq} x {nq} Cholesky, with its copy (W)", 1, us(lambda n: _time_cholesky(n, W, nq))),
        (f"M_i^-1 Q_i by the {nq - 2} x {nq - 2} Schur complement", 3,
         us(lambda n: _time_accelerations(n, M, Qs))),
        (f"{nq} x {nq} triangular solve pair (W)", 4, us(lambda n: _time_solves(n, W, nq))),
    )
    print(f"2. one axial step's pieces at {h * 1000:g} ms, each alone in a compiled loop, best "
          f"of 3 (us of CPU){mark()}")
    print(f"   whole step (valves): {step:.2f} us")
    for name, per_step, c in pieces:
        print(f"   {name:52s} {c:6.3f} us x {per_step} a step = {c * per_step:6.2f} us")


def _ours(drive: str, direction: str, mode: str, params: RobotParams,
          dt: float | None) -> Result:
    if drive == "tanh":
        return run_tanh(AMPLITUDE_N, ACCURACY_S, direction, params, dt)
    return run_valves(PRESSURE_MPA, ACCURACY_S, direction, params, dt, mode)


def accuracy() -> None:
    print("3. accuracy against LSODA at rtol 1e-8, 20 s (speed; error in % and in mm/s)")
    cases: list[tuple[str, str, str, RobotParams]] = [
        ("tanh", d, "undulation", AXIAL) for d in SIM_DIRECTIONS]
    cases += [("valves", d, "undulation", AXIAL) for d in SIM_DIRECTIONS]
    cases += [("valves", d, "peristaltic", ONE_ACTUATOR) for d in ("forward", "reverse-friction")]
    cases.append(("valves", "forward", "peristaltic", AXIAL))
    for drive, direction, mode, params in cases:
        if drive == "tanh":
            ref = reference_tanh(AMPLITUDE_N, ACCURACY_S, direction, params, method="LSODA")
        else:
            ref = reference_valves(PRESSURE_MPA, ACCURACY_S, direction, params, mode,
                                   method="LSODA")
        r = ref.speed_m_s
        line = (f"   {drive:6s} {direction:16s} {mode:11s} S={params.segments} "
                f"T={params.period:g} s: reference {r * 1000:+.4f} mm/s")
        for dt in (1e-3, FIXED_BEFORE, None):
            with _Counted() as made:
                got = _ours(drive, direction, mode, params, dt).speed_m_s
            name = "controlled" if dt is None else f"{dt * 1000:g} ms"
            line += (f"; {name} {got * 1000:+.4f} ({(got / r - 1) * 100:+.3f} %, "
                     f"{(got - r) * 1000:+.4f} mm/s)")
        line += f", {made[0].controller[2] / ACCURACY_S:.0f} steps/s"
        print(line, flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=described(__doc__))
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="no reference solves")
    args = parser.parse_args()
    with load_reported():
        cost(args.repeats)
        step_profile()
        if not args.quick:
            accuracy()


if __name__ == "__main__":
    main()
