"""Predictions on conditions the fit did not see: a calibration earns trust by predicting.

`--holdout 0.45,0.55,0.65` sets aside every condition (both directions) at those pressures,
fits on the others, and runs the fitted model at the held-out ones. Each prediction is compared
with the measured mean in two units. The trial std as the fit weighs a condition (fit_data.sigmas:
its own std; with n = 1 or std 0, the median std of the fitted conditions, the fill the fit gave
its own): the issue's test, "within 3 stds", reads in this one. And the standard error of the
measured mean, that std / sqrt(n): how far the mean itself may be from the truth, so an error
of a few of these says the model, not the trials' noise, is off.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from snake_sim.executor import Executor
from snake_sim.fit_data import Condition, FitError, sigmas
from snake_sim.fit_solver import FitResult, condition_specs
from snake_sim.runs import run_speed

#: Pressures within this (MPa) of a hold-out pressure are that pressure.
SAME_PRESSURE_MPA = 1e-6


def parse_pressures(text: str) -> list[float]:
    """`0.45,0.55` as a list of MPa; a bad item raises FitError naming it."""
    out = []
    for item in text.split(","):
        try:
            out.append(float(item))
        except ValueError:
            raise FitError(f"--holdout = {text!r}: {item.strip()!r} is not a pressure; allowed "
                           "is a comma-separated list of pressures in MPa, e.g. 0.45") from None
    return out


def split(conditions: Sequence[Condition], pressures: Sequence[float],
          n_parameters: int) -> tuple[list[Condition], list[Condition]]:
    """(fitted, held out); refuses a pressure not in the file and a split too small to fit."""
    present = sorted({c.pressure_MPa for c in conditions})
    for p in pressures:
        if not any(abs(p - q) <= SAME_PRESSURE_MPA for q in present):
            raise FitError(f"--holdout {p:g} MPa: no condition at that pressure; allowed: "
                           f"{', '.join(f'{q:g}' for q in present)} MPa (the file's)")

    def held(c: Condition) -> bool:
        return any(abs(c.pressure_MPa - p) <= SAME_PRESSURE_MPA for p in pressures)

    fitted = [c for c in conditions if not held(c)]
    if len(fitted) < n_parameters:
        raise FitError(f"--holdout {','.join(f'{p:g}' for p in pressures)}: leaves "
                       f"{len(fitted)} condition(s) to fit {n_parameters} parameter(s); "
                       "need at least as many conditions as parameters")
    return fitted, [c for c in conditions if held(c)]


@dataclass(frozen=True)
class Prediction:
    """The fitted model at one held-out condition, against its measurement."""

    condition: Condition
    sigma_m_s: float   # the trial std as the fit weighs it; NaN when no condition has one
    model_m_s: float

    @property
    def sem_m_s(self) -> float:
        """The standard error of the measured mean: sigma / sqrt(n)."""
        return self.sigma_m_s / math.sqrt(self.condition.n)

    @property
    def error_m_s(self) -> float:
        return self.model_m_s - self.condition.mean_speed_m_s

    @property
    def error_stds(self) -> float:
        """(model - measured mean) / trial std."""
        return self.error_m_s / self.sigma_m_s

    @property
    def error_sems(self) -> float:
        """(model - measured mean) / standard error of the mean."""
        return self.error_m_s / self.sem_m_s

    def to_json(self) -> dict[str, Any]:
        c = self.condition

        def finite(x: float) -> float | None:
            return x if math.isfinite(x) else None

        return {"direction": c.direction, "pressure_MPa": c.pressure_MPa,
                "duration_s": c.duration_s, "n": c.n, "measured_m_s": c.mean_speed_m_s,
                "sigma_m_s": finite(self.sigma_m_s), "sem_m_s": finite(self.sem_m_s),
                "model_m_s": self.model_m_s, "error_stds": finite(self.error_stds),
                "error_sems": finite(self.error_sems)}


def held_sigma(condition: Condition, fitted: Sequence[Condition]) -> float:
    """The trial std the fit would give `condition` beside its own: its std, or (n = 1, std 0)
    the median of the fitted conditions' stds; NaN if none of them has one (unweighted fit)."""
    sigma, weighted = sigmas([*fitted, condition])
    return float(sigma[-1]) if weighted else math.nan


def predict(result: FitResult, held: Sequence[Condition], executor: Executor,
            dt: float | None = None) -> list[Prediction]:
    """The fitted model at each held-out condition, all runs in one batch."""
    speeds = executor.map(run_speed, condition_specs(held, result.params, dt))
    return [Prediction(c, held_sigma(c, result.conditions), float(v))
            for c, v in zip(held, speeds, strict=True)]
