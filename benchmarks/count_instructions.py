"""Instructions of one run of the simulator, under callgrind: a load-independent cost figure.

On a shared machine CPU times move with the other work; the instructions a run executes do
not, so small changes to the integrator are judged by them. Callgrind's instrumentation is
switched on only around the run (after imports and a warm-up that loads numba's cache):

    valgrind --tool=callgrind --trace-children=yes --instr-atstart=no \\
        .venv/bin/python -m benchmarks.count_instructions tanh 1

prints "I refs" on exit: divide by the simulated seconds (here 1). Run the same command once
without valgrind first, so that numba compiles outside it (under valgrind that takes very long).
`--model axial` counts the axial model's run (three segments, its default step unless `--dt`);
`--tableau` another integration method.
"""

from __future__ import annotations

import argparse
import os
import subprocess

from benchmarks import described
from snake_sim.params import RobotParams
from snake_sim.simulate import run_tanh, run_valves
from snake_sim.tableaus import TABLEAUS

LEVELS = {"tanh": 20.0, "valves": 0.55}


def instrumentation(state: str) -> None:
    """Switch callgrind's instrumentation of this process on or off (nothing outside valgrind)."""
    subprocess.run(["callgrind_control", "--instr=" + state, str(os.getpid())],
                   capture_output=True, check=False)


def main() -> None:
    parser = argparse.ArgumentParser(description=described(__doc__))
    parser.add_argument("drive", choices=sorted(LEVELS))
    parser.add_argument("seconds", type=float, help="simulated seconds (a multiple of 0.01)")
    parser.add_argument("--model", choices=("prb", "axial"), default="prb")
    parser.add_argument("--dt", type=float, default=None, help="step in s (the model's default)")
    parser.add_argument("--tableau", choices=sorted(TABLEAUS), default=None,
                        help="the integrator's method (snake_sim.tableaus; default ROS34PW2)")
    args = parser.parse_args()
    run = run_tanh if args.drive == "tanh" else run_valves
    params = RobotParams(model=args.model)
    # load numba's cache, warm up
    run(LEVELS[args.drive], 0.1, params=params, dt=args.dt, tableau=args.tableau)
    instrumentation("on")
    run(LEVELS[args.drive], args.seconds, params=params, dt=args.dt, tableau=args.tableau)
    instrumentation("off")


if __name__ == "__main__":
    main()
