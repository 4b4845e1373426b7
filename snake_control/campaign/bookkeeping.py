"""The campaign's bookkeeping: the output directory, the rows so far (trials.csv after every
trial), the progress line and, at the end, summary.csv and campaign.png.

`--resume` goes on with the campaign in `--out` only if it ran the same protocol (everything
but `real_time_factor`, which says how fast, not what); it then skips the complete trials.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from pathlib import Path

import yaml

from snake_control.campaign.config import CampaignConfig
from snake_control.campaign.results import (
    ResultsError,
    TrialKey,
    TrialRow,
    model_speeds,
    protocol,
    read_trials,
    summarize,
    write_summary,
    write_trials,
)
from snake_control.cli_util import say


def prepare_out(config: CampaignConfig, out: Path, resume: bool) -> list[TrialRow] | str:
    """The rows already in `out` (resume), or why `out` is refused."""
    trials, saved = out / "trials.csv", out / "campaign.yaml"
    if trials.exists() and not resume:
        return (f"--out {out} already holds a campaign (trials.csv); pass --resume to go on "
                "with it, or give another --out")
    rows: list[TrialRow] = []
    if resume and saved.exists():
        try:
            before = yaml.safe_load(saved.read_text(encoding="utf-8"))
        except (OSError, yaml.YAMLError) as exc:
            return f"--resume: cannot read {saved} ({exc})"
        now = config.as_dict()
        for key in now:
            if key == "real_time_factor":  # how fast, not what: results do not depend on it
                continue
            if not isinstance(before, dict) or before.get(key) != now[key]:
                was = before.get(key) if isinstance(before, dict) else before
                return (f"--resume: {key} = {now[key]!r} in the config, but the campaign in "
                        f"{out} ran {key} = {was!r}; allowed is the same protocol")
    if resume and trials.exists():
        try:
            rows = read_trials(trials)
        except (OSError, ResultsError) as exc:
            return f"--resume: {exc}"
    out.mkdir(parents=True, exist_ok=True)
    saved.write_text(yaml.safe_dump(config.as_dict(), sort_keys=False), encoding="utf-8")
    return rows


def clock_text(seconds: float) -> str:
    """m:ss."""
    s = max(0, round(seconds))
    return f"{s // 60}:{s % 60:02d}"


class Campaign:
    """The trials of one output directory: the rows so far, written after each trial."""

    def __init__(self, config: CampaignConfig, out: Path, rows: Sequence[TrialRow]) -> None:
        self.config = config
        self.out = out
        self.keys = protocol(config)
        self.index = {k: i + 1 for i, k in enumerate(self.keys)}
        self.rows = {r.key: r for r in rows if r.key in self.index}
        self.lock = threading.Lock()
        self.started = time.monotonic()
        self.walls: list[float] = []

    def todo(self) -> list[TrialKey]:
        return [k for k in self.keys if k not in self.rows or not self.rows[k].complete]

    def record(self, row: TrialRow, wall_s: float, stacks: int) -> None:
        with self.lock:
            self.rows[row.key] = row
            write_trials(self.out / "trials.csv", self.rows.values())
            if not row.complete:
                say(f"trial {self.index[row.key]}/{len(self.keys)} ({row.key.describe()}) "
                    f"stopped after {row.duration_s:g} s: marked incomplete")
                return
            self.walls.append(wall_s)
            left = len(self.todo())
            elapsed = time.monotonic() - self.started
            remaining = sum(self.walls) / len(self.walls) * left / stacks
            speed = (f"{row.speed_m_s * 100:.3f} cm/s from {row.source}"
                     if row.speed_m_s is not None else "no speed")
            say(f"trial {self.index[row.key]}/{len(self.keys)} ({row.key.describe()}): "
                f"{speed}; elapsed {clock_text(elapsed)}, remaining ~{clock_text(remaining)} "
                f"({left} trial{'s' if left != 1 else ''} left)")

    def finish(self) -> None:
        """summary.csv (with the offline model's speeds) and campaign.png from the rows."""
        from snake_control.campaign.plot import write_plot

        say("offline model (run_valves) for each condition ...")
        summary = summarize(self.config, self.rows.values(), model_speeds(self.config))
        write_summary(self.out / "summary.csv", summary)
        done = sum(1 for r in self.rows.values() if r.complete)
        write_plot(self.out / "campaign.png", summary,
                   f"{done} of {len(self.keys)} trials, {self.config.duration_s:g} s each")
        say(f"wrote {self.out / 'trials.csv'}, {self.out / 'summary.csv'}, "
            f"{self.out / 'campaign.png'}")
