"""campaign.png, in the form of the paper's Fig. 12: each direction's speed against pressure.

Fig. 12 shows how fast the robot went each way. summary.csv is signed (positive head first), so
a reverse trial that travelled tail first has a negative speed there; the figure shows each
direction's speed along its own travel (snake_msgs_py.summary.TRAVEL_SIGN times the signed
speed: forward head first, reverse tail first), and says so on its axis. A direction that went
the other way than its wave pushes it shows below zero. Mean of each condition with its standard
deviation as error bars, and the offline model's prediction (run_valves, same condition and
duration), the same way round, as a line of the same colour. No ROS.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from snake_control.campaign.results import SummaryRow
from snake_msgs_py.summary import TRAVEL, TRAVEL_SIGN

COLOURS = {"forward": "tab:blue", "reverse": "tab:red"}
YLABEL = "speed along its travel (cm/s)\nforward: + head first; reverse: + tail first"


@dataclass(frozen=True)
class Series:
    """One direction as drawn: pressures (MPa), speeds along its travel and stds (cm/s)."""

    direction: str
    pressures: list[float]
    speeds_cm_s: list[float]
    stds_cm_s: list[float]
    trials: int
    model_pressures: list[float]
    model_cm_s: list[float]

    @property
    def label(self) -> str:
        return f"{self.direction} ({TRAVEL[self.direction]})"


def series(rows: Sequence[SummaryRow]) -> list[Series]:
    """Each direction's measured and modelled speeds along its travel (TRAVEL_SIGN * speed)."""
    out = []
    for direction in dict.fromkeys(r.direction for r in rows):
        mine = sorted((r for r in rows if r.direction == direction), key=lambda r: r.pressure_MPa)
        sign = TRAVEL_SIGN[direction]
        measured = [(r.pressure_MPa, r.mean_speed_m_s, r.std_speed_m_s, r.n) for r in mine
                    if r.mean_speed_m_s is not None]
        model = [(r.pressure_MPa, r.model_speed_m_s) for r in mine
                 if r.model_speed_m_s is not None]
        out.append(Series(direction, [p for p, *_ in measured],
                          [100 * sign * v for _, v, _, _ in measured],
                          [100 * (s or 0.0) for _, _, s, _ in measured],
                          max((n for *_, n in measured), default=0),
                          [p for p, _ in model], [100 * sign * v for _, v in model]))
    return out


def write_plot(path: Path, rows: Sequence[SummaryRow], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for line in series(rows):
        colour = COLOURS.get(line.direction, "k")
        if line.pressures:
            ax.errorbar(line.pressures, line.speeds_cm_s, yerr=line.stds_cm_s, fmt="o",
                        color=colour, capsize=4, ms=6,
                        label=f"{line.label}: mean ± std of {line.trials} trials")
        if line.model_pressures:
            ax.plot(line.model_pressures, line.model_cm_s, "--", color=colour, lw=1.5,
                    label=f"{line.label}: model (run_valves)")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("pressure (MPa)")
    ax.set_ylabel(YLABEL)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
