"""`snake-campaign`: the paper's section 3.3 protocol on the simulation or the robot, recorded.

    snake-campaign --config config/campaign_paper.yaml --out DIR [--hardware] [--resume]
                   [--parallel N] [--ros-args ...]

For every direction, pressure and trial of the protocol (snake_control.campaign.config) it sets
the gait's `direction` and `pressure`, brings the robot to its start (the simulation node's
`sim/reset`; on the robot the operator levels the sand, places it and presses Enter), starts the
gait through `gait/enable`, stops it after `duration_s`, and measures the speed: from `odom` on
the simulation, from `tracker_topic` or the operator's distance on the robot. Each trial is
recorded as a rosbag2 MCAP bag (snake_control.campaign.bag) and written to trials.csv the moment
it ends; at the end come summary.csv (with the offline model's speed for each condition) and
campaign.png.

The parts, one job each: this module (the command line), stack (one stack's processes and
node), recorder (the campaign's node: the stack's client that records), operator (the prompts on
the robot), trial (a simulated trial and a robot trial), bookkeeping (the output directory, the
rows, the progress), pool (who runs the trials). With `--parallel N` (simulation only) N stacks
run side by side, each in its own ROS domain (ROS_DOMAIN_ID, +1, ...), and share the trials.
Ctrl-C (or SIGTERM) stops the running trials (the gait's safe state first), marks them
incomplete in trials.csv and stops; `--resume` skips the complete trials and runs the rest.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
from pathlib import Path

from snake_control.campaign.bookkeeping import Campaign, prepare_out
from snake_control.campaign.config import ConfigError, load_config
from snake_control.campaign.operator import OperatorGoneError
from snake_control.campaign.pool import run_hardware, run_sim
from snake_control.campaign.stack import Stack
from snake_control.cli_util import default_params_file, say, split_ros_args

PACKAGE = "snake_control"
PROGRAM = "snake-campaign"
DEFAULT_CONFIG = "campaign_paper.yaml"
#: Exit code after Ctrl-C/SIGTERM (the shell's 128 + SIGINT).
EXIT_INTERRUPTED = 130


def default_config_file() -> Path:
    """config/campaign_paper.yaml: the installed copy (share/snake_control), else the source's."""
    for candidate in (default_params_file(PROGRAM).with_name(DEFAULT_CONFIG),
                      Path(sys.prefix) / "share" / PACKAGE / "config" / DEFAULT_CONFIG,
                      Path(__file__).resolve().parents[2] / "config" / DEFAULT_CONFIG):
        if candidate.exists():
            return candidate
    return Path(__file__).resolve().parents[2] / "config" / DEFAULT_CONFIG


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROGRAM,
        description="Run the paper's experiment protocol (every direction x pressure x trial) on "
                    "the simulation or the robot; record every trial.",
        epilog="Arguments after --ros-args go to every node, e.g. --ros-args -p port:=/dev/ttyACM0")
    p.add_argument("--config", type=Path, default=None,
                   help=f"protocol file (default: config/{DEFAULT_CONFIG}, the paper's)")
    p.add_argument("--out", type=Path, required=True,
                   help="output directory: trials.csv, summary.csv, campaign.png, bags/")
    p.add_argument("--hardware", action="store_true",
                   help="the robot through the bridge (real time, operator prompts on stdin)")
    p.add_argument("--resume", action="store_true",
                   help="go on with the campaign in --out: skip its complete trials")
    p.add_argument("--parallel", type=int, default=1,
                   help="simulation only: stacks side by side, in ROS domains ROS_DOMAIN_ID, "
                        "+1, ... (default 1)")
    p.add_argument("--domain-ids", type=int, nargs="+", default=None,
                   help="the stacks' ROS domain ids (instead of consecutive ones)")
    p.add_argument("--params-file", type=Path, default=None,
                   help="ROS parameter file for the nodes (default: config/bringup.yaml)")
    p.add_argument("--startup-timeout", type=float, default=60.0,
                   help="wall seconds to wait for the nodes to discover each other")
    return p


def _refuse(text: str) -> int:
    print(f"snake-campaign: {text}", file=sys.stderr)
    return 2


def _domains(args: argparse.Namespace) -> list[int] | str:
    """The stacks' domain ids, or why the arguments are refused."""
    if args.domain_ids is not None:
        ids = list(args.domain_ids)
    else:
        if not 1 <= args.parallel <= 16:
            return f"--parallel = {args.parallel}: allowed is 1 to 16"
        base_text = os.environ.get("ROS_DOMAIN_ID", "0") or "0"
        try:
            base = int(base_text)
        except ValueError:
            return f"ROS_DOMAIN_ID = {base_text!r}: allowed is an integer 0 to 232"
        ids = [base + k for k in range(args.parallel)]
    bad = [d for d in ids if not 0 <= d <= 232]
    if bad or len(set(ids)) != len(ids):
        return f"domain ids {ids}: allowed are distinct integers 0 to 232"
    if args.hardware and len(ids) > 1:
        return "--parallel/--domain-ids: the robot is one; allowed with --hardware is 1 stack"
    return ids


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    own, ros_args = split_ros_args(argv[1:])
    args = build_parser().parse_args(own)
    config_path = args.config or default_config_file()
    try:
        config = load_config(config_path)
    except ConfigError as exc:
        return _refuse(str(exc))
    if not args.hardware and config.tracker_topic:
        return _refuse(f"tracker_topic = {config.tracker_topic!r}: the simulation measures "
                       "from odom; allowed without --hardware is empty")
    domains = _domains(args)
    if isinstance(domains, str):
        return _refuse(domains)
    params_file = args.params_file or default_params_file(PROGRAM)
    if not params_file.is_file():
        return _refuse(f"--params-file {params_file}: no such file")
    prepared = prepare_out(config, args.out, args.resume)
    if isinstance(prepared, str):
        return _refuse(prepared)
    campaign = Campaign(config, args.out, prepared)
    todo = campaign.todo()
    say(f"campaign: {len(campaign.keys)} trials of {config.duration_s:g} s "
        f"({len(config.directions)} directions x {len(config.pressures_MPa)} pressures x "
        f"{config.trials}); {len(campaign.keys) - len(todo)} already complete, {len(todo)} to "
        f"run on the {'robot' if args.hardware else 'simulation'} with config {config_path}")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from snake_control.nodes.runtime import catch_stop_signals, ignore_stop_signals

    catch_stop_signals()
    forwarded = ros_args[1:]
    stacks = [Stack(i, d, config, args.hardware, params_file, forwarded)
              for i, d in enumerate(domains[:max(1, min(len(domains), len(todo)))])]
    stop = threading.Event()
    code = 0
    interrupted = False
    try:
        if todo:
            for stack in stacks:
                stack.start(args.startup_timeout)
            say("stack" + ("s" if len(stacks) > 1 else "") + " up: "
                + "; ".join(s.describe() for s in stacks))
            if args.hardware:
                interrupted = run_hardware(stacks[0], campaign, todo, stop)
            else:
                interrupted = run_sim(stacks, campaign, todo, stop)
    except KeyboardInterrupt:
        interrupted = True
    except (TimeoutError, RuntimeError, OperatorGoneError) as exc:
        print(f"snake-campaign: {exc}", file=sys.stderr)
        code = 1
    finally:
        ignore_stop_signals()  # the ordered stop must not be cut short
        stop.set()
        for stack in stacks:
            stack.safe_stop()
        for stack in stacks:
            stack.stop()
    if interrupted:
        say("snake-campaign: stopped; the trials done are in trials.csv: --resume runs the rest",
            err=True)
        code = EXIT_INTERRUPTED
    campaign.finish()
    return code


__all__ = ["EXIT_INTERRUPTED", "main"]
