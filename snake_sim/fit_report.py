"""What `snake-sim fit` prints and writes: the fit, what the data fix, the optima, the predictions.

Text only; the solver's numbers come in as a FitResult (fit_solver), the distinct optima of
`--starts` (fit_starts) and the predictions of `--holdout` (fit_holdout).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from snake_sim.fit_holdout import Prediction
from snake_sim.fit_solver import STRONG_CORRELATION, FitResult
from snake_sim.fit_starts import Optimum


def format_result(result: FitResult, units: dict[str, str]) -> str:
    """The fitted values with their intervals, the correlations, each condition's residual."""
    lines = [f"fitted {', '.join(result.names)} to {len(result.conditions)} conditions "
             f"({'weighted by std' if result.weighted else 'unweighted: no std given'}; "
             f"{result.runs} runs, {result.wall_s:.0f} s): {result.message}"]
    for name in result.names:
        rng = result.ranges[name]
        flag = "  AT BOUND" if name in result.at_bound else ""
        lines.append(f"  {name:<14} = {result.values[name]:.6g} ± {result.ci95[name]:.3g} "
                     f"{units.get(name, '')}  (95 %; range {rng.low:g} to {rng.high:g}, "
                     f"start {result.start[name]:.6g}){flag}")
    if len(result.names) > 1:
        lines += ["  correlation at the optimum:",
                  "    " + " " * 14 + "".join(f"{n[:9]:>10}" for n in result.names)]
        for name, row in zip(result.names, result.correlation, strict=True):
            lines.append(f"    {name:<14}" + "".join(f"{r:+10.2f}" for r in row))
        lines.append(f"  {correlation_line(result)}")
    lines.append(f"  {'condition':<28} {'measured':>9} {'before':>9} {'after':>9} "
                 f"{'residual':>9}  (mm/s)")
    for c, b, a in zip(result.conditions, result.model_before, result.model_after, strict=True):
        lines.append(f"  {c.label():<28} {c.mean_speed_m_s * 1e3:+9.3f} {b * 1e3:+9.3f} "
                     f"{a * 1e3:+9.3f} {(a - c.mean_speed_m_s) * 1e3:+9.3f}")
    lines.append(f"  RMS residual: {result.rms_residual_m_s * 1e3:.3f} mm/s "
                 f"(before: {result.rms_before_m_s * 1e3:.3f} mm/s)")
    return "\n".join(lines)


def correlation_line(result: FitResult) -> str:
    """Every pair the data cannot tell apart, in one line."""
    pairs = result.correlated_pairs()
    if not pairs:
        return f"no pair correlated above {STRONG_CORRELATION:g}: the data fix each parameter"
    said = "; ".join(f"{a} and {b} move {'together' if r > 0 else 'opposite'} ({r:+.2f})"
                     for a, b, r in pairs)
    return (f"{said}: the data fix one combination of each pair (a ratio for a pair moving "
            "together), not each")


def format_optima(optima: Sequence[Optimum], starts: int) -> str:
    """The distinct optima of the fit from the file and the Sobol starts, lowest first."""
    fits = starts + 1
    lines = [f"distinct optima of {fits} local fits (the file's values and {starts} Sobol "
             f"starts): {len(optima)}"]
    for k, o in enumerate(optima, 1):
        at = ", ".join(f"{n} = {o.best.values[n]:.5g}" for n in o.best.names)
        origin = ", including the file's" if o.from_file else ""
        lines.append(f"  {k}. chi2 {o.best.chi2:.4g}, RMS {o.best.rms_residual_m_s * 1e3:.3f} "
                     f"mm/s at {at} (ended {o.found_by} of {fits} fits{origin})")
    if optima and not optima[0].from_file:
        lines.append("  the fit from the file's values ended in a worse optimum; the result "
                     "above is the lowest one")
    return "\n".join(lines)


def format_predictions(predictions: Sequence[Prediction]) -> str:
    """Per held-out condition: the model's prediction, the measured mean ± trial std, and the
    error in trial stds and in standard errors of the mean (std / sqrt(n))."""
    lines = [f"held out, predicted by the fit ({len(predictions)} conditions):",
             f"  {'condition':<28} {'model':>9} {'measured':>9} {'± std':>7} {'n':>3} "
             f"{'error':>8} {'':>8}  (mm/s; error in trial stds, in std/sqrt(n))"]
    for p in predictions:
        c = p.condition
        lines.append(f"  {c.label():<28} {p.model_m_s * 1e3:+9.3f} "
                     f"{c.mean_speed_m_s * 1e3:+9.3f} {p.sigma_m_s * 1e3:7.3f} {c.n:3d} "
                     f"{p.error_stds:+8.2f} {p.error_sems:+8.2f}")
    if predictions:
        worst = max(abs(p.error_stds) for p in predictions)
        worst_sem = max(abs(p.error_sems) for p in predictions)
        lines.append(f"  largest error: {worst:.2f} trial stds, {worst_sem:.2f} standard "
                     "errors of the mean")
    return "\n".join(lines)


def fit_header(result: FitResult, measurements: str | Path, base: str) -> str:
    """The comment block of a fitted parameter file: where it came from and how well it fits."""
    fitted = "; ".join(f"{n} = {result.values[n]:.6g} ± {result.ci95[n]:.3g} (95 %)"
                       for n in result.names)
    return (f"Robot parameters fitted by `snake-sim fit` to {Path(measurements).name}\n"
            f"(base: {base}). {fitted}.\n"
            f"RMS residual {result.rms_residual_m_s * 1e3:.3f} mm/s over "
            f"{len(result.conditions)} conditions. Load with --params or robot_params.")
