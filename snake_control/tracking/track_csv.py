"""track.csv: one row per frame, empty cells where a marker was not seen (nothing invented)."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

from snake_control.tracking.track import FrameTrack

COLUMNS = ("t_s", "head_x_m", "head_y_m", "tail_x_m", "tail_y_m", "heading_rad", "com_x_m",
           "com_y_m")


def _cells(values: tuple[float, ...] | None, n: int) -> list[str]:
    return [f"{v:.6f}" for v in values] if values is not None else [""] * n


def write_track_csv(tracks: Sequence[FrameTrack], path: Path) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for r in tracks:
            heading = (r.heading,) if r.heading is not None else None
            w.writerow([f"{r.t:.6f}", *_cells(r.head, 2), *_cells(r.tail, 2),
                        *_cells(heading, 1), *_cells(r.com, 2)])


def read_track_csv(path: Path) -> list[FrameTrack]:
    """The rows back as FrameTracks (heading and centre follow from head and tail)."""
    def pair(row: dict[str, str], a: str, b: str) -> tuple[float, float] | None:
        if not row[a] or not row[b]:
            return None
        return float(row[a]), float(row[b])

    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    out = []
    for row in rows:
        head, tail = pair(row, "head_x_m", "head_y_m"), pair(row, "tail_x_m", "tail_y_m")
        out.append(FrameTrack(float(row["t_s"]), head, tail))
    return out
