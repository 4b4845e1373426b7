"""Studies at scale: runs per second, local processes against a local Dask cluster of the same
size, and the wall time of a fit; prints figures (the simulator-studies issue's benchmark).

1. 1,000 runs of 20 s (tanh drive, forward, amplitudes spread over 5-40 N) on `--jobs` local
   processes, then on a Dask cluster started by the dask command line on 127.0.0.1 with as many
   single-threaded workers: runs per second each, the cluster's overhead, and whether the two
   gave the same numbers. Compilation and start-up are outside the timed part, and the two
   executors run alternating blocks of the runs, so that both see the same load from others.
2. `fit` of k_A and mu_tb to 12 conditions x 60 s (forward and reverse signals at 0.40-0.65 MPa,
   speeds simulated with k_A = 50 N/MPa, mu_tb = 0.45), from Table 1, on the local processes.

Run from the repository root: python -m benchmarks.bench_studies [--runs 1000] [--jobs 2]
[--skip-dask] [--skip-fit]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.load import load_reported
from snake_sim.executor import DaskExecutor, Executor, LocalExecutor
from snake_sim.fit import Condition, fit
from snake_sim.params import DEFAULT_RANGES, RobotParams
from snake_sim.runs import RunSpec, run_speed, warm_up

PRESSURES = (0.40, 0.45, 0.50, 0.55, 0.60, 0.65)


def specs(n: int, duration: float) -> list[RunSpec]:
    return [RunSpec("tanh", float(a), "forward", duration, RobotParams())
            for a in np.linspace(5.0, 40.0, n)]


def bench_throughput(n: int, duration: float, jobs: int, dask: bool, blocks: int) -> None:
    """Both executors side by side: their blocks of runs alternate, so both see the same load."""
    todo = specs(n, duration)
    chunks = [todo[k * n // blocks:(k + 1) * n // blocks] for k in range(blocks)]
    walls = {"local": 0.0, "dask": 0.0}
    speeds: dict[str, list[float]] = {"local": [], "dask": []}
    with contextlib.ExitStack() as stack:
        executors: dict[str, Executor] = {"local": stack.enter_context(LocalExecutor(jobs))}
        executors["local"].map(run_speed, todo[:2 * jobs])  # fork before Dask starts threads
        if dask:
            from tests.support.dask_cluster import local_cluster

            tmp = stack.enter_context(tempfile.TemporaryDirectory(prefix="bench-dask-"))
            address = stack.enter_context(local_cluster(jobs, Path(tmp)))
            executors["dask"] = stack.enter_context(DaskExecutor(address))
            executors["dask"].map(run_speed, todo[:2 * jobs])  # each worker compiles once
        for k, chunk in enumerate(chunks):
            for name in (list(executors) if k % 2 == 0 else list(executors)[::-1]):
                t0 = time.perf_counter()
                speeds[name] += executors[name].map(run_speed, chunk)
                walls[name] += time.perf_counter() - t0
            print(f"  block {k + 1}/{blocks}: " + ", ".join(
                f"{name} {len(speeds[name])} runs in {walls[name]:.0f} s" for name in executors),
                flush=True)
    print(f"local processes ({jobs}): {n} runs x {duration:g} s in {walls['local']:.1f} s = "
          f"{n / walls['local']:.2f} runs/s")
    if dask:
        print(f"Dask cluster ({jobs} workers x 1 thread, 127.0.0.1): {n} runs in "
              f"{walls['dask']:.1f} s = {n / walls['dask']:.2f} runs/s; cluster/local wall "
              f"{walls['dask'] / walls['local']:.3f}; results identical to local: "
              f"{speeds['dask'] == speeds['local']}")


def bench_fit(jobs: int) -> None:
    true = RobotParams(k_A=50.0, mu_tb=0.45)
    cells = [(d, s, p) for d, s in (("forward", "forward"), ("reverse", "reverse-signals"))
             for p in PRESSURES]
    with LocalExecutor(jobs) as local:
        t0 = time.perf_counter()
        measured = local.map(run_speed, [RunSpec("valves", p, s, 60.0, true) for _, s, p in cells])
        print(f"measurements: {len(cells)} runs x 60 s in {time.perf_counter() - t0:.1f} s")
        conditions = [Condition(d, p, 3, v, 1e-3, 60.0)
                      for (d, _, p), v in zip(cells, measured, strict=True)]
        t0 = time.perf_counter()
        result = fit(conditions, ["k_A", "mu_tb"], RobotParams(), dict(DEFAULT_RANGES), local,
                     progress=False)
        wall = time.perf_counter() - t0
    print(f"fit k_A, mu_tb to {len(conditions)} conditions x 60 s on {jobs} processes: "
          f"{wall:.1f} s wall, {result.runs} runs ({result.message})")
    print(f"  k_A = {result.values['k_A']:.4f} ± {result.ci95['k_A']:.2g} (true 50), "
          f"mu_tb = {result.values['mu_tb']:.5f} ± {result.ci95['mu_tb']:.2g} (true 0.45), "
          f"RMS {result.rms_residual_m_s * 1e3:.4f} mm/s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--skip-dask", action="store_true")
    parser.add_argument("--skip-fit", action="store_true")
    parser.add_argument("--blocks", type=int, default=10,
                        help="alternate the executors in this many blocks of runs (default 10)")
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores; load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}"
          " at the start (other work shares this machine)", flush=True)
    warm_up()
    bench_throughput(args.runs, args.duration, args.jobs, not args.skip_dask, args.blocks)
    if not args.skip_fit:
        bench_fit(args.jobs)
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} at the end")


if __name__ == "__main__":
    with load_reported():
        main()
