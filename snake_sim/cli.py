"""`snake-sim`: run the model once (`run`) or over amplitudes (`sweep`).

Bad arguments print one line naming the argument and what is allowed, and exit with status 2.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

import numpy as np

from snake_sim.params import ParameterError, RobotParams, load_params
from snake_sim.simulate import DIRECTIONS, Result, run_tanh, run_valves
from snake_sim.snake import DEFAULT_DT
from snake_sim.sweep import DEFAULT_AMPLITUDES, DEFAULT_DIRECTIONS, print_progress, sweep, write_csv


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _positive(name: str, unit: str, allow_zero: bool = False) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            x = math.nan
        if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
            bound = ">= 0" if allow_zero else "> 0"
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: allowed is a number {bound}"
                                             f" {unit}".rstrip())
        return x
    parse.__name__ = name
    return parse


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="snake-sim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    common = _Parser(add_help=False)
    common.add_argument("--params", type=Path, default=None,
                        help="robot parameter YAML (default: Table 1, as config/robot.yaml)")
    common.add_argument("--dt", type=_positive("--dt", "s"), default=DEFAULT_DT,
                        help=f"integrator step in s, dividing 0.01 (default {DEFAULT_DT})")

    run = sub.add_parser("run", parents=[common], help="one run; CSV, plot, JSON summary")
    run.add_argument("--amplitude", type=_positive("--amplitude", "N", True), default=20.0,
                     help="tanh drive amplitude A in N (default 20)")
    run.add_argument("--duration", type=_positive("--duration", "s"), default=60.0,
                     help="simulated seconds, a multiple of 0.01 (default 60)")
    run.add_argument("--direction", choices=DIRECTIONS, default="forward")
    run.add_argument("--drive", choices=("tanh", "valves"), default="tanh")
    run.add_argument("--pressure", type=_positive("--pressure", "MPa"), default=0.55,
                     help="valve drive: regulator setpoint in MPa (default 0.55)")
    run.add_argument("--csv", type=Path, help="write t,com_x,com_y,theta_1..theta_9 at 100 Hz")
    run.add_argument("--plot", type=Path, help="write a PNG of the path and body snapshots")
    run.add_argument("--json", action="store_true", help="print a JSON summary")

    sw = sub.add_parser("sweep", parents=[common], help="speed over amplitudes (Fig. 4)")
    sw.add_argument("--amplitudes", type=_positive("--amplitudes", "N"), nargs="+",
                    default=list(DEFAULT_AMPLITUDES), help="N (default 5 10 ... 40)")
    sw.add_argument("--directions", choices=DIRECTIONS, nargs="+",
                    default=list(DEFAULT_DIRECTIONS))
    sw.add_argument("--duration", type=_positive("--duration", "s"), default=20.0,
                    help="simulated seconds per run (default 20)")
    sw.add_argument("--jobs", type=int, default=None, help="processes (default: all cores)")
    sw.add_argument("--csv", type=Path, default=Path("sweep.csv"))
    sw.add_argument("--plot", type=Path, default=Path("sweep.png"))
    sw.add_argument("--quiet", action="store_true", help="no progress lines")
    return parser


def write_run_csv(result: Result, path: Path) -> None:
    com = result.com
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["t", "com_x", "com_y", *[f"theta_{i}" for i in range(1, 10)]])
        for row in np.column_stack([result.t, com, result.q[:, 2:]]):
            w.writerow([f"{row[0]:.2f}", *[f"{x:.9g}" for x in row[1:]]])


def _run(args: argparse.Namespace, params: RobotParams) -> int:
    start = time.perf_counter()
    if args.drive == "valves":
        result = run_valves(args.pressure, args.duration, args.direction, params, args.dt)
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
    start = time.perf_counter()
    points = sweep(args.amplitudes, args.directions, args.duration, params, args.dt,
                   args.jobs, None if args.quiet else print_progress)
    wall = time.perf_counter() - start
    write_csv(points, args.csv)
    from snake_sim.plotting import plot_sweep
    speeds = {d: [p.speed_m_s for p in points if p.direction == d] for d in args.directions}
    plot_sweep(args.amplitudes, speeds, args.plot)
    print(f"{len(points)} runs in {wall:.1f} s; wrote {args.csv} and {args.plot}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "sweep" and args.jobs is not None and args.jobs < 1:
        parser.exit(2, f"snake-sim: error: --jobs = {args.jobs}: allowed is a whole number >= 1\n")
    try:
        params = load_params(args.params)
        if args.command == "run":
            return _run(args, params)
        return _sweep(args, params)
    except (ParameterError, ValueError) as err:
        parser.exit(2, f"snake-sim: error: {err}\n")


if __name__ == "__main__":
    sys.exit(main())
