"""The gait's waveform of docs/model.md: phases of the six actuators, the valves' square wave
and the times of its edges. The gait node's scheduler and the simulator both take it from here.

Actuator order is the robot's (snake_msgs_py.robot): index 2*(s-1) + side, segment s = 1 tail,
2 middle, 3 head, side 0 left, 1 right. The head leads; each segment lags the one ahead by
`shift_percent` of the period; left and right are in antiphase. The gait's `reverse`
(snake_msgs_py.directions) swaps the head's and the tail's signals, so the wave runs from tail
to head.
"""

from __future__ import annotations

import math

import numpy as np

from snake_msgs_py.directions import GAIT_DIRECTIONS, REVERSE, check_direction
from snake_msgs_py.robot import N_SEGMENTS

#: The gait's modes: left and right in antiphase, or both chambers of a segment together.
MODES: tuple[str, ...] = ("undulation", "peristaltic")


def segment_lag_fractions(shift_percent: float, direction: str = "forward",
                          segments: int = N_SEGMENTS) -> np.ndarray:
    """Lag of each segment's left signal (tail first) as a fraction of the period.

    `segments` is the robot's three but for a simulated chain of another length
    (snake_sim's axial model): the head leads and each segment lags the one ahead of it.
    """
    check_direction(direction, GAIT_DIRECTIONS)
    lag = shift_percent / 100.0
    lags = lag * np.arange(segments - 1, -1, -1, dtype=float)  # head leads, tail lags most
    return lags[::-1].copy() if direction == REVERSE else lags


def actuator_phases(shift_percent: float, direction: str = "forward",
                    segments: int = N_SEGMENTS) -> np.ndarray:
    """psi_k of docs/model.md (rad) for the actuators (two a segment), contract order."""
    left = -2.0 * math.pi * segment_lag_fractions(shift_percent, direction, segments)
    return np.stack([left, left + math.pi], axis=1).reshape(-1)


def valve_pattern(t: float, period: float, shift_percent: float,
                  direction: str = "forward", mode: str = "undulation",
                  segments: int = N_SEGMENTS) -> tuple[int, ...]:
    """The six valve states at time t (1 open, 0 vented), contract order.

    A segment's left valve is open during the first half of its own period (the model's
    sin(2 pi t / T + psi) > 0). In undulation the right valve is its complement; in the
    peristaltic mode both chambers of a segment open together.
    """
    if mode not in MODES:
        raise ValueError(f"mode = {mode!r}; allowed: {', '.join(MODES)}")
    states: list[int] = []
    for lag in segment_lag_fractions(shift_percent, direction, segments):
        left = int(((t / period) - lag) % 1.0 < 0.5)
        states += [left, left if mode == "peristaltic" else 1 - left]
    return tuple(states)


def edge_times(t0: float, t1: float, period: float, shift_percent: float,
               direction: str = "forward", segments: int = N_SEGMENTS) -> np.ndarray:
    """Sorted times in (t0, t1] at which some valve of the pattern changes state."""
    times: list[float] = []
    half = period / 2.0
    for lag in segment_lag_fractions(shift_percent, direction, segments):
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
