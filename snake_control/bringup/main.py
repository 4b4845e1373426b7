"""Bring up the stack without `ros2 launch`: the gait with the simulation node (or the bridge).

    snake-bringup --duration 60 --plot path.png --ros-args -p pressure:=0.55

starts `sim` (with use_sim_time: it publishes /clock at its real_time_factor) and `gait` as
separate processes from a parameter file (default: config/bringup.yaml, installed under
share/snake_control/config), forwards everything from `--ros-args` on to both, waits until they
have discovered each other (checking all the while that none has exited), starts the gait
through its `gait/enable` service (relative: `-r __ns:=/snake` moves it), and records odometry.
After `--duration` simulated seconds (or on Ctrl-C) it stops the gait, prints the undulation
speed (snake_sim.metrics: after two periods of warm-up, over whole periods) and writes a plot
of the path. With `--hardware` it starts `bridge` instead of `sim`, in real time.

Ctrl-C (or SIGTERM) stops everything in order: the gait first (its safe state goes out), then
the simulation or bridge, each by its own pid, SIGINT then SIGKILL; further SIGINT/SIGTERM are
ignored until that is done, and each child's exit code is printed. The parts: the stack's
launcher, client and child processes (snake_control.stack, shared with the campaign),
recorder.py (bringup's node), report.py, plot.py and csv_file.py (the output).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from snake_control.cli_util import PARAMS_NAME, default_params_file, say, split_ros_args
from snake_control.stack.launcher import StackLauncher

if TYPE_CHECKING:
    from snake_control.bringup.recorder import Recorder

PROGRAM = "snake-bringup"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROGRAM,
        description="Start the gait with the simulation node (or the hardware bridge).",
        epilog="Arguments after --ros-args go to every node, e.g. --ros-args -p pressure:=0.55")
    p.add_argument("--params-file", type=Path, default=None,
                   help=f"ROS parameter file for all nodes (default: config/{PARAMS_NAME})")
    p.add_argument("--hardware", action="store_true",
                   help="start the hardware bridge instead of the simulation (real time)")
    p.add_argument("--duration", type=float, default=None,
                   help="run this long (simulated s; wall s with --hardware), then stop; "
                        "default: until Ctrl-C")
    p.add_argument("--plot", type=Path, default=None, help="write a PNG of the path here")
    p.add_argument("--csv", type=Path, default=None,
                   help="write t, com_x, com_y (s since the gait started, m) here")
    p.add_argument("--startup-timeout", type=float, default=30.0,
                   help="wall seconds to wait for the nodes to discover each other")
    return p


def report(rec: Recorder, t0: float, t1: float, period: float,
           args: argparse.Namespace) -> None:
    """Print the speed and distance from t0 to t1; write the plot and CSV if asked."""
    from snake_control.bringup.csv_file import write_csv
    from snake_control.bringup.plot import write_plot
    from snake_control.bringup.report import resample, speed_text, summary_line

    recording = rec.snapshot()
    try:
        track = resample(recording, t0, t1)
    except ValueError as exc:
        say(f"snake-bringup: no speed: {exc}", err=True)
        return
    say(summary_line(track, period))
    if args.csv:
        write_csv(args.csv, track)
        say(f"wrote {args.csv}")
    if args.plot:
        write_plot(args.plot, track, recording, t0,
                   f"gait against the simulation: {speed_text(track, period)}")
        say(f"wrote {args.plot}")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    own, ros_args = split_ros_args(argv[1:])
    args = build_parser().parse_args(own)
    params_file = args.params_file or default_params_file(PROGRAM)
    if not params_file.exists():
        say(f"snake-bringup: parameter file {params_file} does not exist", err=True)
        return 2
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    sim = not args.hardware
    forwarded = ros_args[1:]
    # ROS is imported only now: --help and a bad argument answer without it
    from snake_control.bringup.recorder import Recorder
    from snake_control.nodes.runtime import catch_stop_signals, ignore_stop_signals

    catch_stop_signals()
    stack = StackLauncher(hardware=args.hardware, params_file=params_file, forwarded=forwarded)
    rec: Recorder | None = None
    t0: float | None = None
    t1 = math.inf
    period = 2.0
    code = 0
    try:
        stack.start()
        say(f"started {stack.describe()} with {params_file}")
        rec = Recorder(forwarded and ["--ros-args", *forwarded], sim, stack.check)
        rec.wait_for_stack(args.startup_timeout)
        if sim:
            rec.wait_for(lambda: rec is not None and rec.latest_stamp() > -math.inf,
                         args.startup_timeout, "the simulation's first odometry")
        else:
            rec.wait_for_link_up(args.startup_timeout)
        gait_params = rec.gait_parameters(["period", "pressure"], args.startup_timeout)
        period = gait_params["period"]
        say(f"gait parameters: pressure {gait_params['pressure']:g} MPa, period {period:g} s")
        t0 = rec.start_gait(args.startup_timeout)
        say(f"gait started at t = {t0:.3f} s; "
            + (f"running {args.duration:g} s" if args.duration else "Ctrl-C to stop"))
        while True:
            stack.check()
            if args.duration is not None and (
                    (sim and rec.latest_stamp() >= t0 + args.duration)
                    or (not sim and time.time() >= t0 + args.duration)):
                break
            time.sleep(0.05)
        t1 = t0 + args.duration if args.duration is not None else rec.latest_stamp()
        rec.stop_gait(10.0)
    except KeyboardInterrupt:
        say("snake-bringup: stopping", err=True)
        if rec is not None:
            t1 = rec.latest_stamp()
    except (TimeoutError, RuntimeError) as exc:
        say(f"snake-bringup: {exc}", err=True)
        code = 1
    finally:
        ignore_stop_signals()  # a second Ctrl-C or a SIGTERM must not cut the stop short
        for child, child_code in stack.stop():  # the gait first: its safe state goes out
            say(f"{child.name} (pid {child.pid}) exited with code {child_code}")
            if child_code != 0:
                say(f"snake-bringup: the end of {child.name}'s stderr:\n{child.stderr_tail()}",
                    err=True)
        if rec is not None:
            if sim and t0 is not None:
                report(rec, t0, t1, period, args)
            rec.close()
    return code
