"""The simulation's lockstep clock: it holds simulated time at the gait's next edge until the
gait's command for that edge has arrived. Plain Python: snake_control.nodes.sim feeds it what it
receives and asks it how far the simulation may step.

Why: the gait's commands reach the simulation one wall latency late, and at a high real-time
factor that is a large and uneven delay in simulated time. The gait announces on
`gait/next_event` the time of its next edge and the command it has just sent. The clock:

- stops at the announced edge plus AFTER_S (so the gait's timer, set to the nanosecond on its
  own clock, has certainly fired there), going from before the edge straight to that hold: a
  /clock at the edge's own time, short of the hold, would let the gait answer while the clock
  still runs, and the clock would run past the edge before the edge's command arrived (the
  first fault found: the clock stopping a tick short of the hold);
- releases the hold once the gait has announced a later edge AND the command that announcement
  says was sent is the newest received, compared by content, not by arrival order: the
  announcement, the valve states and the setpoints are three topics, and older repeats of the
  last command may still be queued behind the announcement (the second fault found: release on
  the announcement while the edge's command was still queued);
- after a reset waits at the reset's time for the gait to start (an announcement with an edge);
  a second reset at that same time (the clock has not moved: a client's request sent again,
  as `ThreadedNode.call` does after 2 s without an answer) keeps a start announced in between,
  which would otherwise be forgotten and the clock held until `timeout_wall_s` (the fault
  found: a resent reset landing after the gait's start);
- never runs more than half the watchdog's timeout ahead of the gait's last command, so a gait
  slowed down by a loaded machine slows the clock down instead of tripping the watchdog;
- gives up waiting after `timeout_wall_s` wall seconds (the gait is gone): the clock runs on
  and the watchdog vents as usual. Each give-up is reported through `warn`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from snake_msgs_py.command import Command, LatestCommand

#: The clock stops this long after the gait's announced edge (simulated s).
AFTER_S = 1e-6
#: Simulated times this close are the same time.
EPS_S = 1e-9


class LockstepClock:
    """Where the simulated clock may go, from the gait's announcements and commands."""

    def __init__(self, timeout_wall_s: float, command: LatestCommand,
                 warn: Callable[[str], None] = lambda text: None) -> None:
        """`command`: the node's newest received command (on the simulated clock), which the
        clock compares with the gait's announcements."""
        self.timeout_wall_s = timeout_wall_s
        self.command = command
        self.command_timeout_s = command.timeout_s
        self.warn = warn
        self.hold = math.inf         # the clock may not pass this (the announced edge + AFTER_S)
        self.pending = math.inf      # the newest announced edge + AFTER_S
        self.at_hold = False         # the clock stands at `hold`, waiting for the gait
        self.wait_for_start = False  # after a reset: until the gait announces its first edge
        self.hold_wall = 0.0         # wall time the clock arrived at the hold
        self.announced = Command.safe()  # what the gait says it sent for the held edge
        self.stale_since: float | None = None  # wall time the clock began waiting for a repeat
        self.stale_given_up = False
        self.reset_at = math.nan     # the simulated time of the last reset

    # --- fed by the node ------------------------------------------------------------------

    def valves_received(self) -> None:
        """The gait's valve states came (into `command`): it is alive, the limit holds again."""
        self.stale_given_up = False

    def announced_edge(self, next_edge_s: float, sent: Command) -> None:
        """gait/next_event: its next edge (inf when stopped) and the command it just sent."""
        self.announced = sent
        self.pending = next_edge_s + AFTER_S
        if not self.at_hold:
            self.hold = self.pending

    def arrive(self, t: float, wall: float) -> None:
        """The clock stands at `t` now and waits there for the gait."""
        self.hold, self.at_hold, self.hold_wall = t, True, wall

    def reset(self, t: float, wall: float) -> None:
        """The simulation was reset at `t`: wait there until the gait starts. Again at the last
        reset's time, the gait's announcements since that reset stand (the same reset twice)."""
        if t != self.reset_at:
            self.pending = math.inf
        self.arrive(t, wall)
        self.wait_for_start, self.reset_at = True, t

    # --- asked by the node ----------------------------------------------------------------

    def fresh_limit(self) -> float:
        """How far the clock may run: half the watchdog's timeout past the older half of the
        gait's last command (no limit before the first command or after a give-up)."""
        older = self.command.older_received_at()
        if not math.isfinite(older) or self.stale_given_up:
            return math.inf
        return older + 0.5 * self.command_timeout_s

    def answered(self, t: float) -> bool:
        """At the hold: the gait has announced a later edge and the command it says it sent
        for this one is the newest received (after a reset: the gait has started)."""
        return (self.pending > t + EPS_S
                and self.command.newest() == self.announced
                and not (self.wait_for_start and math.isinf(self.pending)))

    def held(self, t: float, step_s: float, wall: float) -> bool:
        """Whether the clock, at simulated `t`, must wait now; releases it once the gait has
        answered, or after `timeout_wall_s` of waiting."""
        if not self.at_hold:
            if t + step_s <= self.fresh_limit() + EPS_S:  # room for a step
                self.stale_since = None
                return False
            if self.stale_since is None:
                self.stale_since = wall
            if wall - self.stale_since <= self.timeout_wall_s:
                return True
            self.warn(f"lockstep: no command from the gait since t = "
                      f"{t - 0.5 * self.command_timeout_s:.3f} s for {self.timeout_wall_s:g} s; "
                      "the clock runs on")
            self.stale_given_up, self.stale_since = True, None
            return False
        if self.answered(t):
            self.hold, self.at_hold, self.wait_for_start = self.pending, False, False
            return False
        if wall - self.hold_wall > self.timeout_wall_s:
            self.warn(f"lockstep: no command from the gait for t = {t:.6f} s within "
                      f"{self.timeout_wall_s:g} s; the clock runs on")
            self.hold = self.pending = math.inf
            self.at_hold = self.wait_for_start = False
            return False
        return True

    def span(self, t: float, steps: int, step_s: float) -> float:
        """How far to advance from `t` in this tick, given `steps` whole steps wanted: whole
        steps up to the freshness limit (the clock stays on the edges' grid, as the offline
        run's steps do), and exactly up to the hold, straight to it from within 2 AFTER_S."""
        limit = self.fresh_limit()
        if math.isfinite(limit):
            steps = min(steps, math.floor((limit - t) / step_s + EPS_S))
        span = min(steps * step_s, self.hold - t)
        if self.hold - (t + span) <= 2 * AFTER_S:
            span = self.hold - t
        return span

    def reached_hold(self, t: float) -> bool:
        """Whether the clock, now at `t`, has come to the hold (then `arrive` there)."""
        return t >= self.hold - EPS_S
