"""Topic names, frames, units and the checks every command passes. No ROS import.

The robot's counts, names and order are in snake_msgs_py.robot; the command and its freshness
rule in snake_msgs_py.command.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from snake_msgs_py.robot import (
    N_REGULATORS,
    N_VALVES,
    REGULATOR_NAMES,
    VALVE_NAMES,
    VALVE_OPEN,
    VALVE_VENTED,
)

PA_PER_MPA = 1.0e6

# Topic names are relative, so `-r __ns:=/snake` moves the whole stack.
TOPIC_VALVE_STATES = "valve_states"            # gait -> sim | bridge
TOPIC_PRESSURE_SETPOINTS = "pressure_setpoints"  # gait -> sim | bridge
TOPIC_APPLIED_VALVES = "applied/valve_states"  # sim | bridge -> users
TOPIC_APPLIED_PRESSURES = "applied/pressures"   # sim | bridge -> users
TOPIC_DIAGNOSTICS = "/diagnostics"             # sim | bridge -> users (absolute, ROS convention)
TOPIC_ODOM = "odom"                            # sim -> users
TOPIC_LINK_POSES = "link_poses"                # sim -> users
TOPIC_JOINT_STATES = "joint_states"            # sim -> users
TOPIC_MARKERS = "markers"                      # sim -> users
#: gait -> sim (sim time only): when the gait's command changes next (0: not running) and the
#: command it has just sent (snake_msgs_py.messages.NextEvent). The simulation's `lockstep`
#: holds its clock there until the command for that time has arrived.
TOPIC_GAIT_NEXT_EVENT = "gait/next_event"
#: Answers as data (builtin_interfaces/Time, latched): the time the gait's running pattern is
#: anchored at, published at every start; the simulated time of the simulation's last reset.
TOPIC_GAIT_STARTED_AT = "gait/started_at"      # gait -> callers of gait/enable
TOPIC_SIM_RESET_AT = "sim/reset_at"            # sim -> callers of sim/reset
#: Services: the gait's std_srvs/SetBool (true starts, false stops into the safe state) and
#: the simulation's std_srvs/Trigger (the start state again).
SERVICE_GAIT_ENABLE = "gait/enable"
SERVICE_SIM_RESET = "sim/reset"

FRAME_ODOM = "odom"        # world-fixed, the robot starts with its tail centroid at the origin
FRAME_BASE = "base_link"   # at the centre of mass, x along the mean body axis (tail to head)


class CommandError(ValueError):
    """A command that must not be applied; the message says which value and what is allowed."""


def check_valves(values: Sequence[int]) -> tuple[int, ...]:
    """Return the six valve states, or raise CommandError naming what is wrong."""
    if len(values) != N_VALVES:
        raise CommandError(f"valve_states has {len(values)} values; exactly {N_VALVES} "
                           f"are allowed, in the order {', '.join(VALVE_NAMES)}")
    for name, v in zip(VALVE_NAMES, values, strict=True):
        if v not in (VALVE_VENTED, VALVE_OPEN):
            raise CommandError(f"valve {name} = {v!r}; allowed: 0 (vented) or 1 (open)")
    return tuple(int(v) for v in values)


def check_pressures(values: Sequence[float], max_pa: float) -> tuple[float, ...]:
    """Return the three setpoints in pascals, or raise CommandError naming what is wrong."""
    if len(values) != N_REGULATORS:
        raise CommandError(f"pressure_setpoints has {len(values)} values; exactly {N_REGULATORS} "
                           f"are allowed, in the order {', '.join(REGULATOR_NAMES)}")
    for name, p in zip(REGULATOR_NAMES, values, strict=True):
        if not isinstance(p, (int, float)) or not math.isfinite(p) or not 0.0 <= p <= max_pa:
            raise CommandError(f"setpoint {name} = {p!r} Pa; allowed: 0 to {max_pa:g} Pa")
    return tuple(float(p) for p in values)
