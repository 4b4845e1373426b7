"""The serial link streams a command only as long as the stack's freshness rule allows
(snake_msgs_py.command.LatestCommand on the link's own clock, as the bridge wires them): until
the older of its two halves is 0.5 s old."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from snake_control.hardware.serial_link import SAFE_SIGNALS, SAFE_VALVES, LinkConfig, SerialLink
from snake_msgs_py.command import COMMAND_TIMEOUT_S, LatestCommand

VALVES = (1, 0, 0, 1, 1, 0)
PRESSURES = (0.5e6, 0.5e6, 0.5e6)
SIGNALS = (500, 500, 500)  # what the bridge would map PRESSURES to; any valid signals do


class FakeClock:
    """The clock of both the freshness rule and the link: time moves only when the test says."""

    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def _link(clock: FakeClock) -> SerialLink:
    """A link that is never started: set_command/current_command only, on `clock`."""
    return SerialLink(LinkConfig(port="/nonexistent", baud=115200, command_period_s=0.02),
                      clock=clock)


def _push(latest: LatestCommand, link: SerialLink) -> None:
    """What BridgeNode._push does, without the profile's pressure-to-signal map."""
    cmd, valid_for_s = latest.to_apply()
    signals = SIGNALS if not cmd.is_safe else SAFE_SIGNALS
    link.set_command(cmd.valves, signals, valid_for_s=valid_for_s)


def test_the_older_half_decides_when_the_command_expires() -> None:
    clock = FakeClock()
    latest, link = LatestCommand(clock), _link(clock)
    start = clock.t
    latest.receive_valves(VALVES)
    _push(latest, link)
    assert link.current_command() == (SAFE_VALVES, SAFE_SIGNALS)  # no setpoints yet
    clock.t = start + 0.4
    latest.receive_pressures(PRESSURES)  # the newer half; the valves are 0.4 s old
    _push(latest, link)
    assert link.current_command() == (VALVES, SIGNALS)
    clock.t = start + COMMAND_TIMEOUT_S  # the valves exactly 0.5 s old: still fresh
    assert link.current_command() == (VALVES, SIGNALS)
    clock.t = start + COMMAND_TIMEOUT_S + 1e-3
    # the setpoints are only 0.101 s old, but the valves are stale: the safe state (the rule
    # before the fix streamed this command until 0.9 s after the valves arrived)
    assert link.current_command() == (SAFE_VALVES, SAFE_SIGNALS)
    latest.receive_valves(VALVES)  # fresh valves again: both halves fresh, the command is back
    _push(latest, link)
    assert link.current_command() == (VALVES, SIGNALS)
    clock.t += 0.4 - 1e-3  # now the setpoints are the older half: 0.5 s old
    assert link.current_command() == (VALVES, SIGNALS)
    clock.t += 2e-3
    assert link.current_command() == (SAFE_VALVES, SAFE_SIGNALS)


@given(st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0))
@settings(max_examples=200, deadline=None)
def test_the_link_streams_exactly_what_the_freshness_rule_says(
        valves_at: float, pressures_at: float, later: float) -> None:
    """Pushed at the newer half's arrival, then read `later`: the link streams the command
    iff the freshness rule (what the simulation node applies) holds it fresh at that moment."""
    clock = FakeClock()
    base = clock.t
    latest, link = LatestCommand(clock), _link(clock)
    for at, half in sorted([(valves_at, "valves"), (pressures_at, "pressures")]):
        clock.t = base + at
        if half == "valves":
            latest.receive_valves(VALVES)
        else:
            latest.receive_pressures(PRESSURES)
        _push(latest, link)
    clock.t = base + max(valves_at, pressures_at) + later
    v_age, p_age = clock.t - (base + valves_at), clock.t - (base + pressures_at)
    fresh = latest.fresh()
    if math.isclose(max(v_age, p_age), COMMAND_TIMEOUT_S, abs_tol=1e-9):
        return  # on the boundary itself the float rounding of either side decides
    streamed = link.current_command()
    assert streamed == ((VALVES, SIGNALS) if fresh else (SAFE_VALVES, SAFE_SIGNALS)), \
        (valves_at, pressures_at, later)
