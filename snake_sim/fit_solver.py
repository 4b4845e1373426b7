"""One local fit: the model parameters that best explain measured speeds, and what the data fix.

Each condition is simulated with the valve drive for its duration. The fit is weighted least
squares: residual (model - mean) / std, with fit_data.sigmas' weights. The search for the
optimum runs each condition for only SEARCH_PERIODS periods (the gait's motion repeats from
the end of the warm-up, so a longer run gives the same speed), then the conditions' own
durations are run at the optimum and its Jacobian's points to confirm it (or, if they differ,
the fit goes on with them): the answer is always the own durations'. The fitted variables stay
inside the parameter file's physical ranges (`ranges:`); they are scaled to [0, 1] over those
ranges (in log10 for a log range), and the Jacobian comes from forward differences, all of its
runs in one batch on the executor. From that Jacobian J at the optimum: the covariance
s^2 (J^T J)^-1 with s^2 the weighted residual variance (chi^2 / (m - p); with m = p, s^2 = 1),
the 95 % confidence intervals (times Student's t), and the correlation matrix, which says which
parameters the data cannot tell apart (a pair near +-1 moves together along a valley of equal
residual: the data fix one combination of the two, not each).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy import optimize, stats

from snake_sim.executor import Executor, Progress
from snake_sim.fit_data import Condition, FitError, sigmas
from snake_sim.metrics import WARMUP_PERIODS
from snake_sim.params import (
    ParameterError,
    Range,
    RobotParams,
    check_study_ranges,
    study_value,
    with_study_values,
)
from snake_sim.runs import RunSpec, run_speed
from snake_sim.simulate import SAMPLE_DT

#: Forward-difference step of the Jacobian, as a fraction of each variable's range.
JACOBIAN_STEP = 1e-3
#: A pair whose correlation is above this in size is named as one the data cannot separate.
STRONG_CORRELATION = 0.9
#: The search's runs: the warm-up and two measured periods. From its third period the gait's
#: motion repeats, so a longer run gives the same speed (measured at the benchmark's 12
#: conditions: within 2e-9 m/s of 60 s runs, against 3e-4 m/s of trial noise).
SEARCH_PERIODS = WARMUP_PERIODS + 2
#: The search's optimum is the fit's when, there and at its Jacobian's points, the conditions'
#: own durations give the search's speeds within this fraction of each condition's std.
SAME_SPEEDS = 1e-3


@dataclass
class Scaled:
    """A fitted variable mapped to z in [0, 1] over its physical range (log10 if the range is)."""

    name: str
    rng: Range

    def to_x(self, z: float) -> float:
        lo, hi = self.rng.low, self.rng.high
        if self.rng.log:
            return float(10 ** (math.log10(lo) + z * (math.log10(hi) - math.log10(lo))))
        return lo + z * (hi - lo)

    def to_z(self, x: float) -> float:
        lo, hi = self.rng.low, self.rng.high
        if self.rng.log:
            z = (math.log10(max(x, lo)) - math.log10(lo)) / (math.log10(hi) - math.log10(lo))
        else:
            z = (x - lo) / (hi - lo)
        return min(max(z, 0.0), 1.0)

    def dx_dz(self, z: float) -> float:
        lo, hi = self.rng.low, self.rng.high
        if self.rng.log:
            return self.to_x(z) * math.log(10) * (math.log10(hi) - math.log10(lo))
        return hi - lo


@dataclass
class FitResult:
    """The fitted variables, their 95 % intervals and correlations, the model before and after."""

    names: list[str]
    values: dict[str, float]
    ci95: dict[str, float]
    correlation: np.ndarray   # (p, p); NaN where a variable has no finite variance
    start: dict[str, float]
    ranges: dict[str, Range]
    conditions: list[Condition]
    sigma: list[float]
    weighted: bool
    model_before: list[float]
    model_after: list[float]
    params: RobotParams
    runs: int
    wall_s: float
    message: str
    at_bound: list[str] = field(default_factory=list)
    batches: int = 0
    search_s: float | None = None   # the search's runs' duration; None: no search

    @property
    def residuals(self) -> list[float]:
        return [m - c.mean_speed_m_s for m, c in zip(self.model_after, self.conditions,
                                                     strict=True)]

    @property
    def chi2(self) -> float:
        """Sum of the squared weighted residuals: what the fit minimises."""
        return float(np.sum(np.square(np.array(self.residuals) / np.array(self.sigma))))

    @property
    def rms_residual_m_s(self) -> float:
        return float(np.sqrt(np.mean(np.square(self.residuals))))

    @property
    def rms_before_m_s(self) -> float:
        return float(np.sqrt(np.mean(np.square(
            [m - c.mean_speed_m_s for m, c in zip(self.model_before, self.conditions,
                                                  strict=True)]))))

    def correlated_pairs(self, above: float = STRONG_CORRELATION) -> list[tuple[str, str, float]]:
        """(a, b, r) for every pair with |r| > `above`, strongest first."""
        pairs = [(self.names[i], self.names[j], float(self.correlation[i, j]))
                 for i in range(len(self.names)) for j in range(i + 1, len(self.names))
                 if abs(self.correlation[i, j]) > above]
        return sorted(pairs, key=lambda pair: -abs(pair[2]))

    def to_json(self) -> dict[str, Any]:
        def finite(x: float) -> float | None:
            return x if math.isfinite(x) else None
        return {
            "params": dict(self.values),
            "ci95": {k: finite(v) for k, v in self.ci95.items()},
            "correlation": {"names": list(self.names),
                            "matrix": [[finite(float(x)) for x in row]
                                       for row in self.correlation]},
            "correlated_pairs": [{"a": a, "b": b, "r": r} for a, b, r in self.correlated_pairs()],
            "rms_residual_m_s": self.rms_residual_m_s,
            "rms_residual_before_m_s": self.rms_before_m_s,
            "chi2": self.chi2,
            "start": dict(self.start),
            "bounds": {k: [r.low, r.high] for k, r in self.ranges.items()},
            "at_bound": list(self.at_bound),
            "weighted": self.weighted,
            "conditions": [
                {"direction": c.direction, "pressure_MPa": c.pressure_MPa,
                 "duration_s": c.duration_s, "mode": c.mode, "measured_m_s": c.mean_speed_m_s,
                 "sigma_m_s": s, "model_before_m_s": b, "model_m_s": a,
                 "residual_m_s": a - c.mean_speed_m_s}
                for c, s, b, a in zip(self.conditions, self.sigma, self.model_before,
                                      self.model_after, strict=True)],
            "runs": self.runs,
            "batches": self.batches,
            "search_duration_s": self.search_s,
            "wall_s": self.wall_s,
            "message": self.message,
        }


def check_request(conditions: Sequence[Condition], names: Sequence[str],
                  ranges: dict[str, Range], params: RobotParams) -> None:
    """Refuse, before any run, what cannot be fitted (one line each)."""
    if not names:
        raise FitError("--fit: name at least one parameter, e.g. --fit k_A,mu_tb")
    try:
        check_study_ranges(names, ranges, "under ranges: in the parameter file")
    except ParameterError as err:
        raise FitError(f"--fit: {err}") from None
    duplicates = sorted({n for n in names if list(names).count(n) > 1})
    if duplicates:
        raise FitError(f"--fit: {', '.join(duplicates)} named more than once")
    if len(conditions) < len(names):
        raise FitError(f"{len(conditions)} condition(s) for {len(names)} fitted parameter(s): "
                       "need at least as many conditions as parameters")
    shortest = (WARMUP_PERIODS + 1) * params.period
    for c in conditions:
        if c.duration_s < shortest - 1e-9:
            raise FitError(f"{c.label()}: duration_s = {c.duration_s:g} s: allowed is at least "
                           f"{shortest:g} s ({WARMUP_PERIODS} periods of warm-up and one more)")


def condition_specs(conditions: Sequence[Condition], params: RobotParams,
                    dt: float | None = None) -> list[RunSpec]:
    """One valve-drive run per condition: its pressure, simulator direction, duration and
    gait mode."""
    return [RunSpec("valves", c.pressure_MPa, c.sim_direction, c.duration_s, params, dt, c.mode)
            for c in conditions]


def search_conditions(conditions: Sequence[Condition], period: float) -> list[Condition] | None:
    """The conditions cut to SEARCH_PERIODS periods for the search, or None if none is longer."""
    search_s = round(math.ceil(SEARCH_PERIODS * period / SAMPLE_DT - 1e-9) * SAMPLE_DT, 9)
    short = [replace(c, duration_s=min(c.duration_s, search_s)) for c in conditions]
    if all(s.duration_s == c.duration_s for s, c in zip(short, conditions, strict=True)):
        return None
    return short


def fit(conditions: Sequence[Condition], names: Sequence[str], params: RobotParams,
        ranges: dict[str, Range], executor: Executor, dt: float | None = None,
        progress: bool = True, max_evaluations: int = 30,
        start: dict[str, float] | None = None, search: bool = True) -> FitResult:
    """Weighted least squares of the speeds over `names`, within `ranges`, from `params`.

    `start` replaces some fitted variables' starting values (default: `params`' own).
    With `search` (and a condition longer than SEARCH_PERIODS periods), the optimum is first
    sought with runs of SEARCH_PERIODS periods. At its end the conditions' own durations are
    run there and at the Jacobian's points: if they give the same speeds (SAME_SPEEDS), that
    is the optimum; if not, the fit goes on from there with the own durations (at most
    `max_evaluations` evaluations more). The answer, residuals and intervals are always those
    of the own durations.
    """
    started = time.perf_counter()
    conditions = list(conditions)
    names = list(names)
    check_request(conditions, names, ranges, params)
    scaled = [Scaled(n, ranges[n]) for n in names]
    measured = np.array([c.mean_speed_m_s for c in conditions])
    sigma, weighted = sigmas(conditions)
    caches: dict[tuple[float, ...], dict[tuple[float, ...], np.ndarray]] = {}
    runs = 0
    batches = 0
    reporter = Progress("fit", final=False) if progress else None

    def params_at(z: np.ndarray) -> RobotParams:
        return with_study_values(params, {s.name: s.to_x(float(zi))
                                          for s, zi in zip(scaled, z, strict=True)})

    def cache_of(phase: list[Condition]) -> dict[tuple[float, ...], np.ndarray]:
        return caches.setdefault(tuple(c.duration_s for c in phase), {})

    def speeds(phase: list[Condition], points: list[np.ndarray], what: str) -> None:
        nonlocal runs, batches
        cache = cache_of(phase)
        todo = list(dict.fromkeys(tuple(z) for z in points if tuple(z) not in cache))
        if not todo:
            return
        specs = [spec for z in todo for spec in condition_specs(phase, params_at(np.array(z)),
                                                                 dt)]
        batches += 1
        if reporter:
            reporter.restart(f"fit batch {batches} ({what})")
        out = executor.map(run_speed, specs, reporter)
        runs += len(specs)
        m = len(phase)
        for k, z in enumerate(todo):
            cache[z] = np.array(out[k * m:(k + 1) * m])

    def steps(z: np.ndarray) -> list[np.ndarray]:
        return [z + _step(zj) * np.eye(len(z))[j] for j, zj in enumerate(z)]

    def solve(phase: list[Condition], z_start: np.ndarray,
              label: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
        cache = cache_of(phase)

        def residual(z: np.ndarray) -> np.ndarray:
            speeds(phase, [z], f"{label}speeds")
            if reporter:
                at = ", ".join(f"{s.name} = {s.to_x(float(zi)):.5g}"
                               for s, zi in zip(scaled, z, strict=True))
                rms = float(np.sqrt(np.mean(np.square(cache[tuple(z)] - measured))))
                print(f"fit: {label}RMS {rms * 1e3:.3f} mm/s at {at}", file=sys.stderr,
                      flush=True)
            return np.asarray((cache[tuple(z)] - measured) / sigma)

        def jacobian(z: np.ndarray) -> np.ndarray:
            speeds(phase, [z, *steps(z)], f"{label}Jacobian")
            return jacobian_at(phase, z)

        solution = optimize.least_squares(residual, z_start, jac=jacobian, bounds=(0.0, 1.0),
                                          x_scale=1.0, xtol=1e-4, ftol=1e-6, gtol=1e-8,
                                          max_nfev=max_evaluations, method="trf")
        return (np.asarray(solution.x), np.asarray(solution.jac), np.asarray(solution.fun),
                str(solution.message))

    def jacobian_at(phase: list[Condition], z: np.ndarray) -> np.ndarray:
        cache = cache_of(phase)
        return np.column_stack([(cache[tuple(zs)] - cache[tuple(z)]) / (zs[j] - z[j]) / sigma
                                for j, zs in enumerate(steps(z))])

    begin = {s.name: (start or {}).get(s.name, study_value(params, s.name)) for s in scaled}
    z0 = np.array([s.to_z(begin[s.name]) for s in scaled])
    short = search_conditions(conditions, params.period) if search else None
    if short is None:
        z, jac, r, message = solve(conditions, z0, "")
    else:
        z, _, _, message = solve(short, z0, f"search ({short[0].duration_s:g} s runs), ")
        around = [z, *steps(z)]
        speeds(short, around, "search's Jacobian")   # there already unless the search failed
        # the optimum, its Jacobian and the start at the own durations: one batch
        speeds(conditions, [*around, z0], "the conditions' own durations")
        gap = max(float(np.max(np.abs(cache_of(conditions)[tuple(p)]
                                      - cache_of(short)[tuple(p)]) / sigma)) for p in around)
        if gap <= SAME_SPEEDS:
            jac = jacobian_at(conditions, z)
            r = (cache_of(conditions)[tuple(z)] - measured) / sigma
            message += (f" (searched with {short[0].duration_s:g} s runs; the conditions' own "
                        f"durations give the same speeds within {gap:.1e} std)")
        else:
            z, jac, r, message = solve(conditions, z, "")
    cov = covariance(jac, r, weighted)
    m, p = len(conditions), len(names)
    t = float(stats.t.ppf(0.975, m - p)) if m > p else 1.959963984540054
    ci = {s.name: t * math.sqrt(cov[j, j]) * abs(s.dx_dz(float(z[j])))
          if math.isfinite(cov[j, j]) and cov[j, j] >= 0 else math.inf
          for j, s in enumerate(scaled)}
    speeds(conditions, [z0], "start")
    cache = cache_of(conditions)
    return FitResult(
        names=names, values={s.name: s.to_x(float(zi)) for s, zi in zip(scaled, z, strict=True)},
        ci95=ci, correlation=correlation(cov),
        start={s.name: s.to_x(float(zi)) for s, zi in zip(scaled, z0, strict=True)},
        ranges={n: ranges[n] for n in names}, conditions=conditions,
        sigma=[float(x) for x in sigma], weighted=weighted,
        model_before=[float(x) for x in cache[tuple(z0)]],
        model_after=[float(x) for x in cache[tuple(z)]],
        params=params_at(z), runs=runs, wall_s=time.perf_counter() - started,
        message=message,
        at_bound=[s.name for s, zi in zip(scaled, z, strict=True) if zi <= 1e-6 or zi >= 1 - 1e-6],
        batches=batches, search_s=short[0].duration_s if short else None)


def covariance(jac: np.ndarray, residual: np.ndarray, weighted: bool) -> np.ndarray:
    """s^2 (J^T J)^-1 of weighted residuals; infinite if a variable does not move the speeds."""
    m, p = jac.shape
    s2 = float(residual @ residual) / (m - p) if m > p else (1.0 if weighted else math.nan)
    jtj = jac.T @ jac
    if np.linalg.matrix_rank(jtj) < p:
        return np.full((p, p), math.inf)
    return np.asarray(s2 * np.linalg.inv(jtj))


def correlation(cov: np.ndarray) -> np.ndarray:
    """The correlation matrix of a covariance; NaN in the rows of a variable without a variance.

    The same in the scaled variables as in the physical ones: each is a monotone, increasing
    function of the other, so the linearised correlation keeps its size and sign.
    """
    d = np.sqrt(np.diag(cov))
    ok = np.isfinite(d) & (d > 0)
    out = np.full(cov.shape, math.nan)
    if ok.any():
        idx = np.flatnonzero(ok)
        out[np.ix_(idx, idx)] = cov[np.ix_(idx, idx)] / np.outer(d[idx], d[idx])
    return np.asarray(np.clip(out, -1.0, 1.0))


def _step(z: float) -> float:
    return JACOBIAN_STEP if z + JACOBIAN_STEP <= 1.0 else -JACOBIAN_STEP
