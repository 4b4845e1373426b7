"""The command (valve states and pressure setpoints) and the stack's one freshness rule.

Every actuator back end, the simulation node and the hardware bridge alike, keeps the newest
valve states and setpoints in a `LatestCommand` and applies what it says: the two halves
together only while both are fresh (each received at most `timeout_s` ago on the back end's own
clock: simulated time in the simulation, the serial link's clock in the bridge); if either is
missing or stale, the whole command is the safe state: every valve vented, every setpoint zero.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from snake_msgs_py.robot import N_REGULATORS, N_VALVES, VALVE_VENTED

#: Commands older than this (s) are treated as lost: chambers vent, setpoints go to zero.
COMMAND_TIMEOUT_S = 0.5


@dataclass(frozen=True)
class Command:
    """Six valve states (0 vented, 1 open) and three gauge pressure setpoints in pascals."""

    valves: tuple[int, ...]
    pressures_pa: tuple[float, ...]

    @staticmethod
    def safe() -> Command:
        """Every valve vented and every setpoint zero: the state after any loss or stop."""
        return Command((VALVE_VENTED,) * N_VALVES, (0.0,) * N_REGULATORS)

    @property
    def is_safe(self) -> bool:
        return not any(self.valves) and not any(self.pressures_pa)


class LatestCommand:
    """The newest valve states and setpoints, each with when it arrived on `clock` (s)."""

    def __init__(self, clock: Callable[[], float], timeout_s: float = COMMAND_TIMEOUT_S) -> None:
        self._clock = clock
        self.timeout_s = timeout_s
        self._valves: tuple[int, ...] | None = None
        self._pressures: tuple[float, ...] | None = None
        self._valves_at = -math.inf
        self._pressures_at = -math.inf

    def receive_valves(self, valves: Sequence[int]) -> None:
        """Checked valve states (snake_msgs_py.contract.check_valves) have just arrived."""
        self._valves, self._valves_at = tuple(valves), self._clock()

    def receive_pressures(self, pressures_pa: Sequence[float]) -> None:
        """Checked setpoints (snake_msgs_py.contract.check_pressures) have just arrived."""
        self._pressures, self._pressures_at = tuple(pressures_pa), self._clock()

    def newest(self) -> Command:
        """The newest halves received, fresh or not; a half never received is its safe value."""
        safe = Command.safe()
        return Command(self._valves if self._valves is not None else safe.valves,
                       self._pressures if self._pressures is not None else safe.pressures_pa)

    def older_received_at(self) -> float:
        """When the older half arrived (-inf while either has never arrived)."""
        return min(self._valves_at, self._pressures_at)

    def fresh(self) -> bool:
        """Both halves received, each at most `timeout_s` ago."""
        return self._clock() - self.older_received_at() <= self.timeout_s

    def to_apply(self) -> tuple[Command, float | None]:
        """What to apply now, and for how long (s) it stays right: the newest command while both
        halves are fresh, until the older one is `timeout_s` old; else the safe state, with no
        end. It runs out when the *older* half gets too old, not the newer one."""
        age = self._clock() - self.older_received_at()
        if not age <= self.timeout_s:
            return Command.safe(), None
        return self.newest(), self.timeout_s - age
