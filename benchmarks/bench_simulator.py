"""Simulator accuracy and speed; prints figures (targets from the simulator issue).

1. Accuracy at the default settings, every drive (tanh at 20 N, valves at 0.55 MPa) and
   direction: speed error (%) and centre-of-mass error (mm) after 20 s against SciPy's Radau at
   rtol 1e-8 on the same equations, the valve drive solved piece by piece between its switching
   times (snake_sim.reference). Target: within 0.5 % (0.025 mm/s below 5 mm/s) and 1 mm.
2. Wall seconds per simulated second of 60 s runs at the default settings, on one core.
3. Speed as a ratio, measured side by side in this run on one core: MuJoCo (PyPI `mujoco`, the
   `bench` extra) on a 9-capsule planar chain with hinge springs and dampers and ground contact,
   implicitfast at 1 ms, against this simulator, for the same simulated time: CPU seconds per
   simulated second, median of interleaved repeats. Target: >= 3x, both drives.
4. Where a step's time goes: each piece of one ROS34PW2 step timed alone in a compiled loop,
   and the valve run's Python between its compiled calls.
5. Wall time of the default sweep, 2 directions x 8 amplitudes x 20 s.
6. The axial model's cost against the prb model's (issue 19: at most 1.5x), the valve drive
   interleaved: benchmarks/bench_axial.py section 1 (that benchmark has its step and accuracy).

The load average (1 min) and the core count are printed at the start and the end; a figure
taken while other work (the load average less this benchmark's own share) is above half the
cores carries the mark LOADED (benchmarks/load.py): under contention both sides' CPU time
inflates, MuJoCo's more, so a loaded ratio flatters this simulator.

Run: python -m benchmarks.bench_simulator [--quick]   (--quick skips the 20 s references)
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from collections.abc import Callable

import numpy as np
from numba import njit

from benchmarks import described
from benchmarks.load import load_reported, mark
from snake_msgs_py.directions import SIM_DIRECTIONS
from snake_msgs_py.waveform import actuator_phases
from snake_sim import fast_model, model
from snake_sim import integrator as integ
from snake_sim.integrator import borrowed
from snake_sim.params import RobotParams
from snake_sim.reference import DEFAULT_RTOL, reference_tanh, reference_valves
from snake_sim.simulate import Result, run_tanh, run_valves
from snake_sim.snake import DEFAULT_DT, TanhSnake, ValveSnake
from snake_sim.sweep import sweep

AMPLITUDE_N, PRESSURE_MPA = 20.0, 0.55
ACCURACY_S, TIMING_S, RATIO_S = 20.0, 60.0, 20.0

# The MuJoCo side: nine capsules of this robot's size and mass on a planar base (slides x, y
# and z, so gravity presses the chain on the floor, and a hinge about z), eight hinges with this
# robot's springs and dampers, the floor in contact (two contacts per capsule), and a travelling
# wave of joint torques so that the chain moves.
MJCF_LINK = """
<body name="link{i}" pos="{x} 0 0">
  {joint}
  <geom type="capsule" fromto="-0.018 0 0 0.018 0 0" size="0.008" mass="0.02"/>
  {child}
</body>"""


def mujoco_chain_xml() -> str:
    stiffness = (0.6, 0.8, 0.0, 0.6, 0.8, 0.0, 0.6, 0.8)
    damping = (0.2, 0.2, 1000.0, 0.2, 0.2, 1000.0, 0.2, 0.2)
    body = ""
    for i in range(8, -1, -1):
        if i == 0:
            joint = ('<joint name="x" type="slide" axis="1 0 0"/>'
                     '<joint name="y" type="slide" axis="0 1 0"/>'
                     '<joint name="z" type="slide" axis="0 0 1"/>'
                     '<joint name="yaw" type="hinge" axis="0 0 1"/>')
        else:
            joint = (f'<joint name="j{i}" type="hinge" axis="0 0 1" pos="-0.018 0 0" '
                     f'stiffness="{stiffness[i - 1]}" damping="{damping[i - 1]}"/>')
        body = MJCF_LINK.format(i=i, x=0.0 if i == 0 else 0.036, joint=joint, child=body)
    motors = "".join(f'<motor joint="j{i}" gear="1"/>' for i in range(1, 9))
    return f"""<mujoco>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>
  <worldbody>
    <geom type="plane" size="5 5 0.1" friction="0.4 0.005 0.0001"/>
    <frame pos="0 0 0.008">{body}</frame>
  </worldbody>
  <actuator>{motors}</actuator>
</mujoco>"""


def mujoco_runner(duration: float) -> Callable[[], tuple[float, float]]:
    """A function that simulates `duration` s of the chain in MuJoCo; returns (wall, CPU) s."""
    import mujoco  # the bench extra: pip install '.[bench]'
    from mujoco import rollout

    m = mujoco.MjModel.from_xml_string(mujoco_chain_xml())
    d = mujoco.MjData(m)
    n = round(duration / m.opt.timestep)
    t = np.arange(n) * m.opt.timestep
    phases = -2 * math.pi * np.arange(m.nu) / 9.0
    control = 0.01 * np.sin(2 * math.pi * t[:, None] / 2.0 + phases[None, :])
    state0 = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(m, d, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    runner = rollout.Rollout(nthread=0)  # in this thread: its CPU time is this process's

    def run() -> tuple[float, float]:
        return _timed(lambda: runner.rollout(m, d, state0[None, :], control[None, :, :]))

    run()  # warm up
    return run


def accuracy_table() -> None:
    print(f"1. accuracy after {ACCURACY_S:g} s at the default settings (dt = "
          f"{DEFAULT_DT * 1e3:g} ms) against Radau rtol {DEFAULT_RTOL:g}:")
    print(f"   {'drive':7s} {'direction':17s} {'speed mm/s':>11s} {'reference':>10s} "
          f"{'error':>8s} {'CoM error':>10s}  target")
    worst = 0.0
    for drive, runner, ref_runner, level in (("tanh", run_tanh, reference_tanh, AMPLITUDE_N),
                                             ("valves", run_valves, reference_valves,
                                              PRESSURE_MPA)):
        for direction in SIM_DIRECTIONS:
            run: Result = runner(level, ACCURACY_S, direction)
            ref: Result = ref_runner(level, ACCURACY_S, direction)
            err = abs(run.speed_m_s - ref.speed_m_s)
            rel = err / abs(ref.speed_m_s)
            com = float(np.linalg.norm(run.com[-1] - ref.com[-1]))
            small = abs(ref.speed_m_s) < 5e-3
            ok = (err <= 2.5e-5 if small else rel <= 0.005) and com <= 1e-3
            worst = max(worst, rel)
            print(f"   {drive:7s} {direction:17s} {run.speed_m_s * 1e3:11.4f} "
                  f"{ref.speed_m_s * 1e3:10.4f} {rel * 100:7.3f}% {com * 1e3:8.3f} mm  "
                  f"{'ok' if ok else 'MISSED'}")
    print(f"   worst speed error {worst * 100:.3f} % (target 0.5 %), CoM target 1 mm")


def cpu_per_sim_s() -> None:
    for name, call in (("tanh 20 N forward", lambda: run_tanh(AMPLITUDE_N, TIMING_S)),
                       ("valves 0.55 MPa forward", lambda: run_valves(PRESSURE_MPA, TIMING_S))):
        wall, cpu = (min(x) for x in zip(*(_timed(call) for _ in range(3)), strict=True))
        print(f"2. {TIMING_S:g} s {name}, one core, best of 3: {cpu / TIMING_S:.5f} CPU-s "
              f"per simulated s ({wall / TIMING_S:.5f} wall-s){mark()}")


def mujoco_ratio(repeats: int = 9) -> None:
    try:
        mj = mujoco_runner(RATIO_S)
    except ImportError:
        print("3. MuJoCo ratio: skipped, mujoco is not installed (pip install '.[bench]')")
        return
    import mujoco

    times: dict[str, list[tuple[float, float]]] = {"MuJoCo": [], "tanh": [], "valves": []}
    loads = []
    for _ in range(repeats):  # interleaved, so all three see the same machine load
        times["MuJoCo"].append(mj())
        times["tanh"].append(_timed(lambda: run_tanh(AMPLITUDE_N, RATIO_S)))
        times["valves"].append(_timed(lambda: run_valves(PRESSURE_MPA, RATIO_S)))
        loads.append(os.getloadavg()[0])

    def per_s(name: str, kind: int) -> float:
        """Median over the repeats, per simulated second (kind 0 wall, 1 CPU)."""
        return statistics.median(x[kind] for x in times[name]) / RATIO_S

    print(f"3. {RATIO_S:g} s simulated, one core, {repeats} interleaved repeats, medians, load "
          f"average {min(loads):.2f}-{max(loads):.2f} on {os.cpu_count()} cores{mark()}")
    print(f"   MuJoCo {mujoco.__version__} implicitfast 1 ms: {per_s('MuJoCo', 1):.5f} CPU-s per "
          f"simulated s ({per_s('MuJoCo', 0):.5f} wall-s)")
    for name in ("tanh", "valves"):
        ratio = per_s("MuJoCo", 1) / per_s(name, 1)
        print(f"   this simulator, {name:6s}: {per_s(name, 1):.5f} CPU-s per simulated s "
              f"({per_s(name, 0):.5f} wall-s); MuJoCo / this = {ratio:.2f}x CPU, "
              f"{per_s('MuJoCo', 0) / per_s(name, 0):.2f}x wall; target >= 3x: "
              f"{'met' if ratio >= 3.0 else 'MISSED'}{mark()}")


@njit
def _time_evaluations(n: int, q: np.ndarray, v: np.ndarray, F: np.ndarray, par: np.ndarray,
                      coef: np.ndarray, damping: bool, K: np.ndarray, C2: np.ndarray,
                      M: np.ndarray, Q: np.ndarray, D: np.ndarray, work: np.ndarray) -> float:
    """Stage 1's evaluation (damping: M, Q and Dmp) or a later stage's (Q alone), on borrowed
    arrays as in the step."""
    q, v, F, par, coef = borrowed(q), borrowed(v), borrowed(F), borrowed(par), borrowed(coef)
    K, C2, M, Q = borrowed(K), borrowed(C2), borrowed(M), borrowed(Q)
    D, work = borrowed(D), borrowed(work)
    total = 0.0
    for k in range(n):
        q[2 + k % 9] += 1e-15  # a new point each call, nothing for the compiler to hoist
        if damping:
            fast_model.mass_and_forces_into(q, v, F, par, coef, K, C2, True, True, M, Q, D,
                                            work)
        else:
            fast_model.forces_into(q, v, F, par, coef, True, False, Q, D, work)
        total += Q[3]
    return total


@njit
def _time_mass_times(n: int, cs: np.ndarray, sn: np.ndarray, par: np.ndarray, K: np.ndarray,
                     C2: np.ndarray, z: np.ndarray, scratch: np.ndarray, out: np.ndarray) -> float:
    """M_i zs_i from the links' cos and sin (stages 2-4's product in place of a solve)."""
    cs, sn, par, K, C2 = borrowed(cs), borrowed(sn), borrowed(par), borrowed(K), borrowed(C2)
    z, scratch, out = borrowed(z), borrowed(scratch), borrowed(out)
    total = 0.0
    for k in range(n):
        z[k % 11] += 1e-15
        integ.mass_times_into(cs, sn, par, K, C2, z, scratch, out)
        total += out[3]
    return total


@njit
def _time_cholesky(n: int, W: np.ndarray, L: np.ndarray) -> float:
    """n factorizations of W (11 x 11) into L, a compile-time size as in the step."""
    W, L = borrowed(W), borrowed(L)
    total = 0.0
    for _ in range(n):
        L[:, :] = W
        integ._cholesky(L, model.NQ)  # as the step calls it: inlined, fixed size
        total += L[5, 5]
    return total


@njit
def _time_solves(n: int, L: np.ndarray, x: np.ndarray) -> float:
    """n solve pairs with L of `integ.cholesky_in_place`."""
    L, x = borrowed(L), borrowed(x)
    for _ in range(n):
        integ._forward(L, x, model.NQ)
        integ._backward(L, x, model.NQ)
    return float(x[0])


@njit
def _time_drive(n: int, mode: int, dp: np.ndarray, F: np.ndarray) -> float:
    dp, F = borrowed(dp), borrowed(F)
    total = 0.0
    for k in range(n):
        integ.drive_forces_into(k * 1e-4, mode, dp, F)
        total += F[0]
    return total


def step_profile(calls: int = 100_000) -> None:
    """Microseconds of CPU per call of each piece of a step, at a state of a running gait."""
    p = RobotParams()
    par, coef = model.pack_params(p), model.lever_arms(p.a, p.b)
    snake = TanhSnake(AMPLITUDE_N, actuator_phases(p.shift_percent), p)
    snake.advance(2.0)
    q, v = snake.q, snake.v
    F = integ.drive_forces(snake.time, integ.TANH, snake._dp)
    M, Q, Dmp = fast_model.mass_and_forces(q, v, F, par, coef, True, True)
    W = M - integ.GAMMA_DIAG * DEFAULT_DT * Dmp
    valves = ValveSnake(p)
    valves.command((1, 0, 0, 1, 1, 0), (5.5e5,) * 3)
    dp_valves = valves._drive_params()

    def us(call: Callable[[int], object], n: int = calls) -> float:
        call(10)  # compile
        best = math.inf
        for _ in range(3):
            cpu = time.process_time()
            call(n)
            best = min(best, time.process_time() - cpu)
        return best / n * 1e6

    K, C2 = fast_model.mass_coefficients(coef)
    nq = model.NQ
    M, Qw, D = np.empty((nq, nq)), np.empty(nq), np.zeros((nq, nq))
    work = np.empty((fast_model.WORK_ROWS, nq))
    L = W.copy()
    integ.cholesky_in_place(L)
    none = np.empty((0, nq))

    def steps(mode: int, dp: np.ndarray) -> Callable[[int], object]:
        """n steps as a run takes them (integ.integrate, the default method)."""
        return lambda n: integ.integrate(q.copy(), v.copy(), np.empty(nq), False, 0.0,
                                         DEFAULT_DT, n, mode, dp, par, True, 0, none, none, None)

    step_tanh = us(steps(integ.TANH, snake._dp), calls // 10)
    step_valves = us(steps(integ.VALVES, dp_valves), calls // 10)
    pieces = (
        ("model: M, Q and Dmp (stage 1)", 1,
         us(lambda n: _time_evaluations(n, q.copy(), v, F, par, coef, True, K, C2, M, Qw, D,
                                        work))),
        ("model: Q alone (stages 2-4)", 3,
         us(lambda n: _time_evaluations(n, q.copy(), v, F, par, coef, False, K, C2, M, Qw, D,
                                        work))),
        ("M_i zs_i, the constraint's product", 3,
         us(lambda n: _time_mass_times(n, np.cos(q[2:]), np.sin(q[2:]), par, K, C2, Q.copy(),
                                       np.empty((2, nq)), np.empty(nq)))),
        ("11 x 11 Cholesky of W, with its copy", 1,
         us(lambda n: _time_cholesky(n, W, np.empty_like(W)))),
        ("11 x 11 triangular solve pair with W", 4, us(lambda n: _time_solves(n, L, np.ones(nq)))),
        ("tanh drive, six forces (stage 1 reuses 4's)", 3,
         us(lambda n: _time_drive(n, integ.TANH, snake._dp, np.empty(6)))),
        ("valve drive, six forces (likewise)", 3,
         us(lambda n: _time_drive(n, integ.VALVES, dp_valves, np.empty(6)))),
    )
    print(f"4. one step's pieces, each alone in a compiled loop, best of 3 (us of CPU){mark()}")
    print(f"   whole step: tanh {step_tanh:.2f} us, valves {step_valves:.2f} us")
    for name, per_step, cost in pieces:
        print(f"   {name:48s} {cost:6.3f} us x {per_step} a step = {cost * per_step:6.2f} us")
    # the valve run's Python between its compiled calls: the run minus its compiled calls
    inside = [0.0]
    compiled = integ.integrate, integ.integrate_valve_pieces

    def counted(call: Callable[..., object]) -> Callable[..., object]:
        def timed(*args: object) -> object:
            cpu = time.process_time()
            out = call(*args)
            inside[0] += time.process_time() - cpu
            return out
        return timed

    integ.integrate = counted(compiled[0])  # type: ignore[assignment]
    integ.integrate_valve_pieces = counted(compiled[1])  # type: ignore[assignment]
    try:
        total = _timed(lambda: run_valves(PRESSURE_MPA, RATIO_S))[1]
    finally:
        integ.integrate, integ.integrate_valve_pieces = compiled
    print(f"   valve run, {RATIO_S:g} s: {total / RATIO_S * 1e3:.3f} ms CPU per simulated s, of "
          f"which {(total - inside[0]) / RATIO_S * 1e3:.3f} ms in Python between the compiled "
          f"calls{mark()}")


def _timed(call: Callable[[], object]) -> tuple[float, float]:
    """(wall, CPU) seconds of one call."""
    wall, cpu = time.perf_counter(), time.process_time()
    call()
    return time.perf_counter() - wall, time.process_time() - cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=described(__doc__))
    parser.add_argument("--quick", action="store_true", help="skip the 20 s references")
    args = parser.parse_args()

    run_tanh(AMPLITUDE_N, 6.0)  # compile (or load numba's cache) outside the timings
    run_valves(PRESSURE_MPA, 6.0)
    if not args.quick:
        accuracy_table()
    cores = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(cores)})
    try:
        cpu_per_sim_s()
        mujoco_ratio()
        step_profile()
    finally:
        os.sched_setaffinity(0, cores)

    start = time.perf_counter()
    points = sweep(jobs=len(cores))
    wall = time.perf_counter() - start
    print(f"5. default sweep, {len(points)} runs x 20 s on {len(cores)} cores: {wall:.1f} s "
          f"wall{mark()}")
    axial_ratio()


def axial_ratio() -> None:
    """Section 6: bench_axial's cost section (imported here: it imports this module)."""
    from benchmarks import bench_axial
    print("6. the axial model (bench_axial section 1):")
    bench_axial.cost(repeats=3)


if __name__ == "__main__":
    with load_reported():
        main()
