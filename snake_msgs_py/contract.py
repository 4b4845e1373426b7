"""Topic names, actuator order, units and the checks every command passes. No ROS import.

Order of actuators (the same everywhere: topics, simulator, serial protocol, firmware pins):
valve index k = 2*(s-1) + side, segment s = 1 tail, 2 middle, 3 head, side 0 = left, 1 = right.
Regulator index s-1, one per segment. Left is the robot's left looking from tail to head.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from snake_sim.params import N_ACTUATORS
from snake_sim.params import N_JOINTS as N_JOINTS
from snake_sim.params import N_LINKS as N_LINKS
from snake_sim.params import N_SEGMENTS as N_SEGMENTS

N_VALVES = N_ACTUATORS   # one valve per chamber
N_REGULATORS = N_SEGMENTS  # one regulator per segment

SEGMENT_NAMES = ("tail", "middle", "head")
VALVE_NAMES = tuple(f"{seg}_{side}" for seg in SEGMENT_NAMES for side in ("left", "right"))
REGULATOR_NAMES = tuple(f"{seg}_regulator" for seg in SEGMENT_NAMES)
JOINT_NAMES = tuple(f"joint_{j}" for j in range(1, N_JOINTS + 1))
LINK_NAMES = tuple(f"link_{i}" for i in range(1, N_LINKS + 1))

VALVE_VENTED = 0
VALVE_OPEN = 1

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
#: gait -> sim (sim time only): std_msgs/Header whose stamp is when the gait's command changes
#: next (0: not running). The
#: simulation's `lockstep` holds its clock there until the command for that time has arrived.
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

#: Commands older than this are treated as lost: chambers vent, setpoints go to zero
#: (the freshness rule, `command_to_apply`).
COMMAND_TIMEOUT_S = 0.5


class CommandError(ValueError):
    """A command that must not be applied; the message says which value and what is allowed."""


@dataclass(frozen=True)
class Command:
    """Six valve states (0 vented, 1 open) and three gauge pressure setpoints in pascals."""

    valves: tuple[int, ...]
    pressures_pa: tuple[float, ...]

    @staticmethod
    def safe() -> Command:
        """Every valve vented and every setpoint zero: the state after any loss or stop."""
        return Command((VALVE_VENTED,) * N_VALVES, (0.0,) * N_SEGMENTS)

    @property
    def is_safe(self) -> bool:
        return not any(self.valves) and not any(self.pressures_pa)


def command_to_apply(valves: Sequence[int] | None, valves_age_s: float,
                     pressures_pa: Sequence[float] | None, pressures_age_s: float,
                     timeout_s: float = COMMAND_TIMEOUT_S) -> Command:
    """The freshness rule of every actuator back end (simulation and bridge alike).

    The newest valve states and setpoints are applied together only while both are fresh (each
    received at most `timeout_s` ago, ages in the back end's own clock); if either is missing
    or stale, the whole command is the safe state: every valve vented, every setpoint zero.
    """
    if valves is None or pressures_pa is None \
            or not commands_fresh(valves_age_s, pressures_age_s, timeout_s):
        return Command.safe()
    return Command(tuple(valves), tuple(pressures_pa))


def commands_fresh(valves_age_s: float, pressures_age_s: float,
                   timeout_s: float = COMMAND_TIMEOUT_S) -> bool:
    """Whether both halves of the command are fresh (see command_to_apply)."""
    return valves_age_s <= timeout_s and pressures_age_s <= timeout_s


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
    if len(values) != N_SEGMENTS:
        raise CommandError(f"pressure_setpoints has {len(values)} values; exactly {N_SEGMENTS} "
                           f"are allowed, in the order {', '.join(REGULATOR_NAMES)}")
    for name, p in zip(REGULATOR_NAMES, values, strict=True):
        if not isinstance(p, (int, float)) or not math.isfinite(p) or not 0.0 <= p <= max_pa:
            raise CommandError(f"setpoint {name} = {p!r} Pa; allowed: 0 to {max_pa:g} Pa")
    return tuple(float(p) for p in values)
