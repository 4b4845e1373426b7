"""Figures: a run's path with body snapshots (the paper's Fig. 3) and a sweep (Fig. 4)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display is needed or assumed
import matplotlib.pyplot as plt
import numpy as np

from snake_sim.simulate import Result


def plot_run(result: Result, path: str | Path, snapshots: int = 8, title: str = "") -> None:
    """Path of the centre of mass and evenly spaced snapshots of the body, coloured by time."""
    p = result.link_positions
    com = p.mean(axis=1)
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.plot(com[:, 0], com[:, 1], "k-", lw=1.5, label="centre of mass")
    idx = np.linspace(0, len(result.t) - 1, snapshots).round().astype(int)
    cmap = plt.get_cmap("viridis")
    for n, i in enumerate(idx):
        colour = cmap(n / max(len(idx) - 1, 1))
        ax.plot(p[i, :, 0], p[i, :, 1], "-o", color=colour, ms=2.5, lw=1.2,
                label=f"t = {result.t[i]:.0f} s")
        ax.plot(p[i, -1, 0], p[i, -1, 1], "^", color=colour, ms=6)  # head
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    speed = result.speed_m_s if result.t[-1] >= 3 * result.params.period else float("nan")
    ax.set_title(title or f"{result.info.get('drive', '')} {result.info.get('direction', '')}: "
                          f"speed {speed * 100:.2f} cm/s (head marked ^)")
    ax.legend(fontsize=7, ncol=2, loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_sweep(amplitudes: Sequence[float], speeds: Mapping[str, Sequence[float]],
               path: str | Path, xlabel: str = "actuation amplitude A (N)") -> None:
    """Speed against amplitude, one line per direction."""
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for direction, values in speeds.items():
        ax.plot(amplitudes, np.asarray(values) * 100.0, "-o", label=direction)
    ax.axhline(0.0, color="grey", lw=0.8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("undulation speed, head first (cm/s)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
