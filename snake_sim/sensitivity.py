"""Global sensitivity of the speed: which parameters, over their physical ranges, move it.

SALib samples the named variables over their ranges (log10 for a log range): Morris screening
(elementary effects: mu* their mean size, sigma their spread, both in the output's units per
the whole range) or Sobol indices (S1 first order, ST total, shares of the output's variance).
Each sample is run at every condition (a drive level and a direction), all runs in one batch on
the executor. Besides each condition's speed, derived outputs say what the paper's claims need:
`rise D a-b` (speed at level b minus at level a, per direction D: each step up and, with three
or more levels, lowest to highest) and `gap forward-D` (forward minus D at one level). For each
output the result counts the samples in which it is positive.

The paper's trend (forward faster than reverse, both speeds rising with the drive) is counted
per reverse direction in two readings, since speeds here are signed (positive head first):
`tail-first` (the reverse travels tail first: speed < 0, |speed| rising, forward ahead of
|speed|) and `head-first` (speed > 0 and rising, forward ahead of it); forward > 0 and rising
in both. The reading in which a reverse direction travels the way its wave pushes it, against
its scales, is the paper's: tail first for the robot's swapped signals (Fig. 12, as it ran),
head first for the simulation's swapped friction (Fig. 4).
"""

from __future__ import annotations

import csv
import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from snake_sim.executor import Executor, Progress
from snake_sim.params import (
    ParameterError,
    Range,
    RobotParams,
    check_study_ranges,
    with_study_values,
)
from snake_sim.runs import LEVEL_UNITS, UNDULATION, RunSpec, run_speed

METHODS = ("morris", "sobol")
DEFAULT_VARY = {
    "valves": ("k_A", "mu_tf", "mu_tb", "mu_n", "v_s", "k_w_scale", "chamber_lag",
               "regulator_lag"),
    "tanh": ("mu_tf", "mu_tb", "mu_n", "v_s", "k_w_scale", "eta_t", "eta_n", "c_k_scale"),
}


#: A reverse direction's two readings, and the sign of its speed in each.
READINGS: dict[str, int] = {"tail-first": -1, "head-first": 1}
#: The reading in which each reverse direction travels with its wave, against its scales.
WITH_THE_WAVE: dict[str, str] = {"reverse-signals": "tail-first", "reverse-friction": "head-first"}


class SensitivityError(ValueError):
    """A study that cannot be run as asked: one line says why."""


@dataclass
class SensitivityResult:
    method: str
    drive: str
    names: list[str]
    ranges: dict[str, Range]
    conditions: list[tuple[str, float]]
    outputs: list[str]
    samples: np.ndarray        # (n, k): the variables' values, in their units
    values: np.ndarray         # (n, len(outputs)): m/s
    indices: dict[str, dict[str, dict[str, float]]]   # output -> variable -> statistic
    runs: int
    wall_s: float
    mode: str = UNDULATION

    def positive(self, output: str) -> int:
        return int(np.sum(self.values[:, self.outputs.index(output)] > 0))

    @property
    def reverse_directions(self) -> list[str]:
        """The conditions' directions other than forward, in their order."""
        return [d for d in dict.fromkeys(d for d, _ in self.conditions) if d != "forward"]

    def trend(self, reverse: str, reading: str, lead_at_most: float = math.inf) -> int:
        """How many samples have the paper's trend, `reverse` read as `reading`."""
        return int(np.sum(self.trend_mask(reverse, reading, lead_at_most)))

    def trend_mask(self, reverse: str, reading: str,
                   lead_at_most: float = math.inf) -> np.ndarray:
        """Which samples have the paper's trend, `reverse` read as `reading` (READINGS).

        Forward > 0 at every level and rising at each step up; s * reverse > 0 (s the reading's
        sign) and rising at each step; forward - s * reverse > 0 at every level both have, and
        at most `lead_at_most` times s * reverse. 0 without forward or `reverse` conditions.
        """
        sign = READINGS[reading]
        speeds = self.values[:, :len(self.conditions)]  # the outputs begin with the speeds

        def along(direction: str, s: int) -> tuple[list[float], np.ndarray]:
            levels = sorted(lv for d, lv in self.conditions if d == direction)
            cols = [self.conditions.index((direction, lv)) for lv in levels]
            return levels, s * speeds[:, cols]

        f_levels, forward = along("forward", 1)
        r_levels, back = along(reverse, sign)
        if not f_levels or not r_levels:
            return np.zeros(len(self.samples), dtype=bool)
        ok = np.all(forward > 0, axis=1) & np.all(back > 0, axis=1)
        ok &= np.all(np.diff(forward, axis=1) > 0, axis=1) & np.all(np.diff(back, axis=1) > 0,
                                                                    axis=1)
        for k, lv in enumerate(r_levels):
            if lv in f_levels:
                gap = forward[:, f_levels.index(lv)] - back[:, k]
                ok &= (gap > 0) & (gap <= lead_at_most * back[:, k])
        return np.asarray(ok)

    def both_with_the_wave(self) -> np.ndarray:
        """Samples with the trend of every reverse direction read with its wave (WITH_THE_WAVE):
        with both reverse-friction and reverse-signals run, the paper's Fig. 4 and Fig. 12 at
        once. All False with fewer than two such directions."""
        known = [d for d in self.reverse_directions if d in WITH_THE_WAVE]
        if len(known) < 2:
            return np.zeros(len(self.samples), dtype=bool)
        return np.asarray(np.logical_and.reduce([self.trend_mask(d, WITH_THE_WAVE[d])
                                                for d in known]))

    def region(self, mask: np.ndarray) -> dict[str, tuple[float, float]]:
        """Each variable's lowest and highest value among the samples in `mask`."""
        if not mask.any():
            return {}
        chosen = self.samples[mask]
        return {n: (float(chosen[:, j].min()), float(chosen[:, j].max()))
                for j, n in enumerate(self.names)}

    def trends(self, lead_at_most: float = math.inf) -> dict[str, dict[str, int]]:
        """trend() for every reverse direction and both readings."""
        return {d: {r: self.trend(d, r, lead_at_most) for r in READINGS}
                for d in self.reverse_directions}

    def to_json(self) -> dict[str, Any]:
        return {
            "method": self.method, "drive": self.drive, "mode": self.mode, "names": self.names,
            "ranges": {k: [r.low, r.high, "log" if r.log else "linear"]
                       for k, r in self.ranges.items()},
            "conditions": [{"direction": d, "level": lv, "unit": LEVEL_UNITS[self.drive]}
                           for d, lv in self.conditions],
            "samples": len(self.samples), "runs": self.runs, "wall_s": self.wall_s,
            "indices": self.indices,
            "positive": {o: self.positive(o) for o in self.outputs},
            "trend": self.trends(),
            "trend_lead_at_most_half": self.trends(0.5),
            "with_the_wave": {d: WITH_THE_WAVE[d] for d in self.reverse_directions
                              if d in WITH_THE_WAVE},
            "trend_both_with_the_wave": int(np.sum(self.both_with_the_wave())),
        }


def build_problem(names: Sequence[str], ranges: dict[str, Range]) -> dict[str, Any]:
    try:
        check_study_ranges(names, ranges,
                           "with --range {name}=LOW:HIGH or under ranges: in the file")
    except ParameterError as err:
        raise SensitivityError(f"--vary: {err}") from None
    if len(set(names)) != len(names) or len(names) < 2:
        raise SensitivityError("--vary: name at least two different parameters")
    bounds = [[math.log10(ranges[n].low), math.log10(ranges[n].high)] if ranges[n].log
              else [ranges[n].low, ranges[n].high] for n in names]
    return {"num_vars": len(names), "names": list(names), "bounds": bounds}


def to_physical(X: np.ndarray, names: Sequence[str], ranges: dict[str, Range]) -> np.ndarray:
    out = np.array(X, dtype=float)
    for j, n in enumerate(names):
        if ranges[n].log:
            out[:, j] = 10.0 ** out[:, j]
    return out


def output_names(conditions: Sequence[tuple[str, float]], unit: str) -> list[tuple[str, Any]]:
    """(name, how) for each output: a condition's speed, a direction's rise, a gap to forward."""
    outs: list[tuple[str, Any]] = [(f"{d} {lv:g} {unit}", ("speed", i))
                                   for i, (d, lv) in enumerate(conditions)]
    directions = list(dict.fromkeys(d for d, _ in conditions))
    for d in directions:
        levels = sorted({lv for dd, lv in conditions if dd == d})
        pairs = list(itertools.pairwise(levels))
        if len(levels) > 2:
            pairs.append((levels[0], levels[-1]))
        for lo, hi in pairs:
            outs.append((f"rise {d} {lo:g}-{hi:g} {unit}",
                         ("diff", conditions.index((d, hi)), conditions.index((d, lo)))))
    if "forward" in directions:
        for d in directions:
            if d == "forward":
                continue
            for lv in sorted({lv for dd, lv in conditions if dd == d}):
                if ("forward", lv) in conditions:
                    outs.append((f"gap forward-{d} {lv:g} {unit}",
                                 ("diff", conditions.index(("forward", lv)),
                                  conditions.index((d, lv)))))
    return outs


def run_study(drive: str, levels: Sequence[float], directions: Sequence[str],
              names: Sequence[str], ranges: dict[str, Range], params: RobotParams,
              executor: Executor, method: str = "morris", trajectories: int = 8,
              num_levels: int = 4, samples: int = 64, duration: float = 30.0,
              seed: int = 1, dt: float | None = None, progress: bool = True,
              mode: str = UNDULATION) -> SensitivityResult:
    """Sample, run every sample at every condition (in the gait's `mode`: the valve drive
    also runs peristalsis), and analyse each output."""
    try:
        from SALib.analyze import morris as morris_analyze
        from SALib.analyze import sobol as sobol_analyze
        from SALib.sample import morris as morris_sample
        from SALib.sample import sobol as sobol_sample
    except ImportError:  # e.g. a colcon workspace whose rosdep brought the nodes' needs only
        raise SensitivityError("snake-sim sensitivity needs SALib: pip install SALib") from None

    started = time.perf_counter()
    if method not in METHODS:
        raise SensitivityError(f"--method = {method!r}; allowed: {', '.join(METHODS)}")
    try:
        RunSpec(drive, 1.0, "forward", duration, params, dt, mode)
    except ValueError as err:
        raise SensitivityError(f"--mode: {err}") from None
    problem = build_problem(list(names), ranges)
    conditions = [(d, float(lv)) for d in directions for lv in levels]
    if method == "morris":
        X = morris_sample.sample(problem, trajectories, num_levels=num_levels, seed=seed)
    else:
        X = sobol_sample.sample(problem, samples, calc_second_order=False, seed=seed)
    physical = to_physical(X, names, ranges)
    specs = []
    for row in physical:
        p = with_study_values(params, dict(zip(names, (float(x) for x in row), strict=True)))
        specs += [RunSpec(drive, lv, d, duration, p, dt, mode) for d, lv in conditions]
    reporter = Progress(f"{method} {drive}") if progress else None
    speeds = np.array(executor.map(run_speed, specs, reporter)).reshape(len(X), len(conditions))
    outs = output_names(conditions, LEVEL_UNITS[drive])
    Y = np.column_stack([speeds[:, how[1]] if how[0] == "speed"
                         else speeds[:, how[1]] - speeds[:, how[2]] for _, how in outs])
    indices: dict[str, dict[str, dict[str, float]]] = {}
    for k, (name, _) in enumerate(outs):
        y = np.ascontiguousarray(Y[:, k])
        if method == "morris":
            res = morris_analyze.analyze(problem, X, y, num_levels=num_levels, seed=seed)
            keys = ("mu_star", "mu", "sigma", "mu_star_conf")
        else:
            res = sobol_analyze.analyze(problem, y, calc_second_order=False, seed=seed)
            keys = ("S1", "S1_conf", "ST", "ST_conf")
        indices[name] = {v: {key: float(res[key][j]) for key in keys}
                         for j, v in enumerate(names)}
    return SensitivityResult(method, drive, list(names), {n: ranges[n] for n in names},
                             conditions, [n for n, _ in outs], physical, Y, indices,
                             len(specs), time.perf_counter() - started, mode)


def format_table(result: SensitivityResult) -> str:
    """One block per output: each variable's indices, largest first."""
    mode = "" if result.mode == UNDULATION else f" ({result.mode})"
    lines = [f"{result.method}{mode} over {', '.join(result.names)}: {len(result.samples)} samples "
             f"x {len(result.conditions)} conditions = {result.runs} runs "
             f"({result.wall_s:.0f} s)"]
    main = "mu_star" if result.method == "morris" else "ST"
    for out in result.outputs:
        k = result.outputs.index(out)
        y = result.values[:, k]
        lines.append(f"{out}: mean {np.mean(y) * 1e3:+.3f} mm/s, range "
                     f"{np.min(y) * 1e3:+.3f} to {np.max(y) * 1e3:+.3f} mm/s, positive in "
                     f"{result.positive(out)} of {len(y)} samples")
        table = result.indices[out]
        if result.method == "morris":
            lines.append(f"  {'parameter':<14} {'mu*':>9} {'mu':>9} {'sigma':>9} {'mu*conf':>9}"
                         "  (mm/s over the range)")
        else:
            lines.append(f"  {'parameter':<14} {'S1':>9} {'±':>7} {'ST':>9} {'±':>7}")
        for name in sorted(table, key=lambda n: -abs(table[n][main])):
            s = table[name]
            if result.method == "morris":
                lines.append(f"  {name:<14} {s['mu_star'] * 1e3:9.3f} {s['mu'] * 1e3:+9.3f} "
                             f"{s['sigma'] * 1e3:9.3f} {s['mu_star_conf'] * 1e3:9.3f}")
            else:
                lines.append(f"  {name:<14} {s['S1']:9.3f} {s['S1_conf']:7.3f} {s['ST']:9.3f} "
                             f"{s['ST_conf']:7.3f}")
    lines += trend_lines(result)
    return "\n".join(lines)


def trend_lines(result: SensitivityResult) -> list[str]:
    """The trend counts, one line per reverse direction and reading, and where the samples are."""
    n = len(result.samples)
    lines = []
    for d in result.reverse_directions:
        for reading, sign in READINGS.items():
            shown = f"|{d}|" if sign < 0 else d
            paper = "  <- with its wave, as the paper's" if WITH_THE_WAVE.get(d) == reading \
                else ""
            lines.append(f"trend with {d} read {reading} (forward > 0 and rising; {d} "
                         f"{'< 0' if sign < 0 else '> 0'}, {shown} rising; forward ahead of "
                         f"{shown}): {result.trend(d, reading)} of {n} samples; forward ahead "
                         f"by at most half of {shown}: {result.trend(d, reading, 0.5)}{paper}")
            lines += _region_line(result, result.trend_mask(d, reading))
    both = result.both_with_the_wave()
    if len([d for d in result.reverse_directions if d in WITH_THE_WAVE]) > 1:
        lines.append(f"trend of every reverse direction read with its wave at once: "
                     f"{int(np.sum(both))} of {n} samples")
        lines += _region_line(result, both)
    return lines


def _region_line(result: SensitivityResult, mask: np.ndarray) -> list[str]:
    region = result.region(mask)
    if not region:
        return []
    return ["  those samples span: " + ", ".join(f"{name} {lo:.3g}-{hi:.3g}"
                                                  for name, (lo, hi) in region.items())]


def write_samples_csv(result: SensitivityResult, path: str | Path) -> None:
    """Every sample: the variables' values and each output (m/s)."""
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow([*result.names, *result.outputs])
        for x, y in zip(result.samples, result.values, strict=True):
            w.writerow([*(f"{v:.9g}" for v in x), *(f"{v:.9g}" for v in y)])
