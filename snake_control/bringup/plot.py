"""The path plot: the centre of mass over the run, with eight snapshots of the body."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from snake_control.bringup.report import Recording, Track

SNAPSHOTS = 8


def write_plot(path: Path, track: Track, rec: Recording, t0: float, title: str) -> None:
    """A PNG of `track` (times from t0) with the recorded body poses at evenly spaced times."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.plot(track.com[:, 0], track.com[:, 1], "k-", lw=1.5, label="centre of mass")
    inside = np.flatnonzero((rec.pose_t >= t0) & (rec.pose_t <= t0 + track.t[-1]))
    cmap = plt.get_cmap("viridis")
    if len(inside):
        picks = inside[np.linspace(0, len(inside) - 1, SNAPSHOTS).round().astype(int)]
        for n, i in enumerate(picks):
            xy, colour = rec.poses[i], cmap(n / (SNAPSHOTS - 1))
            ax.plot(xy[:, 0], xy[:, 1], "-o", color=colour, ms=2.5, lw=1.2,
                    label=f"t = {rec.pose_t[i] - t0:.0f} s")
            ax.plot(xy[-1, 0], xy[-1, 1], "^", color=colour, ms=6)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x in odom (m)")
    ax.set_ylabel("y in odom (m)")
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
