"""The measurements a fit explains: the conditions of a campaign's summary.csv, and their weights.

The file's schema (columns, direction names, their simulator directions) is
snake_msgs_py.summary's. One row per condition: `direction`, `pressure_MPa`, `n` trials,
`mean_speed_m_s`, `std_speed_m_s` (may be empty when n = 1) and optionally `duration_s` (default
60 s); other columns are ignored. A missing column or a bad value raises FitError naming the
line, the column, the value and what is allowed.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from snake_msgs_py.contract import PA_PER_MPA
from snake_msgs_py.summary import (
    DEFAULT_DURATION_S,
    DURATION_COLUMN,
    REQUIRED_COLUMNS,
    SIMULATOR_DIRECTION,
)
from snake_sim.simulate import SAMPLE_DT
from snake_sim.snake import DEFAULT_MAX_PRESSURE_PA


class FitError(ValueError):
    """Measurements or a fit request that cannot be fitted: one line says why."""


@dataclass(frozen=True)
class Condition:
    """One measured condition of the campaign."""

    direction: str
    pressure_MPa: float
    n: int
    mean_speed_m_s: float
    std_speed_m_s: float
    duration_s: float = DEFAULT_DURATION_S
    #: The gait's mode the campaign ran (`snake-sim fit --mode`; summary.csv does not say).
    mode: str = "undulation"

    @property
    def sim_direction(self) -> str:
        return SIMULATOR_DIRECTION[self.direction]

    def label(self) -> str:
        mode = "" if self.mode == "undulation" else f" {self.mode}"
        return f"{self.direction} {self.pressure_MPa:.2f} MPa {self.duration_s:g} s{mode}"


def _number(path: Path, line: int, column: str, text: str, allowed: str,
            ok: Callable[[float], bool]) -> float:
    try:
        x = float(text)
    except ValueError:
        x = math.nan
    if not (math.isfinite(x) and ok(x)):
        raise FitError(f"{path}, line {line}: {column} = {text!r}: allowed is {allowed}")
    return x


def read_measurements(path: str | Path) -> list[Condition]:
    """The conditions of a summary CSV; a missing column or a bad value raises FitError."""
    p = Path(path)
    try:
        f = open(p, newline="", encoding="utf-8")  # noqa: SIM115 (closed below)
    except OSError as err:
        raise FitError(f"cannot read measurements {p}: {err.strerror}") from None
    with f:
        reader = csv.DictReader(f)
        header = [name.strip() for name in reader.fieldnames or []]
        missing = [c for c in REQUIRED_COLUMNS if c not in header]
        if missing:
            raise FitError(f"{p}: missing column(s) {', '.join(missing)}; required: "
                           f"{', '.join(REQUIRED_COLUMNS)} (optional: {DURATION_COLUMN})")
        reader.fieldnames = header
        conditions = [_condition(p, reader.line_num,
                                 {k: (v or "").strip() for k, v in row.items() if k is not None})
                      for row in reader]
    if not conditions:
        raise FitError(f"{p}: no conditions (a header and no rows)")
    return conditions


def _condition(p: Path, line: int, cell: dict[str, str]) -> Condition:
    direction = cell["direction"]
    if direction not in SIMULATOR_DIRECTION:
        raise FitError(f"{p}, line {line}: direction = {direction!r}: allowed: "
                       f"{', '.join(SIMULATOR_DIRECTION)}")
    max_mpa = DEFAULT_MAX_PRESSURE_PA / PA_PER_MPA
    pressure = _number(p, line, "pressure_MPa", cell["pressure_MPa"],
                       f"a number > 0 and <= {max_mpa:g} MPa", lambda x: 0 < x <= max_mpa)
    n = _number(p, line, "n", cell["n"], "a whole number >= 1",
                lambda x: x >= 1 and x.is_integer())
    mean = _number(p, line, "mean_speed_m_s", cell["mean_speed_m_s"], "a number in m/s",
                   lambda x: True)
    std_text = cell["std_speed_m_s"]
    std = math.nan if (n == 1 and std_text in ("", "nan", "NaN")) else _number(
        p, line, "std_speed_m_s", std_text, "a number >= 0 m/s (empty if n = 1)",
        lambda x: x >= 0)
    duration_text = cell.get(DURATION_COLUMN, "")
    duration = DEFAULT_DURATION_S if not duration_text else _number(
        p, line, DURATION_COLUMN, duration_text,
        f"a number > 0 s, a multiple of {SAMPLE_DT:g} s",
        lambda x: x > 0 and abs(round(x / SAMPLE_DT) * SAMPLE_DT - x) < 1e-9)
    return Condition(direction, pressure, int(n), mean, std, duration)


def sigmas(conditions: Sequence[Condition]) -> tuple[np.ndarray, bool]:
    """Each condition's std; n = 1 or std = 0 get the median of the others. (sigma, weighted)."""
    known = np.array([c.std_speed_m_s for c in conditions
                      if c.n > 1 and math.isfinite(c.std_speed_m_s) and c.std_speed_m_s > 0])
    if known.size == 0:
        return np.ones(len(conditions)), False
    fill = float(np.median(known))
    return np.array([c.std_speed_m_s if c.n > 1 and math.isfinite(c.std_speed_m_s)
                     and c.std_speed_m_s > 0 else fill for c in conditions]), True
