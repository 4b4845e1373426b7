"""The stack's executables, by the names `ros2 run snake_control NAME` uses.

Each is imported only when it runs, so starting one node does not import the others. The
console scripts (`snake-gait`, ...) call the functions below; the lib/snake_control launchers
(scripts/ros2run/_shim) exec those console scripts; `python -m snake_control.executables NAME
[args]` runs one from a source tree (the tests do), and bringup and the campaign start their
children through snake_control.stack.child, which ends in `run`.
"""

from __future__ import annotations

import importlib
import sys

#: executable name -> module whose main() runs it
MODULES = {
    "gait": "snake_control.nodes.gait",
    "bridge": "snake_control.nodes.bridge",
    "sim": "snake_control.nodes.sim",
    "bringup": "snake_control.bringup.main",
    "valve_check": "snake_control.nodes.valve_check",
    "campaign": "snake_control.campaign.main",
    "tracker": "snake_control.nodes.tracker",
}


def run(name: str, argv: list[str] | None = None) -> int:
    """Run executable `name` with `argv` (defaults to this process's arguments)."""
    if name not in MODULES:
        print(f"snake_control: unknown executable {name!r}; one of {sorted(MODULES)}",
              file=sys.stderr)
        return 2
    main = importlib.import_module(MODULES[name]).main
    return int(main(argv if argv is not None else sys.argv) or 0)


def gait() -> int:
    return run("gait")


def bridge() -> int:
    return run("bridge")


def sim() -> int:
    return run("sim")


def bringup() -> int:
    return run("bringup")


def valve_check() -> int:
    return run("valve_check")


def campaign() -> int:
    return run("campaign")


def tracker() -> int:
    return run("tracker")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        print(f"usage: python -m snake_control.executables {{{','.join(MODULES)}}} [args]",
              file=sys.stderr)
        sys.exit(2)
    sys.exit(run(sys.argv[1], [sys.argv[0], *sys.argv[2:]]))
