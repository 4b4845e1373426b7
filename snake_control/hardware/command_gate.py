"""The freshness rule on the bridge's side of the serial link. No ROS in here.

The stack's one rule (snake_msgs_py.contract.command_to_apply): valve states and setpoints are
applied together only while both were received within the timeout. The bridge hands the link a
command together with how long it may be streamed (`SerialLink.set_command(valid_for_s=...)`);
that time runs out when the *older* half gets too old, not the newer one. Receive times are read
from the same clock the link expires commands on (its clock hook), so the two cannot disagree.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from snake_msgs_py.contract import COMMAND_TIMEOUT_S, Command, command_to_apply


class CommandGate:
    """The newest valve states and setpoints, each with when it arrived on `clock`."""

    def __init__(self, clock: Callable[[], float], timeout_s: float = COMMAND_TIMEOUT_S) -> None:
        self._clock = clock
        self.timeout_s = timeout_s
        self._valves: tuple[tuple[int, ...], float] | None = None
        self._pressures: tuple[tuple[float, ...], float] | None = None

    def valves(self, valves: Sequence[int]) -> None:
        self._valves = (tuple(valves), self._clock())

    def pressures(self, pressures_pa: Sequence[float]) -> None:
        self._pressures = (tuple(pressures_pa), self._clock())

    def command(self) -> tuple[Command, float | None]:
        """What to stream now and for how long (s): the newest command while both halves are
        fresh, until the older one is `timeout_s` old; else the safe state, with no end."""
        now = self._clock()
        v_age = now - self._valves[1] if self._valves else math.inf
        p_age = now - self._pressures[1] if self._pressures else math.inf
        cmd = command_to_apply(self._valves[0] if self._valves else None, v_age,
                               self._pressures[0] if self._pressures else None, p_age,
                               self.timeout_s)
        if cmd.is_safe:
            return cmd, None
        return cmd, self.timeout_s - max(v_age, p_age)
