"""Simulator accuracy and speed; prints figures (targets from the simulator issue).

1. Accuracy at the default settings, every drive (tanh at 20 N, valves at 0.55 MPa) and
   direction: speed error (%) and centre-of-mass error (mm) after 20 s against SciPy's Radau at
   rtol 1e-8 on the same equations, the valve drive solved piece by piece between its switching
   times (snake_sim.reference). Target: within 0.5 % (0.025 mm/s below 5 mm/s) and 1 mm.
2. Wall seconds per simulated second of 60 s runs at the default settings, on one core.
3. Speed as a ratio, measured side by side in this run on one core: MuJoCo (PyPI `mujoco`, the
   `bench` extra) on a 9-capsule planar chain with hinge springs and dampers and ground contact,
   implicitfast at 1 ms, against this simulator, for the same simulated time. Target: >= 3x.
4. Wall time of the default sweep, 2 directions x 8 amplitudes x 20 s.

Absolute timings on a shared machine drift by half from hour to hour; the ratio in 3 does not
depend on that as much: both sides run interleaved on the same core, timed in CPU seconds (MuJoCo's
rollout runs in this process's thread) as well as wall seconds.

Run: python benchmarks/bench_simulator.py [--quick]   (--quick skips the 20 s references)
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from collections.abc import Callable

import numpy as np

from snake_msgs_py.directions import SIM_DIRECTIONS
from snake_sim.reference import DEFAULT_RTOL, reference_tanh, reference_valves
from snake_sim.simulate import Result, run_tanh, run_valves
from snake_sim.snake import DEFAULT_DT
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


def wall_per_sim_s() -> None:
    for name, call in (("tanh 20 N forward", lambda: run_tanh(AMPLITUDE_N, TIMING_S)),
                       ("valves 0.55 MPa forward", lambda: run_valves(PRESSURE_MPA, TIMING_S))):
        wall, cpu = (min(x) for x in zip(*(_timed(call) for _ in range(3)), strict=True))
        print(f"2. {TIMING_S:g} s {name}, one core, best of 3: {wall:.3f} s wall = "
              f"{wall / TIMING_S:.4f} wall-s per simulated s ({cpu / TIMING_S:.4f} CPU-s)")


def mujoco_ratio(repeats: int = 9) -> None:
    try:
        mj = mujoco_runner(RATIO_S)
    except ImportError:
        print("3. MuJoCo ratio: skipped, mujoco is not installed (pip install '.[bench]')")
        return
    times: dict[str, list[tuple[float, float]]] = {"MuJoCo": [], "tanh": [], "valves": []}
    for _ in range(repeats):  # interleaved, so all three see the same machine load
        times["MuJoCo"].append(mj())
        times["tanh"].append(_timed(lambda: run_tanh(AMPLITUDE_N, RATIO_S)))
        times["valves"].append(_timed(lambda: run_valves(PRESSURE_MPA, RATIO_S)))

    def best(name: str, kind: int) -> float:
        return min(x[kind] for x in times[name])

    def median(name: str, kind: int) -> float:
        return statistics.median(x[kind] for x in times[name])

    print(f"3. {RATIO_S:g} s simulated, one core, {repeats} interleaved repeats; MuJoCo "
          f"implicitfast 1 ms: best {best('MuJoCo', 0):.3f} s wall, {best('MuJoCo', 1):.3f} s "
          "CPU")
    for name in ("tanh", "valves"):
        print(f"   this simulator, {name}: best {best(name, 0):.3f} s wall, "
              f"{best(name, 1):.3f} s CPU; MuJoCo / this = "
              f"{best('MuJoCo', 1) / best(name, 1):.2f}x (best CPU), "
              f"{median('MuJoCo', 1) / median(name, 1):.2f}x (median CPU), "
              f"{best('MuJoCo', 0) / best(name, 0):.2f}x (best wall), target >= 3x")


def _timed(call: Callable[[], object]) -> tuple[float, float]:
    """(wall, CPU) seconds of one call."""
    wall, cpu = time.perf_counter(), time.process_time()
    call()
    return time.perf_counter() - wall, time.process_time() - cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the 20 s references")
    args = parser.parse_args()

    run_tanh(AMPLITUDE_N, 6.0)  # compile (or load numba's cache) outside the timings
    run_valves(PRESSURE_MPA, 6.0)
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    if not args.quick:
        accuracy_table()
    cores = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(cores)})
    try:
        wall_per_sim_s()
        mujoco_ratio()
    finally:
        os.sched_setaffinity(0, cores)

    start = time.perf_counter()
    points = sweep(jobs=len(cores))
    wall = time.perf_counter() - start
    print(f"4. default sweep, {len(points)} runs x 20 s on {len(cores)} cores: {wall:.1f} s wall")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
