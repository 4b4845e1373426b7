"""Figures of the studies: a fit's measured and modelled speeds, a sensitivity study's indices."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display is needed or assumed
import matplotlib.pyplot as plt
import numpy as np

from snake_sim.fit_holdout import Prediction
from snake_sim.fit_solver import FitResult
from snake_sim.sensitivity import SensitivityResult


@dataclass(frozen=True)
class FitSeries:
    """One direction of the fit's figure, as drawn (m/s; std NaN where n = 1).

    fitted: (pressure, measured mean, std, model before, model after) of each fitted condition;
    held: (pressure, measured mean, std, model's prediction) of each held-out one; line: the
    fitted model through both, by pressure.
    """

    direction: str
    fitted: list[tuple[float, float, float, float, float]]
    held: list[tuple[float, float, float, float]]
    line: list[tuple[float, float]]


def fit_series(result: FitResult, predictions: Sequence[Prediction] = ()) -> list[FitSeries]:
    """What plot_fit draws, per direction: the fitted and held-out conditions apart."""
    directions = list(dict.fromkeys([*(c.direction for c in result.conditions),
                                     *(p.condition.direction for p in predictions)]))
    out = []
    for d in directions:
        fitted = sorted((c.pressure_MPa, c.mean_speed_m_s, float(s) if c.n > 1 else math.nan,
                         float(b), float(a))
                        for c, s, b, a in zip(result.conditions, result.sigma,
                                              result.model_before, result.model_after,
                                              strict=True) if c.direction == d)
        held = sorted((p.condition.pressure_MPa, p.condition.mean_speed_m_s,
                       p.sigma_m_s if p.condition.n > 1 else math.nan, p.model_m_s)
                      for p in predictions if p.condition.direction == d)
        line = sorted([(r[0], r[4]) for r in fitted] + [(h[0], h[3]) for h in held])
        out.append(FitSeries(d, fitted, held, line))
    return out


def plot_fit(result: FitResult, path: str | Path,
             predictions: Sequence[Prediction] = ()) -> None:
    """Measured speeds (± std) against pressure per direction, with the model before and after.

    Held-out conditions (`--holdout`) are drawn apart: open squares for their measurements and
    crosses for the fitted model's predictions; the fitted line runs through both.
    """
    fig, ax = plt.subplots(figsize=(6.8, 4.4))
    for k, series in enumerate(fit_series(result, predictions)):
        colour = f"C{k}"
        d = series.direction
        if series.fitted:
            P, mean, std, before, _ = (np.array(col) for col in zip(*series.fitted, strict=True))
            ax.errorbar(P, mean * 100, yerr=np.nan_to_num(std) * 100, fmt="o", color=colour,
                        capsize=3, label=f"{d}: measured, fitted")
            ax.plot(P, before * 100, "--", color=colour, alpha=0.6, label=f"{d}: model before")
        if series.held:
            hP, hmean, hstd, hmodel = (np.array(col) for col in zip(*series.held, strict=True))
            ax.errorbar(hP, hmean * 100, yerr=np.nan_to_num(hstd) * 100, fmt="s",
                        mfc="none", color=colour, capsize=3, label=f"{d}: measured, held out")
            ax.plot(hP, hmodel * 100, "x", color=colour, ms=8, mew=2,
                    label=f"{d}: model's prediction")
        ax.plot([x for x, _ in series.line], [y * 100 for _, y in series.line], "-",
                color=colour, label=f"{d}: model fitted")
    ax.axhline(0.0, color="grey", lw=0.8)
    ax.set_xlabel("regulator pressure (MPa)")
    ax.set_ylabel("undulation speed (cm/s; + head first, − tail first)")
    fitted = ", ".join(f"{n} = {result.values[n]:.3g}" for n in result.names)
    ax.set_title(f"fit: {fitted}; RMS {result.rms_residual_m_s * 1e3:.2f} mm/s", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_sensitivity(result: SensitivityResult, path: str | Path) -> None:
    """One panel per output: Morris mu* (with sigma) or Sobol S1 and ST, per variable."""
    n = len(result.outputs)
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.6 * rows), squeeze=False)
    y = np.arange(len(result.names))
    for k, out in enumerate(result.outputs):
        ax = axes[k // cols][k % cols]
        table = result.indices[out]
        if result.method == "morris":
            ax.barh(y, [table[v]["mu_star"] * 1e3 for v in result.names], color="C0",
                    label="mu*")
            ax.plot([table[v]["sigma"] * 1e3 for v in result.names], y, "k|", ms=10,
                    label="sigma")
            ax.set_xlabel("mm/s over the range")
        else:
            ax.barh(y - 0.2, [table[v]["S1"] for v in result.names], height=0.4, label="S1")
            ax.barh(y + 0.2, [table[v]["ST"] for v in result.names], height=0.4, label="ST")
            ax.set_xlabel("share of variance")
        ax.set_yticks(y, result.names, fontsize=7)
        ax.set_title(out, fontsize=8)
        ax.grid(alpha=0.3, axis="x")
        if k == 0:
            ax.legend(fontsize=7)
    for k in range(n, rows * cols):
        axes[k // cols][k % cols].axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
