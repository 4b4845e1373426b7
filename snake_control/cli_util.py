"""What the command-line programs (bringup, the campaign, valve_check) share. No ROS.

`say` prints a line whole; `split_ros_args` cuts the program's own arguments from what goes to
the nodes; `default_params_file` finds config/bringup.yaml or ends the program that asked,
naming it.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

#: The parameter file every program's nodes read unless given --params-file.
PARAMS_NAME = "bringup.yaml"


def say(text: str, err: bool = False) -> None:
    """Print one line in a single write, so a Ctrl-C cannot split it from its newline."""
    stream = sys.stderr if err else sys.stdout
    stream.write(text + "\n")
    stream.flush()


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """(own arguments, the --ros-args part to forward, including the flag itself)."""
    args = list(argv)
    if "--ros-args" in args:
        i = args.index("--ros-args")
        return args[:i], args[i:]
    return args, []


def default_params_file(program: str) -> Path:
    """config/bringup.yaml, found by snake_control.resources' one rule.

    Found nowhere: one line, starting with `program` (e.g. "snake-campaign"), naming every path
    tried and --params-file, then exit code 2.
    """
    from snake_control.resources import ResourceError, config_file

    try:
        return config_file(PARAMS_NAME, "--params-file FILE")
    except ResourceError as exc:
        say(f"{program}: {exc}", err=True)
        raise SystemExit(2) from None
