"""Studies at scale: runs per second, local processes against a local Dask cluster of the same
size, and the wall time of a fit; prints figures (the simulator-studies issue's benchmark).

1. 1,000 runs of 20 s (tanh drive, forward, amplitudes spread over 5-40 N) on `--jobs` local
   processes, then on a Dask cluster started by the dask command line on 127.0.0.1 with as many
   single-threaded workers: runs per second each, the cluster's overhead, and whether the two
   gave the same numbers. Compilation and start-up are outside the timed part.
2. `fit` of k_A and mu_tb to 12 conditions x 60 s (forward and reverse signals at 0.40-0.65 MPa,
   speeds simulated with k_A = 50 N/MPa, mu_tb = 0.45), from Table 1, on the local processes.

Run from the repository root: python -m benchmarks.bench_studies [--runs 1000] [--jobs 2]
[--skip-dask] [--skip-fit]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from snake_sim.executor import DaskExecutor, LocalExecutor
from snake_sim.fit import Condition, fit
from snake_sim.params import DEFAULT_RANGES, RobotParams
from snake_sim.runs import RunSpec, run_speed, warm_up

PRESSURES = (0.40, 0.45, 0.50, 0.55, 0.60, 0.65)


def specs(n: int, duration: float) -> list[RunSpec]:
    return [RunSpec("tanh", float(a), "forward", duration, RobotParams())
            for a in np.linspace(5.0, 40.0, n)]


def bench_throughput(n: int, duration: float, jobs: int, dask: bool) -> None:
    todo = specs(n, duration)
    with LocalExecutor(jobs) as local:
        local.map(run_speed, todo[:jobs])  # fork the pool; compile outside the timing
        t0 = time.perf_counter()
        local_speeds = local.map(run_speed, todo)
        local_wall = time.perf_counter() - t0
    print(f"local processes ({jobs}): {n} runs x {duration:g} s in {local_wall:.1f} s = "
          f"{n / local_wall:.2f} runs/s")
    if not dask:
        return
    from tests.dask_cluster import local_cluster

    with tempfile.TemporaryDirectory(prefix="bench-dask-") as tmp, \
            local_cluster(jobs, Path(tmp)) as address, DaskExecutor(address) as cluster:
        cluster.map(run_speed, todo[:2 * jobs])  # every worker compiles (or loads the cache)
        t0 = time.perf_counter()
        dask_speeds = cluster.map(run_speed, todo)
        dask_wall = time.perf_counter() - t0
    same = dask_speeds == local_speeds
    print(f"Dask cluster ({jobs} workers x 1 thread, 127.0.0.1): {n} runs in {dask_wall:.1f} s "
          f"= {n / dask_wall:.2f} runs/s; cluster/local wall {dask_wall / local_wall:.3f}; "
          f"results identical to local: {same}")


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
    args = parser.parse_args()
    warm_up()
    bench_throughput(args.runs, args.duration, args.jobs, not args.skip_dask)
    if not args.skip_fit:
        bench_fit(args.jobs)


if __name__ == "__main__":
    main()
