"""Hand-made summary.csv files for the fit's tests, in snake_msgs_py.summary's columns."""

import csv
from collections.abc import Sequence
from pathlib import Path

from snake_msgs_py.summary import REQUIRED_COLUMNS


def write_summary(path: Path, rows: Sequence[Sequence[object]],
                  columns: Sequence[str] = REQUIRED_COLUMNS) -> Path:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(columns)
        w.writerows(rows)
    return path
