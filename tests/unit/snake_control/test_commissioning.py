"""snake_control.hardware.commissioning: the valve_check plan and its verdicts."""

from __future__ import annotations

import pytest

from snake_control.hardware import profile as hardware_profile
from snake_control.hardware.commissioning import (
    RefusedError,
    check_options,
    judge_regulator,
    plan,
    refusal_from_report,
    segment_of_valve,
    summary,
)
from snake_msgs_py.robot import REGULATOR_NAMES, VALVE_NAMES

MPA = 1e6


def test_each_valve_alone_in_contract_order_then_each_regulator_alone() -> None:
    steps = plan(0.3 * MPA, 2.0, 1.5)
    assert [s.name for s in steps] == [*VALVE_NAMES, *REGULATOR_NAMES]
    for k, step in enumerate(steps[:6]):
        assert step.kind == "valve" and step.duration_s == 2.0
        assert step.valves == tuple(int(j == k) for j in range(6))
        # only the valve's own segment regulator is on, at the test pressure
        assert step.pressures_pa == tuple(0.3 * MPA if s == k // 2 else 0.0 for s in range(3))
        assert segment_of_valve(k) == k // 2
    for s, step in enumerate(steps[6:]):
        assert step.kind == "regulator" and step.duration_s == 1.5
        assert step.valves == (0,) * 6
        assert step.pressures_pa == tuple(0.3 * MPA if j == s else 0.0 for j in range(3))
    assert steps[0].describe() == \
        "valve 1/6 tail_left: open alone, tail_regulator at 0.300 MPa, for 2 s"
    assert steps[7].describe() == \
        ("regulator 2/3 middle_regulator: middle_regulator at 0.300 MPa, every valve vented, "
         "for 1.5 s")


def test_a_regulator_that_reads_back_its_pressure_passes() -> None:
    v = judge_regulator(1, 0.3 * MPA, [0.001 * MPA, 0.29 * MPA, 0.0])
    assert v.passed and v.line.startswith("PASS middle_regulator: reads 0.290 MPa for 0.300 MPa")


def test_a_dead_regulator_fails_by_name() -> None:
    v = judge_regulator(0, 0.3 * MPA, [0.0, 0.0, 0.0])
    assert not v.passed
    assert v.line.startswith("FAIL tail_regulator: its monitor reads 0.000 MPa for 0.300 MPa")


def test_swapped_wiring_fails_naming_both() -> None:
    v = judge_regulator(0, 0.3 * MPA, [0.0, 0.3 * MPA, 0.0])
    assert not v.passed
    assert "FAIL tail_regulator" in v.line
    assert "middle_regulator reads 0.300 MPa though commanded 0" in v.line


def test_the_bridge_report_refuses_a_link_not_up_or_a_command_just_accepted() -> None:
    assert refusal_from_report({"link": "up", "command age s": "never"}) is None
    assert refusal_from_report({"link": "up", "command age s": "5.000"}) is None
    why = refusal_from_report({"link": "connecting", "command age s": "never"})
    assert why is not None and "link is connecting" in why
    why = refusal_from_report({"link": "up", "command age s": "0.250"})
    assert why is not None and "0.25 s ago" in why and "stop the gait" in why


def test_options_out_of_range_are_refused_naming_value_and_range() -> None:
    profile = hardware_profile.load()
    test_pa, hold = check_options(0.3, 2.0, None, 0.25, 60.0, profile)
    assert test_pa == pytest.approx(0.3 * MPA)
    assert hold > profile.settling_time_s  # the settling time and the monitor's grace
    with pytest.raises(RefusedError, match=r"--pressure 2 MPa; allowed .* to 0\.\d+ MPa"):
        check_options(2.0, 2.0, None, 0.25, 60.0, profile)
    with pytest.raises(RefusedError, match=r"--valve-time 0.01 s; allowed 0.1 to 60 s"):
        check_options(0.3, 0.01, None, 0.25, 60.0, profile)


def test_the_summary_passes_only_if_every_step_passed() -> None:
    steps = plan(0.3 * MPA, 2.0, 1.5)
    passed, line = summary([(s, True) for s in steps])
    assert passed and line.endswith("PASS: 3 of 3 regulators passed, 6 of 6 valves applied")
    passed, line = summary([(s, s.name != "head_regulator") for s in steps])
    assert not passed and "FAIL: 2 of 3 regulators passed, 6 of 6 valves applied" in line
