"""The axial model's cost and step accuracy next to the prb model's; prints figures.

1. Cost: CPU seconds per simulated second of the valve drive (0.55 MPa, 20 s runs) under the
   axial model (three segments) and under the prb model, interleaved on one core, and their
   ratio. Target (issue 19): at most 1.5.
2. Step accuracy: the axial model's speed at the default 1 ms step against the same run at
   0.125 ms, for every direction (undulation) and for peristalsis of one actuator. This is a
   step-refinement check, not the tight-tolerance reference solve the prb model has
   (snake_sim.reference covers the prb model only).

Run: python benchmarks/bench_axial.py [--repeats N]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from snake_msgs_py.directions import SIM_DIRECTIONS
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
        coarse = run_valves(PRESSURE_MPA, ACCURACY_S, direction, params, 1e-3, mode).speed_m_s
        fine = run_valves(PRESSURE_MPA, ACCURACY_S, direction, params, 1.25e-4, mode).speed_m_s
        print(f"accuracy {direction:16s} {mode:11s} S={params.segments}: 1 ms "
              f"{coarse * 1000:+.4f} mm/s, 0.125 ms {fine * 1000:+.4f} mm/s, "
              f"{abs(coarse / fine - 1) * 100:.3f} %")


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores "
          "(figures on a loaded machine are LOADED figures)")
    cost(args.repeats)
    accuracy()


if __name__ == "__main__":
    main()
