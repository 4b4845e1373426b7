"""The gait's timing: valve states and setpoints as a function of clock time. No ROS in here.

The pattern itself is the model's (snake_msgs_py.waveform, which the simulator runs too): each
segment's left valve opens for the first half of that segment's own cycle, which lags the
leading segment's by `shift_percent` of the period per segment; the right valve is its
complement (undulation) or its twin (peristaltic). The scheduler adds what a running robot needs:

- **Edges from the clock.** The state at time t is computed from t and the anchor (the start
  time), never by counting ticks, and `next_event_after(t)` gives the exact time of the next
  edge, so a caller can wake up for it: no drift, whatever the caller's timer does.
- **Changes at a period boundary, without short or long pulses.** `request()` schedules new
  settings from the next period boundary (a cycle start of the leading segment, the head in
  forward). At that boundary all three setpoints change together and the leading segment
  switches to the new pattern. Every other segment finishes the cycle it is in, then waits
  with both chambers vented until its own first cycle start under the new settings, and only
  then follows the new pattern; a pause that would be shorter than half of the shorter period
  waits one new cycle more. So no pulse is cut (every valve stays open or vented at least half
  of the shorter period), and no valve is open longer than the old cycle's last half joined to
  the new cycle's first half (so at most the longer period); only a vented pause can be
  longer. Every segment follows the new settings by `transition_end()`, at most one old and
  two new periods after the boundary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property

from snake_msgs_py.command import Command
from snake_msgs_py.contract import PA_PER_MPA
from snake_msgs_py.directions import GAIT_DIRECTIONS
from snake_msgs_py.robot import N_SEGMENTS, VALVE_VENTED
from snake_msgs_py.waveform import MODES, segment_lag_fractions, valve_pattern

#: A time this close (s) before an edge or a switch counts as after it. Times are seconds
#: since some epoch near the start (the node subtracts its own): at 1e6 s a double still
#: resolves 1e-10 s, so 1 µs is far above rounding and far below any valve's response.
_TOL_S = 1e-6

#: The allowed gait period (s) and shift (% of the period): the one place these ranges live
#: (the gait node's parameter checks and descriptors use them).
PERIOD_RANGE_S = (0.2, 60.0)
SHIFT_RANGE_PERCENT = (0.0, 100.0)

#: What a segment waiting for its first cycle under new settings does: both chambers vented.
_VENTED_SEGMENT = (VALVE_VENTED, VALVE_VENTED)


@dataclass(frozen=True)
class GaitSettings:
    """What the gait runs: period (s), shift (% of period), direction, mode, setpoint (Pa)."""

    period_s: float = 2.0
    shift_percent: float = 33.0
    direction: str = "forward"
    mode: str = "undulation"
    pressure_pa: float = 0.55 * PA_PER_MPA

    def __post_init__(self) -> None:
        """The checks of the gait's values; ValueError names the value, its unit and the range."""
        low, high = PERIOD_RANGE_S
        if not (math.isfinite(self.period_s) and low <= self.period_s <= high):
            raise ValueError(f"period = {self.period_s!r} s refused: allowed is {low:g} to "
                             f"{high:g} s")
        low, high = SHIFT_RANGE_PERCENT
        if not (math.isfinite(self.shift_percent) and low <= self.shift_percent <= high):
            raise ValueError(f"shift_percent = {self.shift_percent!r} % refused: allowed is "
                             f"{low:g} to {high:g} %")
        if self.direction not in GAIT_DIRECTIONS:
            raise ValueError(f"direction = {self.direction!r} refused: allowed is "
                             + " or ".join(repr(d) for d in GAIT_DIRECTIONS))
        if self.mode not in MODES:
            raise ValueError(f"mode = {self.mode!r} refused: allowed is "
                             + " or ".join(repr(m) for m in MODES))
        if not (math.isfinite(self.pressure_pa) and self.pressure_pa >= 0.0):
            raise ValueError(f"pressure = {self.pressure_pa!r} Pa refused: allowed is >= 0 Pa")

    def lags(self) -> tuple[float, ...]:
        """Each segment's lag behind the leader, in periods (tail, middle, head), in [0, 1)."""
        return tuple(float(x) % 1.0
                     for x in segment_lag_fractions(self.shift_percent, self.direction))

    def with_(self, **changes: object) -> GaitSettings:
        return replace(self, **changes)  # type: ignore[arg-type]


@dataclass(frozen=True)
class _Regime:
    """A segment following `settings`, its cycles anchored at `anchor`."""

    anchor: float
    settings: GaitSettings
    segment: int

    @cached_property
    def _lag(self) -> float:
        return self.settings.lags()[self.segment]

    def half_index(self, t: float) -> int:
        """Which half cycle of this segment t falls in; even = first half (left open)."""
        x = (t - self.anchor) / self.settings.period_s - self._lag
        return math.floor(2.0 * x + 2.0 * _TOL_S / self.settings.period_s)

    def edge(self, half: int) -> float:
        """Start time of half cycle number `half`."""
        return self.anchor + (self._lag + half / 2.0) * self.settings.period_s

    def valves(self, t: float) -> tuple[int, int]:
        """(left, right) at t, taken from the model's pattern in the middle of t's half cycle."""
        k = self.half_index(t)
        mid = 0.5 * (self.edge(k) + self.edge(k + 1)) - self.anchor
        s = self.settings
        pattern = valve_pattern(mid, s.period_s, s.shift_percent, s.direction, s.mode)
        return pattern[2 * self.segment], pattern[2 * self.segment + 1]

    def first_cycle_start_at_or_after(self, t: float) -> float:
        """The earliest start of one of this segment's cycles (left opens) not before t."""
        x = (t - self.anchor) / self.settings.period_s - self._lag
        return self.edge(2 * math.ceil(x - _TOL_S / self.settings.period_s))


@dataclass(frozen=True)
class _Piece:
    """From `start` on, a segment follows `regime`, or holds `hold` (left, right) if set."""

    start: float
    regime: _Regime
    hold: tuple[int, int] | None = None


class GaitScheduler:
    """Valve states and setpoints of a running gait as a function of time (s, any clock).

    Queries must not go back in time by more than the pieces already passed; the node starts a
    new scheduler if its clock jumps back (a restarted simulation).
    """

    def __init__(self, settings: GaitSettings, start_s: float) -> None:
        self._anchor = start_s
        self._settings = settings
        self._pending_boundary: float | None = None
        self._before_pending: tuple[float, GaitSettings, list[list[_Piece]],
                                    list[tuple[float, float]]] | None = None
        self._pieces: list[list[_Piece]] = [[_Piece(start_s, _Regime(start_s, settings, s))]
                                            for s in range(N_SEGMENTS)]
        #: (from when, setpoint Pa) of every segment at once: setpoints change at boundaries.
        self._setpoints: list[tuple[float, float]] = [(start_s, settings.pressure_pa)]

    @property
    def settings(self) -> GaitSettings:
        """The newest settings (in effect now or from the next boundary)."""
        return self._settings

    @property
    def anchor(self) -> float:
        """Start of the newest settings' cycles: the leading segment opens at anchor + k T."""
        return self._anchor

    def transition_end(self) -> float:
        """When every segment follows the newest settings."""
        return max(p[-1].start for p in self._pieces)

    def request(self, settings: GaitSettings, now: float) -> float:
        """Run `settings` from the next period boundary after `now`; returns that boundary.

        A request that comes before the previous one took effect replaces it; one that comes
        while segments are still switching over waits for the first boundary after they are.
        """
        if self._pending_boundary is not None and now < self._pending_boundary \
                and self._before_pending is not None:
            self._anchor, self._settings, self._pieces, self._setpoints = self._before_pending
        self._before_pending = (self._anchor, self._settings, [list(p) for p in self._pieces],
                                list(self._setpoints))
        period = self._settings.period_s
        t0 = max(now, self.transition_end())
        k = math.ceil((t0 - self._anchor - _TOL_S) / period)
        boundary = self._anchor + k * period
        if boundary <= now + _TOL_S:
            boundary += period
        for seg, pieces in enumerate(self._pieces):
            old = pieces[-1].regime
            new = _Regime(boundary, settings, seg)
            end_old = old.first_cycle_start_at_or_after(max(boundary, pieces[-1].start))
            if len(pieces) > 1 and end_old <= pieces[-1].start + _TOL_S:
                # the newest regime would not run a single cycle: it never starts
                pieces.pop()
            start_new = new.first_cycle_start_at_or_after(end_old)
            shortest_half = 0.5 * min(old.settings.period_s, settings.period_s)
            if _TOL_S < start_new - end_old < shortest_half - _TOL_S:
                # a vented pause this short would be a short pulse: wait one more new cycle
                start_new = new.first_cycle_start_at_or_after(end_old + shortest_half)
            if start_new > end_old + _TOL_S:
                # both chambers vented until the new cycle begins: at end_old the old cycle's
                # open valve has just had its half period, and no pulse gets longer than that
                pieces.append(_Piece(end_old, pieces[-1].regime, hold=_VENTED_SEGMENT))
            pieces.append(_Piece(start_new, new))
        self._setpoints.append((boundary, settings.pressure_pa))
        self._anchor, self._settings = boundary, settings
        self._pending_boundary = boundary
        return boundary

    def _piece(self, seg: int, t: float) -> tuple[_Piece, float]:
        """The piece segment `seg` is in at t, and when the next one starts (inf if none)."""
        pieces = self._pieces[seg]
        while len(pieces) > 1 and pieces[1].start <= t + _TOL_S:
            pieces.pop(0)  # passed for good
        i = 0
        while i + 1 < len(pieces) and pieces[i + 1].start <= t + _TOL_S:
            i += 1
        nxt = pieces[i + 1].start if i + 1 < len(pieces) else math.inf
        return pieces[i], nxt

    def command_at(self, t: float) -> Command:
        """The six valve states and three setpoints (Pa) at time t."""
        valves: list[int] = []
        for seg in range(N_SEGMENTS):
            piece, _ = self._piece(seg, t)
            valves += piece.hold if piece.hold is not None else piece.regime.valves(t)
        pressure, _ = self._setpoint(t)
        return Command(tuple(valves), (pressure,) * N_SEGMENTS)

    def _setpoint(self, t: float) -> tuple[float, float]:
        """Every segment's setpoint (Pa) at t, and when it next changes (inf if not planned)."""
        steps = self._setpoints
        while len(steps) > 1 and steps[1][0] <= t + _TOL_S:
            steps.pop(0)  # passed for good
        i = 0
        while i + 1 < len(steps) and steps[i + 1][0] <= t + _TOL_S:
            i += 1
        return steps[i][1], steps[i + 1][0] if i + 1 < len(steps) else math.inf

    def next_event_after(self, t: float) -> float:
        """The earliest time after t at which some valve or setpoint may change."""
        _, best = self._setpoint(t)
        for seg in range(N_SEGMENTS):
            piece, nxt = self._piece(seg, t)
            edge = nxt
            if piece.hold is None:
                reg = piece.regime
                edge = min(edge, reg.edge(reg.half_index(t) + 1))
            best = min(best, edge)
        if not best > t:  # cannot happen with times of sane size; never return a stuck time
            raise ValueError(f"t = {t!r} s is too large for the scheduler's resolution; "
                             "pass times relative to a recent epoch")
        return best

