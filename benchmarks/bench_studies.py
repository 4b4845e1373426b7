"""Studies at scale: runs per second, local processes against a local Dask cluster of the same
size, and the wall time of a fit; prints figures (the simulator-studies issue's benchmark).

1. 1,000 runs of 20 s (tanh drive, forward, amplitudes spread over 5-40 N) on `--jobs` local
   processes, then on a Dask cluster started by the dask command line on 127.0.0.1 with as many
   single-threaded workers: runs per second each, the cluster's overhead, and whether the two
   gave the same numbers. Compilation and start-up are outside the timed part, and the two
   executors run alternating blocks of the runs, so that both see the same load from others.
2. `fit` of mu_n, mu_tf, k_w_scale and k_A (issue 17's calibration) to 12 conditions x 60 s
   (forward and reverse at 0.40-0.65 MPa), from Table 1, on the local processes. The speeds are
   made by the model at parameters in the region where the robot's reverse goes tail first
   (mu_n 0.95, mu_tf 0.46, k_w x 1.8, k_A 46 N/MPa), three trials each with Gaussian noise of
   0.5 mm/s (seeded); prints the wall time, what the fit asked of the executor (batches, runs
   by duration, simulated seconds, CPU seconds in the workers, and the wall time those runs
   take on quiet processes), the values against the truth, the correlated pairs and the
   largest residual in stds. `--no-search` fits with 60 s runs throughout (the fit before the
   short-run search), for a before-and-after in one window.
3. The same fit with `--starts 4` (issue 17: is the optimum unique?): the fit from Table 1, then
   4 local fits from a scrambled Sobol design over the ranges (seed 1) in one batch; prints the
   wall time, the runs, and the distinct optima with their chi-square, and whether the fit from
   Table 1 ended in a worse optimum than a start. `--skip-starts` leaves it out.

Run from the repository root: python -m benchmarks.bench_studies [--runs 1000] [--jobs 2]
[--skip-dask] [--skip-throughput] [--skip-fit] [--skip-starts] [--no-search]; the fit alone:
--skip-dask --skip-throughput --skip-starts; the starts alone: --skip-throughput --skip-fit.
"""

from __future__ import annotations

import argparse
import contextlib
import heapq
import os
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks import described
from benchmarks.load import load_reported
from snake_sim.executor import DaskExecutor, Executor, LocalExecutor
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


def _timed(task: tuple[Callable[[Any], Any], Any]) -> tuple[Any, float]:
    """fn(item) and the CPU seconds it took in the worker."""
    fn, item = task
    t0 = time.process_time()
    out = fn(item)
    return out, time.process_time() - t0


class Metered:
    """An executor that counts what a study asks of it: batches, runs, simulated and CPU seconds.

    CPU seconds are taken in the workers, run by run, so they hardly depend on the load; from
    them `quiet_wall_s` replays each batch on `workers` processes as the pool hands out runs (the
    next run to the first free worker): the wall time the batches take on a quiet machine.
    """

    def __init__(self, inner: Executor) -> None:
        self.inner = inner
        self.batches = 0
        self.runs = 0
        self.simulated_s = 0.0
        self.cpu_s = 0.0
        self.quiet_wall_s = 0.0
        self.by_duration: dict[float, list[float]] = {}   # duration: [runs, CPU-s]

    @property
    def workers(self) -> int:
        return self.inner.workers

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any],
            on_done: Any = None) -> list[Any]:
        out = self.inner.map(_timed, [(fn, item) for item in items])
        cpu = [c for _, c in out]
        self.batches += 1
        self.runs += len(items)
        self.simulated_s += sum(float(getattr(item, "duration", 0.0)) for item in items)
        self.cpu_s += sum(cpu)
        for item, c in zip(items, cpu, strict=True):
            tally = self.by_duration.setdefault(float(getattr(item, "duration", 0.0)), [0, 0.0])
            tally[0] += 1
            tally[1] += c
        free = [0.0] * min(self.workers, max(len(cpu), 1))
        for c in cpu:
            heapq.heappush(free, heapq.heappop(free) + c)
        self.quiet_wall_s += max(free, default=0.0)
        return [r for r, _ in out]

    def close(self) -> None:
        self.inner.close()

    def __enter__(self) -> Metered:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def report(self, wall_s: float) -> str:
        return (f"  work: {self.batches} batches, {self.runs} runs, {self.simulated_s:.0f} "
                f"simulated s, {self.cpu_s:.1f} CPU-s in the workers = "
                f"{self.cpu_s / max(self.simulated_s, 1e-9):.5f} CPU-s per simulated s; "
                f"replayed on {self.workers} quiet processes: {self.quiet_wall_s:.1f} s "
                f"(measured wall {wall_s:.1f} s)\n" + "\n".join(
                    f"    runs of {d:g} s: {n:.0f}, {c:.1f} CPU-s = {c / n:.3f} CPU-s a run"
                    for d, (n, c) in sorted(self.by_duration.items())))


#: The model behind the fit's measurements (undisclosed to the fit, which starts at Table 1).
FIT_TRUTH = {"mu_n": 0.95, "mu_tf": 0.46, "k_w_scale": 1.8, "k_A": 46.0}
FIT_NOISE_M_S = 5e-4


def fit_measurements(executor: Executor) -> list[Any]:
    """The 12 conditions made by the model at FIT_TRUTH, three noisy trials each (seeded)."""
    from snake_msgs_py.summary import SIMULATOR_DIRECTION
    from snake_sim.fit_data import Condition
    from snake_sim.params import with_study_values

    true = with_study_values(RobotParams(), FIT_TRUTH)
    cells = [(d, s, p) for d, s in SIMULATOR_DIRECTION.items() for p in PRESSURES]
    rng = np.random.default_rng(17)
    t0 = time.perf_counter()
    measured = executor.map(run_speed, [RunSpec("valves", p, s, 60.0, true) for _, s, p in cells])
    print(f"measurements: {len(cells)} runs x 60 s in {time.perf_counter() - t0:.1f} s")
    conditions = []
    for (d, _, p), v in zip(cells, measured, strict=True):
        trials = v + rng.normal(0.0, FIT_NOISE_M_S, 3)
        conditions.append(Condition(d, p, 3, float(trials.mean()),
                                    float(trials.std(ddof=1)), 60.0))
    return conditions


def _loaded(load: float) -> str:
    # the fit's own workers fill both cores, so only the load at its start tells of other work
    return ": LOADED" if load > (os.cpu_count() or 1) / 2 else ""


def bench_fit(jobs: int, search: bool = True) -> None:
    from snake_sim.fit_report import correlation_line
    from snake_sim.fit_solver import fit

    with LocalExecutor(jobs) as local:
        conditions = fit_measurements(local)
        names = list(FIT_TRUTH)
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        metered = Metered(local)
        result = fit(conditions, names, RobotParams(), dict(DEFAULT_RANGES), metered,
                     progress=False, search=search)
        wall = time.perf_counter() - t0
    end = os.getloadavg()[0]
    how = "searched with short runs" if search else "60 s runs throughout (--no-search)"
    print(f"fit {', '.join(names)} to {len(conditions)} conditions x 60 s ({how}) on {jobs} "
          f"processes: "
          f"{wall:.1f} s wall (load average {load:.1f} -> {end:.1f} on {os.cpu_count()} "
          f"cores{_loaded(load)}), {result.runs} runs ({result.message})")
    print(metered.report(wall))
    for n in names:
        err = (result.values[n] - FIT_TRUTH[n]) / result.ci95[n]
        print(f"  {n} = {result.values[n]:.4g} ± {result.ci95[n]:.2g} (true {FIT_TRUTH[n]:g}; "
              f"error {err:+.2f} half-widths)")
    worst = max(abs(r) / s for r, s in zip(result.residuals, result.sigma, strict=True))
    print(f"  RMS {result.rms_residual_m_s * 1e3:.4f} mm/s; largest residual {worst:.2f} "
          f"trial-stds; {correlation_line(result)}")


def bench_starts(jobs: int, starts: int = 4, seed: int = 1) -> None:
    """The fit from Table 1 and `starts` Sobol starts, as `snake-sim fit --starts` runs them."""
    from snake_sim.fit_report import format_optima
    from snake_sim.fit_solver import fit
    from snake_sim.fit_starts import distinct_optima, fit_starts, sobol_starts

    names = list(FIT_TRUTH)
    ranges = dict(DEFAULT_RANGES)
    with LocalExecutor(jobs) as local:
        conditions = fit_measurements(local)
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        main = fit(conditions, names, RobotParams(), ranges, local, progress=False)
        t_main = time.perf_counter() - t0
        others = fit_starts(conditions, names, RobotParams(), ranges, local,
                            sobol_starts(names, ranges, starts, seed), progress=False)
        wall = time.perf_counter() - t0
    end = os.getloadavg()[0]
    runs = main.runs + sum(r.runs for r in others)
    print(f"fit {', '.join(names)} to {len(conditions)} conditions x 60 s with --starts "
          f"{starts} (seed {seed}) on {jobs} processes: {wall:.1f} s wall, of which the fit "
          f"from Table 1 {t_main:.1f} s (load average {load:.1f} -> {end:.1f} on "
          f"{os.cpu_count()} cores{_loaded(load)}); {runs} runs ({main.runs} from Table 1, "
          f"{', '.join(str(r.runs) for r in others)} from the starts)")
    print(format_optima(distinct_optima(main, others), starts))
    for k, r in enumerate(others, 1):
        print(f"  start {k}: chi2 {r.chi2:.4g} ({r.message})")


def main() -> None:
    parser = argparse.ArgumentParser(description=described(__doc__))
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--skip-dask", action="store_true")
    parser.add_argument("--skip-throughput", action="store_true")
    parser.add_argument("--skip-fit", action="store_true")
    parser.add_argument("--skip-starts", action="store_true",
                        help="leave out the fit with --starts 4")
    parser.add_argument("--no-search", action="store_true",
                        help="fit with 60 s runs throughout, as before the short-run search")
    parser.add_argument("--blocks", type=int, default=10,
                        help="alternate the executors in this many blocks of runs (default 10)")
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores; load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}"
          " at the start (other work shares this machine)", flush=True)
    warm_up()
    if not args.skip_throughput:
        bench_throughput(args.runs, args.duration, args.jobs, not args.skip_dask, args.blocks)
    if not args.skip_fit:
        bench_fit(args.jobs, search=not args.no_search)
    if not args.skip_starts:
        bench_starts(args.jobs)
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} at the end")


if __name__ == "__main__":
    with load_reported():
        main()
