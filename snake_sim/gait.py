"""The gait of docs/model.md: phases of the six actuators and the valves' square wave.

Actuator order is the contract's (snake_msgs_py.contract): index 2*(s-1) + side, segment s = 1
tail, 2 middle, 3 head, side 0 left, 1 right. The head leads; each segment lags the one ahead by
`shift_percent` of the period; left and right are in antiphase. Reverse signals swap the head's
and the tail's signals, so the wave runs from tail to head.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

Direction = Literal["forward", "reverse"]
Mode = Literal["undulation", "peristaltic"]
DIRECTIONS: tuple[str, ...] = ("forward", "reverse")
MODES: tuple[str, ...] = ("undulation", "peristaltic")


def segment_lag_fractions(shift_percent: float, direction: str = "forward") -> np.ndarray:
    """Lag of each segment's left signal (tail, middle, head) as a fraction of the period."""
    if direction not in DIRECTIONS:
        raise ValueError(f"direction = {direction!r}; allowed: {', '.join(DIRECTIONS)}")
    lag = shift_percent / 100.0
    lags = np.array([2.0 * lag, lag, 0.0])  # head leads, tail lags most
    return lags[::-1].copy() if direction == "reverse" else lags


def actuator_phases(shift_percent: float, direction: str = "forward") -> np.ndarray:
    """psi_k of docs/model.md (rad) for the six actuators, contract order."""
    left = -2.0 * math.pi * segment_lag_fractions(shift_percent, direction)
    return np.stack([left, left + math.pi], axis=1).reshape(-1)


def valve_pattern(t: float, period: float, shift_percent: float,
                  direction: str = "forward", mode: str = "undulation") -> tuple[int, ...]:
    """The six valve states at time t (1 open, 0 vented), contract order.

    A segment's left valve is open during the first half of its own period (the model's
    sin(2 pi t / T + psi) > 0). In undulation the right valve is its complement; in the
    peristaltic mode both chambers of a segment open together.
    """
    if mode not in MODES:
        raise ValueError(f"mode = {mode!r}; allowed: {', '.join(MODES)}")
    states: list[int] = []
    for lag in segment_lag_fractions(shift_percent, direction):
        left = int(((t / period) - lag) % 1.0 < 0.5)
        states += [left, left if mode == "peristaltic" else 1 - left]
    return tuple(states)


def edge_times(t0: float, t1: float, period: float, shift_percent: float,
               direction: str = "forward") -> np.ndarray:
    """Sorted times in (t0, t1] at which some valve of the pattern changes state."""
    times: list[float] = []
    half = period / 2.0
    for lag in segment_lag_fractions(shift_percent, direction):
        first = math.floor((t0 - lag * period) / half) + 1
        k = first
        while True:
            te = lag * period + k * half
            if te > t1 + 1e-12:
                break
            if te > t0 + 1e-12:
                times.append(te)
            k += 1
    return np.unique(np.round(np.array(times, dtype=float), 12))
