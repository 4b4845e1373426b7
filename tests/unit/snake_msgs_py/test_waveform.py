"""The model's gait: phases and the valves' square wave."""

import itertools
import math

import numpy as np
import pytest

from snake_msgs_py.waveform import (
    actuator_phases,
    edge_times,
    segment_lag_fractions,
    valve_pattern,
)

T, P = 2.0, 33.0


def open_fraction_and_first_rise(k: int, direction: str = "forward", mode: str = "undulation"):
    t = np.arange(0, 2 * T, 1e-3)
    s = np.array([valve_pattern(x, T, P, direction, mode)[k] for x in t])
    rises = t[1:][np.diff(s) == 1]
    return s.mean(), rises[0] % T


def test_half_duty_antiphase_and_lags_of_shift_percent():
    lag = P / 100 * T
    expected_rise = {4: 0.0, 2: lag, 0: 2 * lag}  # head leads, each segment lags the one ahead
    for k in range(6):
        duty, rise = open_fraction_and_first_rise(k)
        assert duty == pytest.approx(0.5, abs=1e-3)
        left = k - k % 2
        want = expected_rise[left] + (T / 2 if k % 2 else 0.0)
        assert min(abs(rise - want % T), T - abs(rise - want % T)) < 2e-3
    for t in np.linspace(0, 4, 97):
        s = valve_pattern(t, T, P)
        assert all(s[2 * i] != s[2 * i + 1] for i in range(3))


def test_reverse_swaps_head_and_tail_signals():
    for t in np.linspace(0, 4, 41):
        f, r = valve_pattern(t, T, P), valve_pattern(t, T, P, "reverse")
        assert r[0:2] == f[4:6] and r[4:6] == f[0:2] and r[2:4] == f[2:4]


def test_peristaltic_opens_both_chambers_together():
    for t in np.linspace(0, 4, 41):
        s = valve_pattern(t, T, P, mode="peristaltic")
        assert s[0] == s[1] and s[2] == s[3] and s[4] == s[5]
    assert open_fraction_and_first_rise(5, mode="peristaltic")[0] == pytest.approx(0.5, abs=1e-3)


def test_square_wave_is_the_sign_of_the_tanh_drives_sine():
    psi = actuator_phases(P)
    for t in np.linspace(0.013, 3.9, 50):
        s = valve_pattern(t, T, P)
        for k in range(6):
            assert s[k] == int(math.sin(2 * math.pi * t / T + psi[k]) > 0)


def test_edges_are_where_the_pattern_changes():
    edges = edge_times(0.0, 3.9995, T, P)
    for te in edges:
        assert valve_pattern(te - 1e-6, T, P) != valve_pattern(te + 1e-6, T, P)
    t = np.arange(0, 4, 1e-3)
    changes = sum(valve_pattern(a, T, P) != valve_pattern(b, T, P)
                  for a, b in itertools.pairwise(t))
    assert changes == len(edges)


@pytest.mark.parametrize("bad", [{"direction": "sideways"}, {"mode": "wriggle"}])
def test_bad_direction_or_mode_is_refused(bad):
    with pytest.raises(ValueError, match="allowed"):
        valve_pattern(0.0, T, P, **bad)


def test_a_chain_of_other_length_keeps_the_head_leading():
    """The simulator's chains of 1..N segments: each segment lags the one ahead by the shift;
    one segment in peristalsis fills both chambers for the first half period, vents for the
    second (the paper's section 3.2 pulses)."""
    assert list(segment_lag_fractions(25.0, segments=4)) == [0.75, 0.5, 0.25, 0.0]
    assert list(segment_lag_fractions(25.0, "reverse", segments=4)) == [0.0, 0.25, 0.5, 0.75]
    assert valve_pattern(0.5, 4.0, 33.0, mode="peristaltic", segments=1) == (1, 1)
    assert valve_pattern(2.5, 4.0, 33.0, mode="peristaltic", segments=1) == (0, 0)
    assert list(edge_times(0.0, 8.0, 4.0, 33.0, segments=1)) == [2.0, 4.0, 6.0, 8.0]
