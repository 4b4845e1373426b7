"""What a campaign writes: trials.csv (one row per trial) and summary.csv (one per condition).

summary.csv's columns and direction names are snake_msgs_py.summary's, shared with its readers.

No ROS import. trials.csv is rewritten whole (to a temporary file, then renamed) after every
trial, in the protocol's order, so the trials done are on disk the moment they end and a crash
never leaves half a file. A trial cut short by Ctrl-C is kept with `status` = incomplete;
`--resume` reruns it and every trial not yet in the file.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from snake_control.campaign.config import CampaignConfig
from snake_msgs_py.summary import SIMULATOR_DIRECTION, SUMMARY_COLUMNS

TRIAL_COLUMNS = ("direction", "pressure_MPa", "trial", "duration_s", "speed_m_s", "distance_m",
                 "source", "bag", "status")
#: Where the speed came from: the simulation's odometry, a pose tracker, the operator's distance.
SOURCES = ("odom", "tracker", "operator")
COMPLETE = "complete"
INCOMPLETE = "incomplete"


@dataclass(frozen=True, order=True)
class TrialKey:
    """One trial of the protocol: direction, pressure (MPa), trial number from 1."""

    direction: str
    pressure_MPa: float
    trial: int

    @property
    def condition(self) -> tuple[str, float]:
        return self.direction, self.pressure_MPa

    @property
    def bag_name(self) -> str:
        """bags/<direction>_<pressure>_<trial>, e.g. forward_0.4_1."""
        return f"{self.direction}_{self.pressure_MPa:g}_{self.trial}"

    def describe(self) -> str:
        return f"{self.direction} {self.pressure_MPa:g} MPa trial {self.trial}"


def protocol(config: CampaignConfig) -> list[TrialKey]:
    """Every trial, in the order they run: direction, then pressure, then trial number."""
    return [TrialKey(d, p, k) for d in config.directions for p in config.pressures_MPa
            for k in range(1, config.trials + 1)]


@dataclass(frozen=True)
class TrialRow:
    """One row of trials.csv; None is an empty cell (no value)."""

    key: TrialKey
    duration_s: float
    speed_m_s: float | None
    distance_m: float | None
    source: str
    bag: str
    status: str = COMPLETE

    @property
    def complete(self) -> bool:
        return self.status == COMPLETE

    def incomplete(self, ran_s: float) -> TrialRow:
        """This row marked as cut short after `ran_s` s: no speed."""
        return replace(self, duration_s=ran_s, speed_m_s=None, source="", status=INCOMPLETE)

    def cells(self) -> list[str]:
        return [self.key.direction, f"{self.key.pressure_MPa:g}", str(self.key.trial),
                _num(self.duration_s), _num(self.speed_m_s), _num(self.distance_m),
                self.source, self.bag, self.status]


def _num(x: float | None) -> str:
    return "" if x is None or not math.isfinite(x) else repr(float(x))


def _opt(cell: str) -> float | None:
    return float(cell) if cell.strip() else None


def write_csv_atomic(path: Path, header: Sequence[str], rows: Iterable[Sequence[str]]) -> None:
    """Write the whole file to path.tmp, flush it to disk, then rename it over `path`."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_trials(path: Path, rows: Iterable[TrialRow]) -> None:
    """trials.csv in the protocol's order (sorted by key)."""
    write_csv_atomic(path, TRIAL_COLUMNS, [r.cells() for r in sorted(rows, key=lambda r: r.key)])


class ResultsError(ValueError):
    """trials.csv is not one this program wrote."""


def read_trials(path: Path) -> list[TrialRow]:
    """The rows of a trials.csv; ResultsError naming the line if one is malformed."""
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None or tuple(header) != TRIAL_COLUMNS:
            raise ResultsError(f"{path}: header {header!r}; expected {','.join(TRIAL_COLUMNS)}")
        rows = []
        for line, cells in enumerate(reader, start=2):
            try:
                d, p, k, dur, speed, dist, source, bag, status = cells
                rows.append(TrialRow(TrialKey(d, float(p), int(k)), float(dur), _opt(speed),
                                     _opt(dist), source, bag, status))
            except ValueError as exc:
                raise ResultsError(f"{path}:{line}: {cells!r} ({exc})") from None
    return rows


@dataclass(frozen=True)
class SummaryRow:
    """One condition: n complete trials with a speed, their mean and (sample) std, the model."""

    direction: str
    pressure_MPa: float
    n: int
    mean_speed_m_s: float | None
    std_speed_m_s: float | None
    model_speed_m_s: float | None

    def cells(self) -> list[str]:
        return [self.direction, f"{self.pressure_MPa:g}", str(self.n),
                _num(self.mean_speed_m_s), _num(self.std_speed_m_s),
                _num(self.model_speed_m_s)]


def summarize(config: CampaignConfig, rows: Iterable[TrialRow],
              model_speeds: dict[tuple[str, float], float | None]) -> list[SummaryRow]:
    """One row per condition of the protocol, from the complete trials that have a speed.

    std is the sample standard deviation (n - 1), empty below two trials.
    """
    by_condition: dict[tuple[str, float], list[float]] = {}
    for r in rows:
        if r.complete and r.speed_m_s is not None:
            by_condition.setdefault(r.key.condition, []).append(r.speed_m_s)
    out = []
    for d in config.directions:
        for p in config.pressures_MPa:
            speeds = np.array(by_condition.get((d, p), []))
            n = len(speeds)
            out.append(SummaryRow(d, p, n, float(speeds.mean()) if n else None,
                                  float(speeds.std(ddof=1)) if n >= 2 else None,
                                  model_speeds.get((d, p))))
    return out


def write_summary(path: Path, rows: Iterable[SummaryRow]) -> None:
    write_csv_atomic(path, SUMMARY_COLUMNS, [r.cells() for r in rows])


def model_speed(config: CampaignConfig, direction: str, pressure_mpa: float) -> float:
    """The offline model's speed (snake_sim run_valves) for one condition and the duration."""
    from snake_sim.params import load_params
    from snake_sim.simulate import run_valves

    params = load_params(config.robot_params or None).replace(
        period=config.period, shift_percent=float(config.shift_percent))
    result = run_valves(pressure_mpa, config.duration_s, SIMULATOR_DIRECTION[direction], params,
                        mode=config.mode)
    return result.speed_m_s


def model_speeds(config: CampaignConfig) -> dict[tuple[str, float], float | None]:
    """model_speed for every condition of the protocol."""
    return {(d, p): model_speed(config, d, p)
            for d in config.directions for p in config.pressures_MPa}
