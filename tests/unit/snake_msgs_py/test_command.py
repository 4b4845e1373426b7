"""The command and the stack's one freshness rule (snake_msgs_py.command.LatestCommand), which
the simulation node and the hardware bridge both apply."""

from __future__ import annotations

import math

from snake_msgs_py.command import COMMAND_TIMEOUT_S, Command, LatestCommand

VALVES = (1, 0, 1, 0, 1, 0)
PRESSURES = (2e5, 3e5, 4e5)


class FakeClock:
    """Time moves only when the test says."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_the_safe_state_vents_every_valve_and_zeroes_every_setpoint() -> None:
    safe = Command.safe()
    assert safe.valves == (0,) * 6 and safe.pressures_pa == (0.0,) * 3 and safe.is_safe
    assert not Command(VALVES, (0.0,) * 3).is_safe
    assert not Command((0,) * 6, (0.0, 1.0, 0.0)).is_safe


def test_nothing_is_applied_until_both_halves_have_arrived() -> None:
    clock = FakeClock()
    latest = LatestCommand(clock)
    assert not latest.fresh() and latest.to_apply() == (Command.safe(), None)
    assert latest.older_received_at() == -math.inf
    latest.receive_valves(VALVES)
    assert not latest.fresh() and latest.to_apply() == (Command.safe(), None)
    # the half never received reads as its safe value
    assert latest.newest() == Command(VALVES, (0.0,) * 3)
    clock.t += 0.1
    latest.receive_pressures(PRESSURES)
    assert latest.fresh()
    cmd, valid_for_s = latest.to_apply()
    assert cmd == Command(VALVES, PRESSURES)
    assert valid_for_s is not None and math.isclose(valid_for_s, COMMAND_TIMEOUT_S - 0.1)


def test_the_older_half_decides_when_the_command_goes_stale() -> None:
    clock = FakeClock()
    latest = LatestCommand(clock)
    start = clock.t
    latest.receive_valves(VALVES)
    clock.t = start + 0.4
    latest.receive_pressures(PRESSURES)  # the newer half; the valves are 0.4 s old
    assert latest.older_received_at() == start
    clock.t = start + COMMAND_TIMEOUT_S  # the valves exactly 0.5 s old: still fresh
    assert latest.to_apply() == (Command(VALVES, PRESSURES), 0.0)
    clock.t = start + COMMAND_TIMEOUT_S + 1e-3  # setpoints 0.101 s old, valves stale
    assert not latest.fresh() and latest.to_apply() == (Command.safe(), None)
    # the newest halves are still known (the simulation's reset and lockstep read them)
    assert latest.newest() == Command(VALVES, PRESSURES)
    latest.receive_valves((0, 1, 0, 1, 0, 1))  # fresh valves: now the setpoints are older
    assert latest.to_apply()[0] == Command((0, 1, 0, 1, 0, 1), PRESSURES)
    clock.t = start + 0.4 + COMMAND_TIMEOUT_S + 1e-3
    assert latest.to_apply() == (Command.safe(), None)


def test_a_fresh_safe_command_is_fresh_and_safe() -> None:
    """A stop the gait sends (everything vented) is a fresh command, not a lost one."""
    clock = FakeClock()
    latest = LatestCommand(clock)
    latest.receive_valves((0,) * 6)
    latest.receive_pressures((0.0,) * 3)
    assert latest.fresh() and latest.newest().is_safe
    cmd, valid_for_s = latest.to_apply()
    assert cmd.is_safe and valid_for_s == COMMAND_TIMEOUT_S


def test_the_timeout_is_the_back_ends() -> None:
    clock = FakeClock()
    latest = LatestCommand(clock, timeout_s=0.1)
    latest.receive_valves(VALVES)
    latest.receive_pressures(PRESSURES)
    clock.t += 0.05
    assert latest.fresh()
    clock.t += 0.15
    assert not latest.fresh()  # stale after 0.1 s, though fresh under the default 0.5 s
