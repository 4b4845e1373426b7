"""The paper's Fig. 4 study: undulation speed over amplitudes, per direction, in parallel."""

from __future__ import annotations

import csv
import multiprocessing
import os
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from snake_sim.params import RobotParams
from snake_sim.simulate import run_tanh
from snake_sim.snake import DEFAULT_DT

DEFAULT_AMPLITUDES = tuple(float(a) for a in range(5, 41, 5))
DEFAULT_DIRECTIONS = ("forward", "reverse-friction")


@dataclass(frozen=True)
class SweepPoint:
    direction: str
    amplitude_N: float
    speed_m_s: float


def _speed(direction: str, amplitude: float, duration: float, params: RobotParams,
           dt: float) -> SweepPoint:
    result = run_tanh(amplitude, duration, direction, params, dt)
    return SweepPoint(direction, amplitude, result.speed_m_s)


def sweep(amplitudes: Sequence[float] = DEFAULT_AMPLITUDES,
          directions: Sequence[str] = DEFAULT_DIRECTIONS, duration: float = 20.0,
          params: RobotParams | None = None, dt: float = DEFAULT_DT, jobs: int | None = None,
          progress: Callable[[int, int, SweepPoint], None] | None = None) -> list[SweepPoint]:
    """Speed of every (direction, amplitude), sorted as given; runs on `jobs` processes."""
    params = params or RobotParams()
    tasks = [(d, float(a)) for d in directions for a in amplitudes]
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(tasks)))
    done: dict[tuple[str, float], SweepPoint] = {}
    if jobs == 1:
        for n, (d, a) in enumerate(tasks, 1):
            done[(d, a)] = point = _speed(d, a, duration, params, dt)
            if progress:
                progress(n, len(tasks), point)
    else:
        _speed(tasks[0][0], tasks[0][1], 3 * params.period, params, dt)  # compile once, here
        with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork")) as pool:
            futures = [pool.submit(_speed, d, a, duration, params, dt) for d, a in tasks]
            for n, future in enumerate(as_completed(futures), 1):
                point = future.result()
                done[(point.direction, point.amplitude_N)] = point
                if progress:
                    progress(n, len(tasks), point)
    return [done[task] for task in tasks]


def print_progress(n: int, total: int, point: SweepPoint) -> None:
    print(f"[{n}/{total}] {point.direction:>16} A = {point.amplitude_N:5.1f} N: "
          f"{point.speed_m_s * 100:+.3f} cm/s", file=sys.stderr, flush=True)


def write_csv(points: Sequence[SweepPoint], path: str | Path) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["direction", "amplitude_N", "speed_m_s"])
        for p in points:
            w.writerow([p.direction, f"{p.amplitude_N:g}", f"{p.speed_m_s:.9g}"])
