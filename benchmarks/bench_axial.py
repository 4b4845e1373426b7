"""The axial model's cost and step accuracy next to the prb model's; prints figures.

1. Cost: CPU seconds per simulated second of the valve drive (0.55 MPa, 20 s runs) under the
   axial model (three segments) and under the prb model, interleaved on one core, and their
   ratio. Target (issue 19): at most 1.5.
2. Accuracy: the axial model's speed (valve drive, 0.55 MPa, 20 s) at the default 1 ms step
   and at 0.5 ms against a tight-tolerance solve of its term-by-term equations
   (snake_sim.axial_reference, LSODA at rtol 1e-8), every direction in undulation and one
   actuator in peristalsis (T = 4 s). Target: within 0.5 %. Minutes per case.

Run: python benchmarks/bench_axial.py [--repeats N] [--quick]   (--quick: cost only)
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from snake_msgs_py.directions import SIM_DIRECTIONS
from snake_sim.axial_reference import reference_valves
from snake_sim.params import RobotParams
from snake_sim.simulate import run_valves

PRESSURE_MPA, COST_S, ACCURACY_S = 0.55, 20.0, 20.0
PRB = RobotParams()
AXIAL = RobotParams(model="axial")


def cpu_per_sim_s(params: RobotParams) -> float:
    start = time.process_time()
    run_valves(PRESSURE_MPA, COST_S, params=params)
    return (time.process_time() - start) / COST_S


def cost(repeats: int) -> None:
    cpu_per_sim_s(PRB), cpu_per_sim_s(AXIAL)  # compile and warm up
    prb, axial = [], []
    for _ in range(repeats):
        prb.append(cpu_per_sim_s(PRB))
        axial.append(cpu_per_sim_s(AXIAL))
    p, a = statistics.median(prb), statistics.median(axial)
    print(f"cost (CPU s per simulated s, median of {repeats}): prb {p:.3f}, axial {a:.3f}, "
          f"ratio {a / p:.2f} (target <= 1.5)")


def accuracy() -> None:
    cases = [(d, "undulation", AXIAL) for d in SIM_DIRECTIONS]
    cases.append(("forward", "peristaltic", AXIAL.with_segments(1).replace(period=4.0)))
    for direction, mode, params in cases:
        ref = reference_valves(PRESSURE_MPA, ACCURACY_S, direction, params, mode,
                               rtol=1e-8, method="LSODA").speed_m_s
        line = f"accuracy {direction:16s} {mode:11s} S={params.segments}: reference " \
               f"{ref * 1000:+.4f} mm/s"
        for dt in (1e-3, 5e-4):
            got = run_valves(PRESSURE_MPA, ACCURACY_S, direction, params, dt, mode).speed_m_s
            line += f"; {dt * 1000:g} ms {got * 1000:+.4f} mm/s ({abs(got / ref - 1) * 100:.3f} %)"
        print(line, flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="cost only, no reference solves")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores "
          "(figures on a loaded machine are LOADED figures)")
    cost(args.repeats)
    if not args.quick:
        accuracy()


if __name__ == "__main__":
    main()
