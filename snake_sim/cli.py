"""`snake-sim`: run the model once (`run`), over amplitudes (`sweep`), fit it to measured speeds
(`fit`) or find which parameters move its speed (`sensitivity`).

Sweeps, fits and sensitivity studies run on local processes (`--jobs`) or on a Dask cluster
(`--scheduler ADDRESS`). Bad arguments print one line naming the argument and what is allowed,
and exit with status 2.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from snake_msgs_py.directions import SIM_DIRECTIONS
from snake_msgs_py.waveform import MODES
from snake_sim.axial_snake import AXIAL_DEFAULT_DT
from snake_sim.cli_args import Parser as _Parser
from snake_sim.cli_args import positive as _positive
from snake_sim.executor import ExecutorError, Progress, make_executor
from snake_sim.params import (
    MAX_SEGMENTS,
    MODELS,
    SCALE_SUFFIX,
    SPEC,
    ParameterError,
    RobotParams,
    load_params,
    load_ranges,
)
from snake_sim.simulate import Result, run_tanh, run_valves
from snake_sim.snake import DEFAULT_DT
from snake_sim.sweep import DEFAULT_AMPLITUDES, DEFAULT_DIRECTIONS, sweep, write_csv

MODE_HELP = ("valve drive: the gait's mode (peristaltic: both chambers of a segment together); "
             "the tanh drive only undulates")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="snake-sim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    common = _Parser(add_help=False)
    common.add_argument("--params", type=Path, default=None,
                        help="robot parameter YAML (default: Table 1, as config/robot.yaml)")
    common.add_argument("--dt", type=_positive("--dt", "s"), default=None,
                        help=f"a fixed integrator step in s, dividing 0.01 (default: the "
                             f"model's: {DEFAULT_DT} fixed for prb; error-controlled steps of "
                             f"at most {float(AXIAL_DEFAULT_DT)} for axial)")
    common.add_argument("--model", choices=MODELS, default=None,
                        help="prb (the paper's) or axial (chambers stretch); default: the "
                             "parameter file's, prb")
    common.add_argument("--segments", type=int, default=None,
                        help=f"segments of the simulated chain, 1 to {MAX_SEGMENTS} (axial "
                             "model only; default: the parameter file's, 3)")
    common.add_argument("--period", type=_positive("--period", "s"), default=None,
                        help="gait period T in s (default: the parameter file's, 2)")

    run = sub.add_parser("run", parents=[common], help="one run; CSV, plot, JSON summary")
    run.add_argument("--amplitude", type=_positive("--amplitude", "N", True), default=20.0,
                     help="tanh drive amplitude A in N (default 20)")
    run.add_argument("--duration", type=_positive("--duration", "s"), default=60.0,
                     help="simulated seconds, a multiple of 0.01 (default 60)")
    run.add_argument("--direction", choices=SIM_DIRECTIONS, default="forward")
    run.add_argument("--drive", choices=("tanh", "valves"), default="tanh")
    run.add_argument("--mode", choices=MODES, default="undulation", help=MODE_HELP)
    run.add_argument("--pressure", type=_positive("--pressure", "MPa"), default=0.55,
                     help="valve drive: regulator setpoint in MPa (default 0.55)")
    run.add_argument("--csv", type=Path, help="write t,com_x,com_y,theta_1..theta_9 at 100 Hz")
    run.add_argument("--plot", type=Path, help="write a PNG of the path and body snapshots")
    run.add_argument("--json", action="store_true", help="print a JSON summary")

    sw = sub.add_parser("sweep", parents=[common], help="speed over amplitudes (Fig. 4)",
                        description="The tanh drive's speed over amplitudes (the paper's Fig. 4). "
                                    "No --mode: the tanh drive (eq. 13) only undulates; "
                                    "peristalsis runs on the valve drive (run, fit, "
                                    "sensitivity).")
    sw.add_argument("--amplitudes", type=_positive("--amplitudes", "N"), nargs="+",
                    default=list(DEFAULT_AMPLITUDES), help="N (default 5 10 ... 40)")
    sw.add_argument("--directions", choices=SIM_DIRECTIONS, nargs="+",
                    default=list(DEFAULT_DIRECTIONS))
    sw.add_argument("--duration", type=_positive("--duration", "s"), default=20.0,
                    help="simulated seconds per run (default 20)")
    sw.add_argument("--mode", choices=MODES, default="undulation",
                    help="undulation only: the tanh drive (eq. 13) does not run peristalsis")
    sw.add_argument("--csv", type=Path, default=Path("sweep.csv"))
    sw.add_argument("--plot", type=Path, default=Path("sweep.png"))
    _add_executor_args(sw)

    ft = sub.add_parser("fit", parents=[common],
                        help="fit parameters to measured speeds (a campaign's summary.csv)")
    ft.add_argument("measured", type=Path, metavar="MEASURED.csv",
                    help="columns direction, pressure_MPa, n, mean_speed_m_s, std_speed_m_s "
                         "(optional duration_s, default 60)")
    ft.add_argument("--fit", required=True, metavar="NAMES",
                    help="comma-separated parameters to fit, e.g. k_A,mu_tb")
    ft.add_argument("--mode", choices=MODES, default="undulation",
                    help="the gait's mode the campaign ran, for every condition (summary.csv "
                         "does not say; default undulation)")
    ft.add_argument("--out", type=Path, help="write the fitted, complete parameter file")
    ft.add_argument("--json", action="store_true", help="print a JSON result")
    ft.add_argument("--plot", type=Path, help="write a PNG: measured, model before and after "
                                              "(held-out conditions apart)")
    ft.add_argument("--max-evaluations", type=int, default=30,
                    help="most evaluations of all conditions, per local fit (default 30)")
    ft.add_argument("--starts", type=int, default=None, metavar="N",
                    help="N further local fits from a Sobol design over the ranges; the "
                         "report lists the distinct optima")
    ft.add_argument("--seed", type=int, default=1, help="seed of the Sobol design (1)")
    ft.add_argument("--holdout", default=None, metavar="PRESSURES",
                    help="comma-separated pressures (MPa) to leave out of the fit and predict, "
                         "e.g. 0.45,0.55,0.65")
    _add_executor_args(ft)

    se = sub.add_parser("sensitivity", parents=[common],
                        help="Morris or Sobol sensitivity of the speed to parameters")
    se.add_argument("--drive", choices=("valves", "tanh"), default="valves")
    se.add_argument("--levels", type=_positive("--levels", "MPa or N"), nargs="+",
                    default=None, help="pressures in MPa (valves; default 0.40 0.55 0.65) "
                                       "or amplitudes in N (tanh; default 20 30 40)")
    se.add_argument("--directions", choices=SIM_DIRECTIONS, nargs="+", default=None,
                    help="default: forward reverse-signals (valves), forward reverse-friction "
                         "(tanh)")
    se.add_argument("--vary", default=None, metavar="NAMES",
                    help="comma-separated parameters (default: per drive, see docs/studies.md)")
    se.add_argument("--range", action="append", default=[], metavar="NAME=LOW:HIGH[:log]",
                    help="override a physical range of the parameter file")
    se.add_argument("--mode", choices=MODES, default="undulation",
                    help="valve drive: the gait's mode of every run (peristaltic: both "
                         "chambers of a segment together); the tanh drive only undulates")
    se.add_argument("--method", choices=("morris", "sobol"), default="morris")
    se.add_argument("--trajectories", type=int, default=8, help="Morris trajectories (8)")
    se.add_argument("--num-levels", type=int, default=4, help="Morris grid levels (4)")
    se.add_argument("--samples", type=int, default=64,
                    help="Sobol base samples N, a power of 2: N (k + 2) runs per condition")
    se.add_argument("--seed", type=int, default=1)
    se.add_argument("--duration", type=_positive("--duration", "s"), default=30.0,
                    help="simulated seconds per run (default 30)")
    se.add_argument("--csv", type=Path, help="write every sample and its outputs")
    se.add_argument("--plot", type=Path, help="write a PNG of the indices")
    se.add_argument("--json", action="store_true", help="print a JSON result")
    _add_executor_args(se)
    return parser


def _add_executor_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--jobs", type=int, default=None,
                   help="local processes (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run on the Dask cluster of this scheduler, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def write_run_csv(result: Result, path: Path) -> None:
    com = result.com
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["t", "com_x", "com_y",
                    *[f"theta_{i}" for i in range(1, result.n_links + 1)]])
        for row in np.column_stack([result.t, com, result.angles]):
            w.writerow([f"{row[0]:.2f}", *[f"{x:.9g}" for x in row[1:]]])


def _run(args: argparse.Namespace, params: RobotParams) -> int:
    start = time.perf_counter()
    if args.drive == "valves":
        result = run_valves(args.pressure, args.duration, args.direction, params, args.dt,
                            args.mode)
    elif args.mode != "undulation":
        raise ValueError(f"--mode = {args.mode}: the tanh drive undulates; use --drive valves")
    else:
        result = run_tanh(args.amplitude, args.duration, args.direction, params, args.dt)
    wall = time.perf_counter() - start
    if args.csv:
        write_run_csv(result, args.csv)
    if args.plot:
        from snake_sim.plotting import plot_run
        plot_run(result, args.plot)
    summary = {**result.summary(), "wall_s": wall}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"{args.drive} {args.direction}: speed {result.speed_m_s * 100:+.3f} cm/s "
              f"over {args.duration:g} s (wall {wall:.2f} s)")
    return 0


def _sweep(args: argparse.Namespace, params: RobotParams) -> int:
    if args.mode != "undulation":
        raise ValueError(f"--mode = {args.mode}: the sweep is the tanh drive's (Fig. 4), which "
                         "only undulates; peristalsis runs on the valve drive (snake-sim run, "
                         "fit or sensitivity --drive valves)")
    start = time.perf_counter()
    tasks = [(d, a) for d in args.directions for a in args.amplitudes]

    def describe(i: int, speed: float) -> str:
        return f"{tasks[i][0]} A = {tasks[i][1]:g} N: {speed * 100:+.3f} cm/s"

    progress = None if args.quiet else Progress("sweep", describe=describe)
    with make_executor(args.scheduler, args.jobs) as executor:
        points = sweep(args.amplitudes, args.directions, args.duration, params, args.dt,
                       on_done=progress, executor=executor)
    wall = time.perf_counter() - start
    write_csv(points, args.csv)
    from snake_sim.plotting import plot_sweep
    speeds = {d: [p.speed_m_s for p in points if p.direction == d] for d in args.directions}
    plot_sweep(args.amplitudes, speeds, args.plot)
    print(f"{len(points)} runs in {wall:.1f} s; wrote {args.csv} and {args.plot}")
    return 0


def _units() -> dict[str, str]:
    units = {name: spec.unit for name, spec in SPEC.items()}
    units.update({name + SCALE_SUFFIX: "(factor)" for name, spec in SPEC.items() if spec.length})
    return units


def _names(text: str) -> list[str]:
    return [n.strip() for n in text.split(",") if n.strip()]


def _fit(args: argparse.Namespace, params: RobotParams) -> int:
    from snake_sim.fit_data import read_measurements
    from snake_sim.fit_holdout import parse_pressures, predict, split
    from snake_sim.fit_report import (
        fit_header,
        format_optima,
        format_predictions,
        format_result,
    )
    from snake_sim.fit_solver import check_request, fit
    from snake_sim.fit_starts import (
        best_of,
        check_starts,
        distinct_optima,
        fit_starts,
        sobol_starts,
    )
    from snake_sim.params import write_params

    conditions = [dataclasses.replace(c, mode=args.mode)
                  for c in read_measurements(args.measured)]
    ranges = load_ranges(args.params)
    names = _names(args.fit)
    fitted, held = (split(conditions, parse_pressures(args.holdout), len(names))
                    if args.holdout is not None else (conditions, []))
    check_request(fitted, names, ranges, params)  # refuse before connecting or running
    if args.starts is not None:
        check_starts(args.starts)
    if args.max_evaluations < 1:
        raise ValueError(f"--max-evaluations = {args.max_evaluations}: allowed is a whole "
                         "number >= 1")
    started = time.perf_counter()
    with make_executor(args.scheduler, args.jobs) as executor:
        result = fit(fitted, names, params, ranges, executor, args.dt,
                     progress=not args.quiet, max_evaluations=args.max_evaluations)
        optima = []
        if args.starts:
            others = fit_starts(fitted, names, params, ranges, executor,
                                sobol_starts(names, ranges, args.starts, args.seed), args.dt,
                                args.max_evaluations, progress=not args.quiet)
            optima = distinct_optima(result, others)
            result = best_of(result, others, time.perf_counter() - started)
        predictions = predict(result, held, executor, args.dt) if held else []
    if args.out:
        write_params(result.params, load_ranges(args.params), args.out,
                     fit_header(result, args.measured, str(args.params or "Table 1")))
    if args.plot:
        from snake_sim.study_plots import plot_fit
        plot_fit(result, args.plot, predictions)
    if args.json:
        print(json.dumps({**result.to_json(),
                          "optima": [{"params": o.best.values, "chi2": o.best.chi2,
                                      "rms_residual_m_s": o.best.rms_residual_m_s,
                                      "found_by": o.found_by, "from_file": o.from_file}
                                     for o in optima],
                          "holdout": [p.to_json() for p in predictions]}, indent=2))
    else:
        print(format_result(result, _units()))
        if args.starts:
            print(format_optima(optima, args.starts))
        if predictions:
            print(format_predictions(predictions))
        for path in (args.out, args.plot):
            if path:
                print(f"wrote {path}")
    return 0


def _range_overrides(texts: Sequence[str]) -> dict[str, list[object]]:
    out: dict[str, list[object]] = {}
    for text in texts:
        name, _, spec = text.partition("=")
        parts = spec.split(":")
        try:
            if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] != "log"):
                raise ValueError
            out[name.strip()] = [float(parts[0]), float(parts[1]), *parts[2:]]
        except ValueError:
            raise ValueError(f"--range {text!r}: allowed is NAME=LOW:HIGH or "
                             "NAME=LOW:HIGH:log") from None
    return out


def _sensitivity(args: argparse.Namespace, params: RobotParams) -> int:
    from snake_sim.params import ranges_from_mapping
    from snake_sim.sensitivity import (
        DEFAULT_VARY,
        build_problem,
        format_table,
        run_study,
        write_samples_csv,
    )

    ranges = load_ranges(args.params)
    overrides = _range_overrides(args.range)
    if overrides:
        merged = ranges_from_mapping(overrides, source="--range")
        ranges.update({k: merged[k] for k in overrides})
    levels = args.levels or ([0.40, 0.55, 0.65] if args.drive == "valves" else [20.0, 30.0, 40.0])
    directions = args.directions or (["forward", "reverse-signals"] if args.drive == "valves"
                                     else ["forward", "reverse-friction"])
    names = _names(args.vary) if args.vary else list(DEFAULT_VARY[args.drive])
    for flag, value, low in (("--trajectories", args.trajectories, 2),
                             ("--num-levels", args.num_levels, 2), ("--samples", args.samples, 2)):
        if value < low:
            raise ValueError(f"{flag} = {value}: allowed is a whole number >= {low}")
    if args.method == "sobol" and args.samples & (args.samples - 1):
        raise ValueError(f"--samples = {args.samples}: allowed is a power of 2")
    if args.drive == "tanh" and args.mode != "undulation":
        raise ValueError(f"--mode = {args.mode}: the tanh drive only undulates; use --drive "
                         "valves")
    build_problem(names, ranges)  # refuse before connecting or running
    with make_executor(args.scheduler, args.jobs) as executor:
        result = run_study(args.drive, levels, directions, names, ranges, params, executor,
                           args.method, args.trajectories, args.num_levels, args.samples,
                           args.duration, args.seed, args.dt, progress=not args.quiet,
                           mode=args.mode)
    if args.csv:
        write_samples_csv(result, args.csv)
    if args.plot:
        from snake_sim.study_plots import plot_sensitivity
        plot_sensitivity(result, args.plot)
    if args.json:
        print(json.dumps(result.to_json(), indent=2))
    else:
        print(format_table(result))
        for path in (args.csv, args.plot):
            if path:
                print(f"wrote {path}")
    return 0


def with_model_args(params: RobotParams, args: argparse.Namespace) -> RobotParams:
    """The parameter file's values with --model, --segments and --period applied."""
    model = args.model or params.model
    if args.segments is not None:
        params = params.with_segments(args.segments, model)
    elif model != params.model:
        params = params.replace(model=model)
    if args.period is not None:
        params = params.replace(period=args.period)
    return params


COMMANDS = {"run": _run, "sweep": _sweep, "fit": _fit, "sensitivity": _sensitivity}


def main(argv: Sequence[str] | None = None) -> int:
    from snake_sim.fit_data import FitError
    from snake_sim.sensitivity import SensitivityError

    parser = build_parser()
    args = parser.parse_args(argv)
    jobs = getattr(args, "jobs", None)
    if jobs is not None and jobs < 1:
        parser.exit(2, f"snake-sim: error: --jobs = {jobs}: allowed is a whole number >= 1\n")
    try:
        params = with_model_args(load_params(args.params), args)
        return COMMANDS[args.command](args, params)
    except (ParameterError, FitError, SensitivityError, ExecutorError, ValueError) as err:
        parser.exit(2, f"snake-sim: error: {err}\n")


if __name__ == "__main__":
    sys.exit(main())
