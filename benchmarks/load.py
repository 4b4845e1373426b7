"""What load a benchmark ran under: every benchmark prints it at its start and its end.

A timing taken while other processes share the cores is slower and noisier than a quiet one, and
a ratio of two timings can move too (MuJoCo's CPU time inflates more under contention than the
simulator's). So each benchmark says the 1-minute load average and the core count when it
starts and ends, and a figure taken while other work loads the machine carries the mark LOADED.

What is judged is the load of the other work: the load average minus the benchmark's own share
of it. A benchmark busy on one core reads about 1 on its own after a minute, which on 2 cores
would otherwise count as loaded on a quiet machine. Its share is estimated from its own CPU
time (this process and the children it has waited for): busy a fraction u of the time since
it started, it adds about u (1 - exp(-elapsed / 60 s)) to the 1-minute average, which is an
exponential average with that time constant. A figure is LOADED when the rest is above half the
cores.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager

#: The 1-minute load average's time constant (s).
LOAD_TIME_CONSTANT = 60.0

_START_WALL = time.monotonic()
_START_CPU = sum(os.times()[:4])


def cores() -> int:
    return os.cpu_count() or 1


def load_average() -> float:
    """The 1-minute load average."""
    return os.getloadavg()[0]


def own_load() -> float:
    """This benchmark's own share of the 1-minute load average, from its CPU time since its
    start (the import of this module)."""
    elapsed = time.monotonic() - _START_WALL
    if elapsed <= 0.0:
        return 0.0
    busy = (sum(os.times()[:4]) - _START_CPU) / elapsed
    return max(busy, 0.0) * (1.0 - math.exp(-elapsed / LOAD_TIME_CONSTANT))


def other_load() -> float:
    """The load average less this benchmark's own share: the other work on the machine."""
    return max(load_average() - own_load(), 0.0)


def is_loaded() -> bool:
    """True when the other work's load is above half the cores: figures then are loaded."""
    return other_load() > cores() / 2


def mark() -> str:
    """'' on a quiet machine, else ' [LOADED: ...]' with the load: append to a figure."""
    if not is_loaded():
        return ""
    return (f" [LOADED: load average {load_average():.2f} on {cores()} cores, "
            f"{other_load():.2f} of it other work]")


def print_load(when: str) -> None:
    state = ("LOADED (other work above half the cores)" if is_loaded()
             else "quiet (other work at most half the cores)")
    print(f"load average at {when}: {load_average():.2f} (1 min) on {cores()} cores, of "
          f"which about {own_load():.2f} this benchmark's own and {other_load():.2f} other "
          f"work: {state}", flush=True)


@contextmanager
def load_reported() -> Iterator[None]:
    """Print the load at the start and at the end (also when the benchmark fails)."""
    print_load("start")
    try:
        yield
    finally:
        print_load("end")
