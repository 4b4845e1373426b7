"""Calibration: the model parameters that best explain a robot's measured speeds.

The measurements are a campaign's `summary.csv`: one row per condition with `direction`
(`forward`, or `reverse`: the physical robot's reverse, head and tail signals swapped),
`pressure_MPa`, `n` trials, `mean_speed_m_s`, `std_speed_m_s` and optionally `duration_s`
(default 60 s); other columns are ignored. Each condition is simulated with the valve drive
for its duration. The fit is weighted least squares: residual (model - mean) / std, where a
condition with n = 1 or std = 0 gets the median std of the others (all 1 when none has one).
The fitted variables stay inside the parameter file's physical ranges (`ranges:`); they are
scaled to [0, 1] over those ranges (in log10 for a log range), and the Jacobian comes from
forward differences, all of its runs in one batch on the executor. The 95 % confidence
intervals come from that Jacobian at the optimum: covariance s^2 (J^T J)^-1 with s^2 the
weighted residual variance (chi^2 / (m - p); with m = p, s^2 = 1), times Student's t.
"""

from __future__ import annotations

import csv
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import optimize, stats

from snake_msgs_py.contract import PA_PER_MPA
from snake_sim.executor import Executor, Progress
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
from snake_sim.snake import DEFAULT_DT, DEFAULT_MAX_PRESSURE_PA

REQUIRED_COLUMNS = ("direction", "pressure_MPa", "n", "mean_speed_m_s", "std_speed_m_s")
DEFAULT_DURATION_S = 60.0
#: The campaign's direction names, and the simulator's direction for each.
MEASURED_DIRECTIONS = {"forward": "forward", "reverse": "reverse-signals",
                       "reverse-signals": "reverse-signals"}
#: Forward-difference step of the Jacobian, as a fraction of each variable's range.
JACOBIAN_STEP = 1e-3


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

    @property
    def sim_direction(self) -> str:
        return MEASURED_DIRECTIONS[self.direction]

    def label(self) -> str:
        return f"{self.direction} {self.pressure_MPa:.2f} MPa {self.duration_s:g} s"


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
                           f"{', '.join(REQUIRED_COLUMNS)} (optional: duration_s)")
        reader.fieldnames = header
        max_mpa = DEFAULT_MAX_PRESSURE_PA / PA_PER_MPA
        conditions = []
        for row in reader:
            line = reader.line_num
            cell = {k: (v or "").strip() for k, v in row.items() if k is not None}
            direction = cell["direction"]
            if direction not in MEASURED_DIRECTIONS:
                raise FitError(f"{p}, line {line}: direction = {direction!r}: allowed: "
                               f"{', '.join(MEASURED_DIRECTIONS)}")
            pressure = _number(p, line, "pressure_MPa", cell["pressure_MPa"],
                               f"a number > 0 and <= {max_mpa:g} MPa",
                               lambda x: 0 < x <= max_mpa)
            n = _number(p, line, "n", cell["n"], "a whole number >= 1",
                        lambda x: x >= 1 and x.is_integer())
            mean = _number(p, line, "mean_speed_m_s", cell["mean_speed_m_s"], "a number in m/s",
                           lambda x: True)
            std_text = cell["std_speed_m_s"]
            std = math.nan if (n == 1 and std_text in ("", "nan", "NaN")) else _number(
                p, line, "std_speed_m_s", std_text, "a number >= 0 m/s (empty if n = 1)",
                lambda x: x >= 0)
            duration_text = cell.get("duration_s", "")
            duration = DEFAULT_DURATION_S if not duration_text else _number(
                p, line, "duration_s", duration_text,
                f"a number > 0 s, a multiple of {SAMPLE_DT:g} s",
                lambda x: x > 0 and abs(round(x / SAMPLE_DT) * SAMPLE_DT - x) < 1e-9)
            conditions.append(Condition(direction, pressure, int(n), mean, std, duration))
    if not conditions:
        raise FitError(f"{p}: no conditions (a header and no rows)")
    return conditions


def sigmas(conditions: Sequence[Condition]) -> tuple[np.ndarray, bool]:
    """Each condition's std; n = 1 or std = 0 get the median of the others. (sigma, weighted)."""
    known = np.array([c.std_speed_m_s for c in conditions
                      if c.n > 1 and math.isfinite(c.std_speed_m_s) and c.std_speed_m_s > 0])
    if known.size == 0:
        return np.ones(len(conditions)), False
    fill = float(np.median(known))
    return np.array([c.std_speed_m_s if c.n > 1 and math.isfinite(c.std_speed_m_s)
                     and c.std_speed_m_s > 0 else fill for c in conditions]), True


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
    """The fitted variables, their 95 % intervals, and the model before and after."""

    names: list[str]
    values: dict[str, float]
    ci95: dict[str, float]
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

    @property
    def residuals(self) -> list[float]:
        return [m - c.mean_speed_m_s for m, c in zip(self.model_after, self.conditions,
                                                     strict=True)]

    @property
    def rms_residual_m_s(self) -> float:
        return float(np.sqrt(np.mean(np.square(self.residuals))))

    @property
    def rms_before_m_s(self) -> float:
        return float(np.sqrt(np.mean(np.square(
            [m - c.mean_speed_m_s for m, c in zip(self.model_before, self.conditions,
                                                  strict=True)]))))

    def to_json(self) -> dict[str, Any]:
        def finite(x: float) -> float | None:
            return x if math.isfinite(x) else None
        return {
            "params": dict(self.values),
            "ci95": {k: finite(v) for k, v in self.ci95.items()},
            "rms_residual_m_s": self.rms_residual_m_s,
            "rms_residual_before_m_s": self.rms_before_m_s,
            "start": dict(self.start),
            "bounds": {k: [r.low, r.high] for k, r in self.ranges.items()},
            "at_bound": list(self.at_bound),
            "weighted": self.weighted,
            "conditions": [
                {"direction": c.direction, "pressure_MPa": c.pressure_MPa,
                 "duration_s": c.duration_s, "measured_m_s": c.mean_speed_m_s,
                 "sigma_m_s": s, "model_before_m_s": b, "model_m_s": a,
                 "residual_m_s": a - c.mean_speed_m_s}
                for c, s, b, a in zip(self.conditions, self.sigma, self.model_before,
                                      self.model_after, strict=True)],
            "runs": self.runs,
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


def fit(conditions: Sequence[Condition], names: Sequence[str], params: RobotParams,
        ranges: dict[str, Range], executor: Executor, dt: float = DEFAULT_DT,
        progress: bool = True, max_evaluations: int = 30) -> FitResult:
    """Weighted least squares of the speeds over `names`, within `ranges`, from `params`."""
    started = time.perf_counter()
    conditions = list(conditions)
    names = list(names)
    check_request(conditions, names, ranges, params)
    scaled = [Scaled(n, ranges[n]) for n in names]
    measured = np.array([c.mean_speed_m_s for c in conditions])
    sigma, weighted = sigmas(conditions)
    cache: dict[tuple[float, ...], np.ndarray] = {}
    runs = 0
    batches = 0
    reporter = Progress("fit", final=False) if progress else None

    def params_at(z: np.ndarray) -> RobotParams:
        return with_study_values(params, {s.name: s.to_x(float(zi))
                                          for s, zi in zip(scaled, z, strict=True)})

    def speeds(points: list[np.ndarray], what: str) -> None:
        nonlocal runs, batches
        todo = [z for z in points if tuple(z) not in cache]
        if not todo:
            return
        specs = [RunSpec("valves", c.pressure_MPa, c.sim_direction, c.duration_s,
                         params_at(z), dt) for z in todo for c in conditions]
        batches += 1
        if reporter:
            reporter.restart(f"fit batch {batches} ({what})")
        out = executor.map(run_speed, specs, reporter)
        runs += len(specs)
        m = len(conditions)
        for k, z in enumerate(todo):
            cache[tuple(z)] = np.array(out[k * m:(k + 1) * m])

    def residual(z: np.ndarray) -> np.ndarray:
        speeds([z], "speeds")
        if reporter:
            at = ", ".join(f"{s.name} = {s.to_x(float(zi)):.5g}"
                           for s, zi in zip(scaled, z, strict=True))
            rms = float(np.sqrt(np.mean(np.square(cache[tuple(z)] - measured))))
            print(f"fit: RMS {rms * 1e3:.3f} mm/s at {at}", file=sys.stderr, flush=True)
        return np.asarray((cache[tuple(z)] - measured) / sigma)

    def jacobian(z: np.ndarray) -> np.ndarray:
        steps = [z + _step(zj) * np.eye(len(z))[j] for j, zj in enumerate(z)]
        speeds([z, *steps], "Jacobian")
        base = cache[tuple(z)]
        return np.column_stack([(cache[tuple(zs)] - base) / (zs[j] - z[j]) / sigma
                                for j, zs in enumerate(steps)])

    z0 = np.array([s.to_z(study_value(params, s.name)) for s in scaled])
    solution = optimize.least_squares(residual, z0, jac=jacobian, bounds=(0.0, 1.0),
                                      x_scale=1.0, xtol=1e-4, ftol=1e-6, gtol=1e-8,
                                      max_nfev=max_evaluations, method="trf")
    z = np.asarray(solution.x)
    J = np.asarray(solution.jac)
    r = np.asarray(solution.fun)
    m, p = len(conditions), len(names)
    s2 = float(r @ r) / (m - p) if m > p else (1.0 if weighted else math.nan)
    t = float(stats.t.ppf(0.975, m - p)) if m > p else 1.959963984540054
    jtj = J.T @ J
    singular = np.linalg.matrix_rank(jtj) < p  # a variable the speeds do not depend on
    cov = np.full((p, p), math.inf) if singular else s2 * np.linalg.inv(jtj)
    values = {s.name: s.to_x(float(zi)) for s, zi in zip(scaled, z, strict=True)}
    ci = {s.name: t * math.sqrt(cov[j, j]) * abs(s.dx_dz(float(z[j])))
          if math.isfinite(cov[j, j]) and cov[j, j] >= 0 else math.inf
          for j, s in enumerate(scaled)}
    speeds([z0], "start")
    return FitResult(
        names=names, values=values, ci95=ci,
        start={s.name: s.to_x(float(zi)) for s, zi in zip(scaled, z0, strict=True)},
        ranges={n: ranges[n] for n in names}, conditions=conditions,
        sigma=[float(x) for x in sigma], weighted=weighted,
        model_before=[float(x) for x in cache[tuple(z0)]],
        model_after=[float(x) for x in cache[tuple(z)]],
        params=params_at(z), runs=runs, wall_s=time.perf_counter() - started,
        message=str(solution.message),
        at_bound=[s.name for s, zi in zip(scaled, z, strict=True) if zi <= 1e-6 or zi >= 1 - 1e-6])


def _step(z: float) -> float:
    return JACOBIAN_STEP if z + JACOBIAN_STEP <= 1.0 else -JACOBIAN_STEP


def format_result(result: FitResult, units: dict[str, str]) -> str:
    """The fitted values with their intervals, the residual of each condition and the RMS."""
    lines = [f"fitted {', '.join(result.names)} to {len(result.conditions)} conditions "
             f"({'weighted by std' if result.weighted else 'unweighted: no std given'}; "
             f"{result.runs} runs, {result.wall_s:.0f} s): {result.message}"]
    for name in result.names:
        rng = result.ranges[name]
        flag = "  AT BOUND" if name in result.at_bound else ""
        lines.append(f"  {name:<14} = {result.values[name]:.6g} ± {result.ci95[name]:.3g} "
                     f"{units.get(name, '')}  (95 %; range {rng.low:g} to {rng.high:g}, "
                     f"start {result.start[name]:.6g}){flag}")
    lines.append(f"  {'condition':<28} {'measured':>9} {'before':>9} {'after':>9} "
                 f"{'residual':>9}  (mm/s)")
    for c, b, a in zip(result.conditions, result.model_before, result.model_after, strict=True):
        lines.append(f"  {c.label():<28} {c.mean_speed_m_s * 1e3:+9.3f} {b * 1e3:+9.3f} "
                     f"{a * 1e3:+9.3f} {(a - c.mean_speed_m_s) * 1e3:+9.3f}")
    lines.append(f"  RMS residual: {result.rms_residual_m_s * 1e3:.3f} mm/s "
                 f"(before: {result.rms_before_m_s * 1e3:.3f} mm/s)")
    return "\n".join(lines)


def fit_header(result: FitResult, measurements: str | Path, base: str) -> str:
    """The comment block of a fitted parameter file: where it came from and how well it fits."""
    fitted = "; ".join(f"{n} = {result.values[n]:.6g} ± {result.ci95[n]:.3g} (95 %)"
                       for n in result.names)
    return (f"Robot parameters fitted by `snake-sim fit` to {Path(measurements).name}\n"
            f"(base: {base}). {fitted}.\n"
            f"RMS residual {result.rms_residual_m_s * 1e3:.3f} mm/s over "
            f"{len(result.conditions)} conditions. Load with --params or robot_params.")
