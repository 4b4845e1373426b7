"""The undulation speed exactly as docs/model.md defines it."""

from __future__ import annotations

import math

import numpy as np

WARMUP_PERIODS = 2


class MetricError(ValueError):
    """The trajectory is too short or not sampled where the metric needs it."""


def measurement_window(t: np.ndarray, period: float,
                       warmup_periods: int = WARMUP_PERIODS) -> tuple[int, int]:
    """Sample indices (start, end) of the window: after the warm-up, whole periods only."""
    start_t = warmup_periods * period
    whole = math.floor((t[-1] - start_t) / period + 1e-9)
    if whole < 1:
        raise MetricError(f"a run of {t[-1]:g} s is too short to measure a speed: it needs "
                          f"{warmup_periods} periods of warm-up plus at least one whole period, "
                          f"at least {start_t + period:g} s")
    end_t = start_t + whole * period
    i0, i1 = int(np.argmin(np.abs(t - start_t))), int(np.argmin(np.abs(t - end_t)))
    spacing = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    if abs(t[i0] - start_t) > 1e-6 + 1e-3 * spacing or abs(t[i1] - end_t) > 1e-6 + 1e-3 * spacing:
        raise MetricError(f"no samples at the window's ends {start_t:g} s and {end_t:g} s")
    return i0, i1


def undulation_speed(t: np.ndarray, com: np.ndarray, tail: np.ndarray, head: np.ndarray,
                     period: float, warmup_periods: int = WARMUP_PERIODS) -> float:
    """Signed speed (m/s) of the centre of mass along the mean body axis; > 0 is head first.

    t (n,), com, tail (p_1) and head (p_9) as (n, 2). Over the window the displacement of the
    centre of mass is projected on the mean of the unit vectors from p_1 to p_9, normalized,
    and divided by the window's length.
    """
    i0, i1 = measurement_window(t, period, warmup_periods)
    axis = head[i0:i1 + 1] - tail[i0:i1 + 1]
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    mean_axis = axis.mean(axis=0)
    norm = float(np.linalg.norm(mean_axis))
    if norm == 0.0:
        raise MetricError("the body axis averages to zero over the window: no direction")
    displacement = com[i1] - com[i0]
    return float(displacement @ (mean_axis / norm)) / float(t[i1] - t[i0])
