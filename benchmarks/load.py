"""What load a benchmark ran under: every benchmark prints it at its start and its end.

A timing taken while other processes share the cores is slower and noisier than a quiet one, and
a ratio of two timings can move too (MuJoCo's CPU time inflates more under contention than the
simulator's). So each benchmark says the 1-minute load average and the core count when it
starts and ends, and a figure taken at a load above half the cores carries the mark LOADED.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager


def cores() -> int:
    return os.cpu_count() or 1


def load_average() -> float:
    """The 1-minute load average."""
    return os.getloadavg()[0]


def is_loaded() -> bool:
    """True when the load average is above half the cores: figures then are loaded figures."""
    return load_average() > cores() / 2


def mark() -> str:
    """'' on a quiet machine, else ' [LOADED: load average x on n cores]': append to a figure."""
    if not is_loaded():
        return ""
    return f" [LOADED: load average {load_average():.2f} on {cores()} cores]"


def print_load(when: str) -> None:
    state = "LOADED (above half the cores)" if is_loaded() else "quiet"
    print(f"load average at {when}: {load_average():.2f} (1 min) on {cores()} cores: {state}",
          flush=True)


@contextmanager
def load_reported() -> Iterator[None]:
    """Print the load at the start and at the end (also when the benchmark fails)."""
    print_load("start")
    try:
        yield
    finally:
        print_load("end")
