"""Is the optimum unique? Further local fits from a Sobol design over the physical ranges.

`--starts N` draws N points of a scrambled Sobol sequence over the fitted variables' ranges (in
the scaled variables, so log10 for a log range) and runs a whole local fit from each. The N fits
are one batch on the executor: each is one task, whose runs go one after another in its worker,
so N fits on W workers take about N / W fits' time. The ends are then grouped into distinct
optima: two ends are the same optimum when every variable agrees within `SAME_OPTIMUM` of its
range.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

from scipy.stats import qmc

from snake_sim.executor import Executor, LocalExecutor, Progress
from snake_sim.fit_data import Condition, FitError
from snake_sim.fit_solver import FitResult, Scaled, fit
from snake_sim.params import Range, RobotParams

#: Ends closer than this, in every variable, as a fraction of its range, are one optimum.
SAME_OPTIMUM = 0.02


def check_starts(starts: int) -> None:
    if starts < 1:
        raise FitError(f"--starts = {starts}: allowed is a whole number >= 1 (further local "
                       "fits from a Sobol design over the ranges)")


def sobol_starts(names: Sequence[str], ranges: dict[str, Range], n: int,
                 seed: int = 1) -> list[dict[str, float]]:
    """n starting points spread over the ranges (scrambled Sobol, in the scaled variables)."""
    check_starts(n)
    scaled = [Scaled(name, ranges[name]) for name in names]
    points = qmc.Sobol(d=len(names), scramble=True, seed=seed).random(n)
    return [{s.name: s.to_x(float(z)) for s, z in zip(scaled, row, strict=True)}
            for row in points]


@dataclass(frozen=True)
class StartTask:
    """A whole local fit from one start, as data: what a worker runs."""

    conditions: tuple[Condition, ...]
    names: tuple[str, ...]
    params: RobotParams
    ranges: dict[str, Range]
    start: dict[str, float]
    dt: float | None
    max_evaluations: int


def fit_from(task: StartTask) -> FitResult:
    """One local fit, its runs in this process (the executor's worker)."""
    with LocalExecutor(1, prepare=None) as inline:
        return fit(task.conditions, task.names, task.params, task.ranges, inline, task.dt,
                   progress=False, max_evaluations=task.max_evaluations, start=task.start)


def fit_starts(conditions: Sequence[Condition], names: Sequence[str], params: RobotParams,
               ranges: dict[str, Range], executor: Executor, starts: Sequence[dict[str, float]],
               dt: float | None = None, max_evaluations: int = 30,
               progress: bool = True) -> list[FitResult]:
    """A local fit from each start, all in one batch on the executor."""
    tasks = [StartTask(tuple(conditions), tuple(names), params, dict(ranges), dict(s), dt,
                       max_evaluations) for s in starts]
    reporter = Progress("fits from the Sobol starts") if progress else None
    return executor.map(fit_from, tasks, reporter)


@dataclass(frozen=True)
class Optimum:
    """A distinct end of the local fits: the best fit that ended there, and how many did."""

    best: FitResult
    found_by: int
    from_file: bool   # the fit from the parameter file's values ended here


def distinct_optima(main: FitResult, others: Sequence[FitResult],
                    tolerance: float = SAME_OPTIMUM) -> list[Optimum]:
    """The fits' ends grouped into optima, lowest chi^2 first (main: the fit from the file)."""
    groups: list[list[tuple[FitResult, bool]]] = []
    for result, is_main in [(main, True), *((r, False) for r in others)]:
        for group in groups:
            if _same(group[0][0], result, tolerance):
                group.append((result, is_main))
                break
        else:
            groups.append([(result, is_main)])
    optima = [Optimum(min((r for r, _ in g), key=lambda r: r.chi2), len(g), any(m for _, m in g))
              for g in groups]
    return sorted(optima, key=lambda o: o.best.chi2)


def _same(a: FitResult, b: FitResult, tolerance: float) -> bool:
    return all(abs(Scaled(n, a.ranges[n]).to_z(a.values[n])
                   - Scaled(n, b.ranges[n]).to_z(b.values[n])) <= tolerance for n in a.names)


def best_of(main: FitResult, others: Sequence[FitResult], wall_s: float) -> FitResult:
    """The lowest end of all the fits (the file's on a tie), as the whole search's result: its
    `before` is still the model at the file's values; runs and wall time are every fit's."""
    best = min([main, *others], key=lambda r: r.chi2)
    return replace(best, start=main.start, model_before=main.model_before,
                   runs=main.runs + sum(r.runs for r in others),
                   batches=main.batches + sum(r.batches for r in others), wall_s=wall_s)
