"""snake_control.hardware.pressure_monitor: when a measured pressure is a fault, and when not."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from snake_control.hardware.pressure_monitor import (
    ABS_TOLERANCE_PA,
    PressureFault,
    PressureMonitor,
    tolerance_pa,
)

MPA = 1e6
SETTLE = 0.5
DT = 0.02  # the firmware's STATUS period


def run_lag(monitor: PressureMonitor, setpoints, t0: float, t1: float, start, tau: float,
            supply_lost_at: float = math.inf):
    """Feed a first-order regulator (time constant tau) from `start` towards `setpoints`.

    Returns [(t, faults)] at every status."""
    p = list(start)
    out = []
    t = t0
    while t < t1:
        for i, sp in enumerate(setpoints):
            target = 0.0 if t >= supply_lost_at else sp
            p[i] += (target - p[i]) * (1 - math.exp(-DT / tau))
        out.append((t, monitor.update(t, setpoints, p)))
        t += DT
    return out


def test_tolerance_is_ten_percent_or_twenty_kilopascals() -> None:
    assert tolerance_pa(0.0) == ABS_TOLERANCE_PA == 0.02 * MPA
    assert tolerance_pa(0.1 * MPA) == 0.02 * MPA
    assert tolerance_pa(0.55 * MPA) == pytest.approx(0.055 * MPA)


def test_a_regulator_that_follows_with_its_lag_is_never_a_fault() -> None:
    m = PressureMonitor(SETTLE)
    # steps 0 -> 0.55 -> 0.4 -> 0 MPa, each held 3 s; tau = settle / 3 (5 % after settle)
    history = []
    t, start = 0.0, [0.0] * 3
    for sp in (0.55, 0.40, 0.0):
        history += run_lag(m, [sp * MPA] * 3, t, t + 3.0, start, SETTLE / 3)
        t += 3.0
        start = [sp * MPA] * 3
    assert all(not faults for _, faults in history)


def test_a_lost_supply_is_a_fault_after_settling_plus_one_second_naming_the_regulator() -> None:
    m = PressureMonitor(SETTLE)
    history = run_lag(m, [0.55 * MPA] * 3, 0.0, 6.0, [0.0] * 3, SETTLE / 3, supply_lost_at=2.0)
    first = next(t for t, faults in history if faults)
    # off band once the reading falls below 0.495 MPa, a little after 2.0 s; a fault one
    # settling time + 1 s later, not before
    assert 2.0 + SETTLE + 1.0 < first < 2.0 + SETTLE + 1.0 + 0.2
    faults = history[-1][1]
    assert [f.regulator for f in faults] == ["tail_regulator", "middle_regulator",
                                             "head_regulator"]
    text = faults[0].describe()
    assert "tail_regulator" in text and "setpoint 0.550 MPa" in text and "reads 0.000" in text
    assert "supply" in text


def test_one_regulator_unplugged_is_named_alone() -> None:
    m = PressureMonitor(SETTLE)
    sp = [0.55 * MPA] * 3
    faults: tuple[PressureFault, ...] = ()
    for k in range(200):
        faults = m.update(k * DT, sp, [0.55 * MPA, 0.0, 0.56 * MPA])
    assert [f.regulator for f in faults] == ["middle_regulator"]
    assert m.summary() == faults[0].describe()


def test_a_reading_while_vented_is_a_fault_and_says_vented() -> None:
    m = PressureMonitor(SETTLE)
    faults: tuple[PressureFault, ...] = ()
    for k in range(200):
        faults = m.update(k * DT, [0.0] * 3, [0.0, 0.0, 0.3 * MPA])
    assert len(faults) == 1 and faults[0].vented
    assert "head_regulator reads 0.300 MPa while vented" in faults[0].describe()


def test_the_fault_clears_when_the_reading_returns() -> None:
    m = PressureMonitor(SETTLE)
    for k in range(100):
        m.update(k * DT, [0.55 * MPA] * 3, [0.0] * 3)
    assert len(m.faults) == 3
    assert m.update(100 * DT, [0.55 * MPA] * 3, [0.54 * MPA] * 3) == ()
    assert m.summary() == ""


def test_a_new_setpoint_gets_the_settling_time_again() -> None:
    m = PressureMonitor(SETTLE)
    t = 0.0
    for _ in range(50):  # off for 1.0 s at 0.55
        m.update(t, [0.55 * MPA] * 3, [0.0] * 3)
        t += DT
    for _ in range(60):  # a new setpoint at t = 1.0: 1.2 s more, still within 1.5 s of it
        assert m.update(t, [0.40 * MPA] * 3, [0.0] * 3) == ()
        t += DT
    for _ in range(30):
        m.update(t, [0.40 * MPA] * 3, [0.0] * 3)
        t += DT
    assert len(m.faults) == 3


@given(st.floats(0.0, 0.9), st.floats(-0.9, 0.9))
def test_in_band_readings_are_never_faults(sp_mpa: float, frac: float) -> None:
    m = PressureMonitor(0.0)
    sp = sp_mpa * MPA
    reading = sp + frac * tolerance_pa(sp)
    assert all(m.update(k * 1.0, [sp] * 3, [reading] * 3) == () for k in range(5))


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="settling_time_s"):
        PressureMonitor(-1.0)
    with pytest.raises(ValueError, match="exactly 3"):
        PressureMonitor(SETTLE).update(0.0, [0.0] * 2, [0.0] * 3)


def test_a_reading_below_the_monitor_range_says_no_signal() -> None:
    m = PressureMonitor(SETTLE)
    for k in range(200):
        m.update(k * DT, [0.0] * 3, [0.0, -0.225 * MPA, 0.0])
    assert [f.regulator for f in m.faults] == ["middle_regulator"]
    assert "no monitor signal" in m.summary() and "middle_regulator reads -0.225" in m.summary()


def test_a_hair_below_zero_reads_as_zero() -> None:
    m = PressureMonitor(SETTLE)
    for k in range(200):
        m.update(k * DT, [0.55 * MPA] * 3, [-0.001 * MPA] * 3)
    assert "tail_regulator reads 0.000 MPa, setpoint 0.550 MPa" in m.summary()
