"""The paper's Fig. 4 study: undulation speed over amplitudes, per direction, on an executor."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from snake_msgs_py.directions import FORWARD, REVERSE_FRICTION
from snake_sim.executor import Executor as ExecutorLike
from snake_sim.executor import LocalExecutor, OnDone
from snake_sim.params import RobotParams
from snake_sim.runs import RunSpec, run_speed

DEFAULT_AMPLITUDES = tuple(float(a) for a in range(5, 41, 5))
DEFAULT_DIRECTIONS = (FORWARD, REVERSE_FRICTION)


@dataclass(frozen=True)
class SweepPoint:
    direction: str
    amplitude_N: float
    speed_m_s: float


def sweep_specs(amplitudes: Sequence[float], directions: Sequence[str], duration: float,
                params: RobotParams, dt: float | None = None) -> list[RunSpec]:
    """The tanh-drive runs of a sweep, direction-major, in the order given."""
    return [RunSpec("tanh", float(a), d, duration, params, dt)
            for d in directions for a in amplitudes]


def sweep(amplitudes: Sequence[float] = DEFAULT_AMPLITUDES,
          directions: Sequence[str] = DEFAULT_DIRECTIONS, duration: float = 20.0,
          params: RobotParams | None = None, dt: float | None = None, jobs: int | None = None,
          on_done: OnDone | None = None,
          executor: ExecutorLike | None = None) -> list[SweepPoint]:
    """Speed of every (direction, amplitude), in the order given.

    Runs on `executor`, or on `jobs` local processes (default: all cores) when none is given.
    """
    specs = sweep_specs(amplitudes, directions, duration, params or RobotParams(), dt)
    if executor is None:
        with LocalExecutor(min(jobs or 0, len(specs)) or None) as local:
            speeds = local.map(run_speed, specs, on_done)
    else:
        speeds = executor.map(run_speed, specs, on_done)
    return [SweepPoint(s.direction, s.level, v) for s, v in zip(specs, speeds, strict=True)]


def write_csv(points: Sequence[SweepPoint], path: str | Path) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["direction", "amplitude_N", "speed_m_s"])
        for p in points:
            w.writerow([p.direction, f"{p.amplitude_N:g}", f"{p.speed_m_s:.9g}"])
