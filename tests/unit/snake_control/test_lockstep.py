"""The lockstep clock (snake_control.sim.lockstep) fed scripted message orders, without ROS.

Each test drives the clock as the simulation node does: ticks ask `held`, then `span` for the
steps the wall clock wants, advance, and `arrive` once `reached_hold`. The gait's messages
(announcement, valve states, setpoints) are fed in the orders that DDS may deliver them.
"""

from __future__ import annotations

import math

import pytest

from snake_control.sim.lockstep import AFTER_S, LockstepClock
from snake_msgs_py.command import Command, LatestCommand

STEP_S = 0.005
TIMEOUT_WALL_S = 5.0
COMMAND_TIMEOUT_S = 0.5
A = Command((1, 0, 0, 1, 0, 0), (5e5, 5e5, 5e5))
B = Command((0, 1, 1, 0, 0, 0), (4e5, 4e5, 4e5))


class Sim:
    """The node's side of the loop: a simulated time, the wall clock, /clock messages."""

    def __init__(self) -> None:
        self.warnings: list[str] = []
        self.t = 0.0
        self.command = LatestCommand(lambda: self.t, COMMAND_TIMEOUT_S)
        self.clock = LockstepClock(TIMEOUT_WALL_S, self.command, self.warnings.append)
        self.wall = 0.0
        self.published: list[float] = []  # every /clock the gait could have acted on

    def valves(self, valves: tuple[int, ...]) -> None:
        self.command.receive_valves(valves)
        self.clock.valves_received()

    def pressures(self, pressures_pa: tuple[float, ...]) -> None:
        self.command.receive_pressures(pressures_pa)

    def send(self, cmd: Command) -> None:
        """The gait's command arrives whole (valves, then setpoints)."""
        self.valves(cmd.valves)
        self.pressures(cmd.pressures_pa)

    def tick(self, steps: int = 1) -> bool:
        """One tick of `steps` wanted steps; whether the clock moved."""
        self.wall += 0.001
        if self.clock.held(self.t, STEP_S, self.wall):
            return False
        span = self.clock.span(self.t, steps, STEP_S)
        moved = span > 0.0
        if moved:
            self.t += span
        if self.clock.reached_hold(self.t):
            self.clock.arrive(self.t, self.wall)
        self.published.append(self.t)
        return moved

    def run_until_held(self, steps: int = 1, limit: int = 1000) -> None:
        for _ in range(limit):
            if not self.tick(steps):
                return
        raise AssertionError(f"the clock never held; at t = {self.t}")


def started(edge_s: float = 0.02) -> Sim:
    """A reset at t = 0, then the gait's start: command A sent, next edge at `edge_s`."""
    sim = Sim()
    sim.clock.reset(0.0, sim.wall)
    assert not sim.tick(), "a reset holds the clock until the gait starts"
    sim.send(A)
    assert not sim.tick(), "a command alone does not start the clock: the announcement does"
    sim.clock.announced_edge(edge_s, A)
    return sim


def test_a_reset_holds_the_clock_until_the_gait_announces_its_start() -> None:
    sim = started()
    assert sim.tick()
    assert sim.t == pytest.approx(STEP_S)


def test_a_reset_sent_again_after_the_gait_started_keeps_the_start() -> None:
    sim = Sim()
    sim.clock.reset(0.0, sim.wall)
    assert not sim.tick()
    sim.clock.announced_edge(0.02, A)  # the gait started; its command A is still on its way
    sim.clock.reset(0.0, sim.wall)  # the same request again (its node refuses it once A is in)
    sim.send(A)
    assert sim.tick(), "the repeated reset forgot the gait's start: the clock still holds"
    assert not sim.warnings


def test_a_reset_at_a_later_time_waits_for_a_new_start() -> None:
    sim = started()
    sim.run_until_held()  # at the first edge
    sim.clock.announced_edge(math.inf, Command.safe())  # the gait stopped
    sim.send(Command.safe())
    sim.tick()
    sim.clock.reset(sim.t, sim.wall)
    assert not sim.tick(), "a reset at a new time must wait for the gait's next start"


def test_the_clock_stops_at_the_announced_edge_not_a_tick_short_of_it() -> None:
    """The first fault: steps of 5 ms toward an edge at 20 ms (hold 20 ms + 1 µs) must not
    stop, nor publish /clock, at 20 ms itself: there the gait would answer while the clock
    still runs. From within 2 µs the clock goes straight to the hold."""
    sim = started(0.02)
    sim.run_until_held(steps=1)
    assert sim.t == pytest.approx(0.02 + AFTER_S, abs=1e-12)
    assert not any(abs(t - 0.02) < 1e-9 for t in sim.published), sim.published
    assert sim.clock.at_hold


def test_a_tick_of_many_steps_stops_exactly_at_the_hold() -> None:
    sim = started(0.0123)
    sim.tick(steps=100)
    assert sim.t == pytest.approx(0.0123 + AFTER_S, abs=1e-12)
    assert sim.clock.at_hold and not sim.tick(steps=100)


def test_release_waits_for_the_announced_command_not_only_the_announcement() -> None:
    """The second fault: at the hold the gait's announcement of the next edge arrives before
    the edge's command (three topics; an older repeat of A still queued): no release until the
    newest valve states AND setpoints are what the announcement says was sent."""
    sim = started(0.02)
    sim.run_until_held()
    held_at = sim.t
    sim.clock.announced_edge(0.04, B)     # the announcement first
    assert not sim.tick(), "released on the announcement alone"
    sim.send(A)                           # an older repeat of A, still queued
    assert not sim.tick(), "released on a repeat of the old command"
    sim.valves(B.valves)
    assert not sim.tick(), "released with the new valves but the old setpoints"
    sim.pressures(B.pressures_pa)
    assert sim.tick(), "the edge's command is in: the clock runs on"
    assert sim.t > held_at
    sim.run_until_held()
    assert sim.t == pytest.approx(0.04 + AFTER_S, abs=1e-12)


def test_command_before_announcement_releases_once_both_are_in() -> None:
    sim = started(0.02)
    sim.run_until_held()
    sim.send(B)
    assert not sim.tick(), "the command alone: the next edge is not known yet"
    sim.clock.announced_edge(0.04, B)
    assert sim.tick()


def test_a_stop_announced_lets_the_clock_run_free() -> None:
    sim = started(0.02)
    sim.run_until_held()
    sim.send(Command.safe())
    sim.clock.announced_edge(math.inf, Command.safe())  # stopped: no next edge
    assert sim.tick()
    assert math.isinf(sim.clock.hold)


def test_a_gait_gone_at_the_hold_is_given_up_after_the_wall_timeout() -> None:
    sim = started(0.02)
    sim.run_until_held()
    sim.wall += TIMEOUT_WALL_S - 0.01
    assert not sim.tick() and not sim.warnings
    sim.wall += 0.02
    assert sim.tick()  # given up: the clock runs on
    assert len(sim.warnings) == 1 and "runs on" in sim.warnings[0], sim.warnings


def test_the_clock_stays_within_half_the_watchdog_of_the_last_command() -> None:
    """A gait slowed down by a loaded machine: no command since t = 0, so the clock waits at
    t = 0.25 s (half the watchdog's 0.5 s), on the steps' grid; a repeat lets it go on."""
    sim = Sim()
    sim.send(A)
    sim.clock.announced_edge(10.0, A)  # the next edge is far: only freshness limits
    sim.run_until_held(steps=7)
    assert sim.t == pytest.approx(0.25, abs=1e-9)
    assert not sim.tick()
    sim.send(A)
    assert sim.tick()


def test_a_silent_gait_stops_limiting_the_clock_after_the_wall_timeout() -> None:
    sim = Sim()
    sim.send(A)
    sim.clock.announced_edge(10.0, A)
    sim.run_until_held()
    sim.wall += TIMEOUT_WALL_S + 1
    assert sim.tick() and math.isinf(sim.clock.fresh_limit())
    assert "no command from the gait since" in sim.warnings[0], sim.warnings
    sim.send(A)  # the gait is back: the limit holds again
    assert math.isfinite(sim.clock.fresh_limit())
