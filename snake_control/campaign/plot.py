"""campaign.png, in the form of the paper's Fig. 12: speed against pressure, forward and reverse.

Mean speed of each condition with its standard deviation as error bars, and the offline model's
prediction (run_valves, same condition and duration) as a line of the same colour. No ROS.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from snake_control.campaign.results import SummaryRow

COLOURS = {"forward": "tab:blue", "reverse": "tab:red"}


def write_plot(path: Path, rows: Sequence[SummaryRow], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for direction in dict.fromkeys(r.direction for r in rows):
        mine = sorted((r for r in rows if r.direction == direction), key=lambda r: r.pressure_MPa)
        colour = COLOURS.get(direction, "k")
        measured = [r for r in mine if r.mean_speed_m_s is not None]
        if measured:
            ax.errorbar([r.pressure_MPa for r in measured],
                        [100 * r.mean_speed_m_s for r in measured],  # type: ignore[operator]
                        yerr=[100 * (r.std_speed_m_s or 0.0) for r in measured],
                        fmt="o", color=colour, capsize=4, ms=6,
                        label=f"{direction}: mean ± std of {max(r.n for r in measured)} trials")
        model = [r for r in mine if r.model_speed_m_s is not None]
        if model:
            ax.plot([r.pressure_MPa for r in model],
                    [100 * r.model_speed_m_s for r in model],  # type: ignore[operator]
                    "--", color=colour, lw=1.5, label=f"{direction}: model (run_valves)")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("pressure (MPa)")
    ax.set_ylabel("undulation speed (cm/s, + head first)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
