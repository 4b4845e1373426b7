"""The gait scheduler without ROS: the pattern, its edges, and switching at period boundaries."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from snake_control.gait.scheduler import GaitScheduler, GaitSettings
from snake_msgs_py.command import Command
from snake_msgs_py.waveform import valve_pattern

periods = st.floats(0.2, 5.0)
#: Shifts to a hundredth of a percent (the gait node's parameter is a whole percent): the
#: scheduler resolves times to 1 us, and two segments' edges closer than that (a shift of
#: 6e-5 % of 1 s, which hypothesis once drew) are one edge to it.
shifts = st.floats(0.0, 100.0).map(lambda x: round(x, 2))
directions = st.sampled_from(["forward", "reverse"])
modes = st.sampled_from(["undulation", "peristaltic"])
gait_settings = st.builds(GaitSettings, period_s=periods, shift_percent=shifts,
                          direction=directions, mode=modes,
                          pressure_pa=st.floats(1e4, 6.5e5))


def _states(sched: GaitScheduler, t0: float, t1: float) -> list[tuple[float, tuple[int, ...]]]:
    """(time, valves) at t0 and after every event up to t1, from the scheduler's own events."""
    out = [(t0, sched.command_at(t0).valves)]
    t = t0
    while True:
        t = sched.next_event_after(t)
        if t > t1:
            return out
        out.append((t, sched.command_at(t).valves))


def _pulses(states: list[tuple[float, tuple[int, ...]]], valve: int) -> list[float]:
    """Lengths of the completed intervals between changes of one valve (both levels)."""
    changes = [t for (_, prev), (t, v) in itertools.pairwise(states) if v[valve] != prev[valve]]
    return list(np.diff(changes))


def _expected_valves(s: GaitSettings, t: float) -> tuple[int, ...]:
    """The pattern as model.md states it, written out here (not through snake_msgs_py.waveform): a
    segment's left valve is open while sin(2 pi (t / T - lag)) > 0; the head leads, each
    segment behind it lags `shift` more (reverse: the tail leads); the right valve is the left's
    complement (undulation) or twin (peristaltic)."""
    lag = s.shift_percent / 100.0
    lags = [2 * lag, lag, 0.0] if s.direction == "forward" else [0.0, lag, 2 * lag]
    out: list[int] = []
    for seg_lag in lags:  # tail, middle, head
        left = int(math.sin(2 * math.pi * (t / s.period_s - seg_lag)) > 0)
        out += [left, left if s.mode == "peristaltic" else 1 - left]
    return tuple(out)


@given(gait_settings, st.floats(-100.0, 1e5))
@settings(max_examples=60, deadline=None)
def test_steady_pattern_is_the_models(s: GaitSettings, start: float) -> None:
    sched = GaitScheduler(s, start)
    for t in np.linspace(start, start + 3 * s.period_s, 97):
        # away from edges the scheduler, the model's pattern and model.md's formula agree
        phase = (t - start) / s.period_s
        lags = np.array(s.lags())
        dist = np.abs(((phase - lags) * 2 + 0.5) % 1.0 - 0.5).min()
        if dist > 1e-6:
            got = sched.command_at(t).valves
            assert got == _expected_valves(s, t - start), (t - start, got)
            assert got == valve_pattern(t - start, s.period_s, s.shift_percent, s.direction,
                                        s.mode)


@given(gait_settings)
@settings(max_examples=40, deadline=None)
def test_events_are_exactly_the_edges(s: GaitSettings) -> None:
    sched = GaitScheduler(s, 0.0)
    probe = GaitScheduler(s, 0.0)
    states = _states(sched, 0.0, 4 * s.period_s)
    for (t, v), (t_next, _) in itertools.pairwise(states):
        # nothing changes strictly between two events
        for u in np.linspace(t, t_next, 7)[1:-1]:
            assert probe.command_at(float(u)).valves == v
    for k in range(6):
        pulses = _pulses(states, k)
        # 50 % duty: every completed pulse and gap is half a period
        assert pulses and np.allclose(pulses, s.period_s / 2, atol=1e-9)


def test_antiphase_lags_and_direction() -> None:
    s = GaitSettings(period_s=2.0, shift_percent=25.0)
    sched = GaitScheduler(s, 0.0)
    states = _states(sched, 0.0, 6.0)
    opens = {k: [t for (_, p), (t, v) in itertools.pairwise(states) if v[k] and not p[k]]
             for k in range(6)}
    # head (valves 4, 5) leads; middle lags by 25 % of 2 s, tail by 50 %
    assert opens[4][0] == pytest.approx(2.0)
    assert opens[2][0] == pytest.approx(0.5)
    assert opens[0][0] == pytest.approx(1.0)
    for t, v in states:
        assert all(v[2 * s_] != v[2 * s_ + 1] for s_ in range(3)), t  # antiphase
    rev = GaitScheduler(s.with_(direction="reverse"), 0.0)
    for t in np.arange(0.01, 6.0, 0.1):
        f, r = sched.command_at(t).valves, rev.command_at(t).valves
        assert r[0:2] == f[4:6] and r[4:6] == f[0:2] and r[2:4] == f[2:4]  # head <-> tail


def test_peristaltic_moves_both_chambers_together() -> None:
    sched = GaitScheduler(GaitSettings(mode="peristaltic"), 0.0)
    for t in np.arange(0.0, 6.0, 0.05):
        v = sched.command_at(t).valves
        assert v[0::2] == v[1::2]
    assert any(any(sched.command_at(t).valves) for t in np.arange(0, 2, 0.1))


def test_setpoints_are_the_pressure_in_pascals() -> None:
    sched = GaitScheduler(GaitSettings(pressure_pa=0.55e6), 0.0)
    for t in np.arange(0.0, 4.0, 0.05):  # whatever the valves do
        assert sched.command_at(t).pressures_pa == (0.55e6,) * 3, t
    assert Command.safe() == Command((0,) * 6, (0.0,) * 3)
    assert not Command((0,) * 6, (0.55e6,) * 3).is_safe


def test_no_drift_far_from_the_start() -> None:
    s = GaitSettings(period_s=2.0, shift_percent=33.0)
    sched = GaitScheduler(s, 0.0)
    t = 1e6  # 11.6 days of running: a multiple of the period, the head's left opens
    assert sched.next_event_after(t - 1e-3) == pytest.approx(t, abs=1e-8)
    # 11.6 days in, a microsecond is still resolved
    assert sched.command_at(t).valves[4:6] == (1, 0)
    assert sched.command_at(t - 1e-5).valves[4:6] == (0, 1)


def test_change_takes_effect_at_the_next_boundary() -> None:
    old = GaitSettings(period_s=2.0, shift_percent=33.0, pressure_pa=5e5)
    new = old.with_(period_s=1.0, pressure_pa=6e5)
    sched = GaitScheduler(old, 0.0)
    reference = GaitScheduler(old, 0.0)
    boundary = sched.request(new, now=3.1)
    assert boundary == pytest.approx(4.0)
    for t in np.arange(3.1, 4.0, 0.01):  # nothing changes before the boundary
        assert sched.command_at(t) == reference.command_at(t)
    end = sched.transition_end()
    assert boundary <= end <= boundary + old.period_s + 2 * new.period_s
    steady = GaitScheduler(new, boundary)
    for t in np.arange(end, end + 3.0, 0.013):  # afterwards: the new pattern from the boundary
        assert sched.command_at(t) == steady.command_at(t)
    # the head leads: it switches at the boundary itself, and every setpoint with it
    assert sched.command_at(boundary).valves[4:6] == (1, 0)
    assert sched.command_at(boundary).pressures_pa == (6e5,) * 3


def test_a_direction_change_never_holds_a_valve_open_past_its_half_period() -> None:
    """The case measured on the node: 2 s, 33 %, forward -> reverse. The head waits 1.32 s
    for its new cycle (it lags most in reverse); it waits vented, not with a valve open."""
    old = GaitSettings(period_s=2.0, shift_percent=33.0)
    sched = GaitScheduler(old, 0.0)
    boundary = sched.request(old.with_(direction="reverse"), now=2.5)
    assert boundary == pytest.approx(4.0)
    states = _states(sched, 2.5, sched.transition_end() + 4.0)
    for k in range(6):
        opened = None
        for t, v in states:
            if v[k] and opened is None:
                opened = t
            elif not v[k] and opened is not None:
                assert t - opened <= 1.0 + 1e-9, (k, opened, t)
                opened = None
    # the head (valves 4, 5) is vented from the boundary until its reverse cycle starts
    head = [(t, v[4:6]) for t, v in states if boundary - 1e-9 <= t <= boundary + 1.32 + 1e-9]
    assert head[0][0] == pytest.approx(boundary) and head[-1][0] == pytest.approx(5.32), head
    assert all(v == (0, 0) for _, v in head[:-1]) and head[-1][1] == (1, 0), head


def test_a_second_request_before_the_boundary_replaces_the_first() -> None:
    old = GaitSettings()
    sched = GaitScheduler(old, 0.0)
    sched.request(old.with_(period_s=1.0), now=0.5)
    b = sched.request(old.with_(period_s=3.0), now=1.0)
    assert b == pytest.approx(2.0)
    assert sched.settings.period_s == 3.0
    steady = GaitScheduler(old.with_(period_s=3.0), 2.0)
    end = sched.transition_end()
    for t in np.arange(end, end + 6.0, 0.05):
        assert sched.command_at(t) == steady.command_at(t)


@given(gait_settings, st.lists(st.tuples(gait_settings, st.floats(0.0, 3.0)), min_size=1,
                               max_size=4))
@settings(max_examples=150, deadline=None)
def test_no_short_pulse_across_any_changes(first: GaitSettings,
                                           changes: list[tuple[GaitSettings, float]]) -> None:
    sched = GaitScheduler(first, 0.0)
    now = 0.0
    shortest = first.period_s
    states: list[tuple[float, tuple[int, ...]]] = []
    for s, wait in changes:
        upto = now + wait
        states += _states(sched, now, upto)
        now = upto
        sched.request(s, now)
        shortest = min(shortest, s.period_s)
    states += _states(sched, now, sched.transition_end() + 2 * sched.settings.period_s)
    states.sort(key=lambda x: x[0])
    longest = max([first.period_s] + [s.period_s for s, _ in changes])
    for k in range(6):
        for pulse in _pulses(states, k):
            # pulses that span the start are complete only from the first change on
            assert pulse >= shortest / 2 - 1e-6, (k, pulse, shortest)
        changes_k = [t for (_, p), (t, v) in itertools.pairwise(states) if v[k] != p[k]]
        for (t_open, t_close) in itertools.pairwise(changes_k):
            if sched_open_at(states, k, t_open):
                # at most an old last half joined to a new first half (undulation ->
                # peristaltic keeps the right valve open across the switch)
                assert t_close - t_open <= longest + 1e-6, (k, t_open, t_close, longest)


def sched_open_at(states: list[tuple[float, tuple[int, ...]]], k: int, t: float) -> bool:
    """Whether valve k is open from time t on, in the recorded states."""
    return bool([v for u, v in states if u <= t][-1][k])


def test_settings_are_validated() -> None:
    with pytest.raises(ValueError, match="period = 0"):
        GaitSettings(period_s=0.0)
    with pytest.raises(ValueError, match="direction = 'sideways'"):
        GaitSettings(direction="sideways")
    with pytest.raises(ValueError, match="mode"):
        GaitSettings(mode="gallop")
    with pytest.raises(ValueError, match="shift_percent"):
        GaitSettings(shift_percent=math.nan)
