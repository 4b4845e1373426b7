"""The stack's processes: the actuator node (`sim` or `bridge`) and the gait, as children.

Both start from one parameter file with the arguments forwarded after `--ros-args`; in sim time
both follow the simulation's /clock. The gait never starts by itself (`autostart:=false`, last,
so nothing forwarded overrides it): its caller starts it through `gait/enable`. They are stopped
in reverse order, the gait first, so its safe state goes out while the actuators still listen.
The children themselves are snake_control.stack.processes.Child.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from snake_control.stack.processes import Child

GAIT = "gait"


class StackLauncher:
    """One gait with one simulation (or bridge), in one ROS domain."""

    def __init__(self, *, hardware: bool, params_file: Path, forwarded: Sequence[str] = (),
                 actuator_args: Sequence[str] = (), gait_args: Sequence[str] = (),
                 domain_id: int | None = None) -> None:
        """`forwarded`: what followed `--ros-args` (without the flag), for both nodes after
        their own `actuator_args` / `gait_args`."""
        self.hardware = hardware
        self.actuator = "bridge" if hardware else "sim"
        self.env = dict(os.environ)
        self.env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        if domain_id is not None:
            self.env["ROS_DOMAIN_ID"] = str(domain_id)
        common = ["--ros-args", "--params-file", str(params_file)]
        time_args = [] if hardware else ["-p", "use_sim_time:=true"]
        self._argv = {
            self.actuator: [*common, *time_args, *actuator_args, *forwarded],
            GAIT: [*common, *time_args, *gait_args, *forwarded, "-p", "autostart:=false"],
        }
        self.children: list[Child] = []

    def start(self) -> None:
        """Start the actuator node, then the gait; a child started is stopped by `stop()`
        even if the next one fails to start."""
        for name, argv in self._argv.items():
            self.children.append(Child(name, argv, self.env))

    def describe(self) -> str:
        """`sim (pid N), gait (pid M)`."""
        return ", ".join(f"{c.name} (pid {c.pid})" for c in self.children)

    def check(self) -> None:
        """RuntimeError naming a child that has exited (its code and the end of its stderr)."""
        for child in self.children:
            child.check_alive()

    def stop(self) -> list[tuple[Child, int]]:
        """Stop the children, the gait first; each with its exit code."""
        return [(child, child.stop()) for child in reversed(self.children)]
