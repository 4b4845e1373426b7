"""The simulator at its default settings against a tight-tolerance solve of the same equations.

The target (the simulator issue): every drive and direction within 0.5 % in speed (0.025 mm/s
below 5 mm/s) and 1 mm in centre of mass after 20 s of a solve at rtol 1e-8, the valve drive
solved piece by piece between its switching times (snake_sim.reference). Here every case over
6 s, the shortest run with a speed (two periods of warm-up, one measured), with the centre of
mass held to the 20 s bound pro rata, and the hardest case over the full 20 s. The reference is
SciPy's LSODA, several times faster than its Radau, which the benchmark uses; the two agree far
inside the bounds (checked below). The two-stage integrator this project had before fails eight
of these fourteen tests (1.9 % and 0.7 mm for the valves, reverse-friction, over 6 s).
"""

from __future__ import annotations

import numpy as np
import pytest

from snake_msgs_py.directions import SIM_DIRECTIONS
from snake_sim.reference import DEFAULT_RTOL, reference_tanh, reference_valves
from snake_sim.simulate import Result, run_tanh, run_valves

DURATION = 6.0
SPEED_REL, SPEED_ABS = 0.005, 2.5e-5  # 0.5 %, or 0.025 mm/s for speeds below 5 mm/s
COM_AFTER_20_S = 1e-3
CASES = [("tanh", 20.0, d) for d in SIM_DIRECTIONS] + [("valves", 0.55, d) for d in SIM_DIRECTIONS]


def simulate(drive: str, level: float, duration: float, direction: str) -> tuple[Result, Result]:
    """(the default run, the reference) of one case."""
    if drive == "tanh":
        return (run_tanh(level, duration, direction),
                reference_tanh(level, duration, direction, method="LSODA"))
    return (run_valves(level, duration, direction),
            reference_valves(level, duration, direction, method="LSODA"))


def check_speed(run: Result, ref: Result) -> None:
    allowed = SPEED_ABS if abs(ref.speed_m_s) < 5e-3 else SPEED_REL * abs(ref.speed_m_s)
    assert abs(ref.speed_m_s) > 1e-3  # a case that moves: a relative error means something
    assert abs(run.speed_m_s - ref.speed_m_s) <= allowed, (
        f"speed {run.speed_m_s * 1e3:.4f} mm/s, reference {ref.speed_m_s * 1e3:.4f} mm/s")


def check_centre_of_mass(run: Result, ref: Result, bound_m: float) -> None:
    np.testing.assert_array_equal(run.t, ref.t)
    error = np.linalg.norm(run.com - ref.com, axis=1)
    assert np.linalg.norm(ref.com[-1] - ref.com[0]) > 10 * bound_m  # small against the motion
    assert error.max() <= bound_m, f"centre of mass {error.max() * 1e3:.3f} mm off"


@pytest.fixture(scope="module", params=CASES, ids=[f"{c[0]}-{c[2]}" for c in CASES])
def six_seconds(request: pytest.FixtureRequest) -> tuple[Result, Result]:
    drive, level, direction = request.param
    return simulate(drive, level, DURATION, direction)


def test_speed_at_default_settings_matches_the_reference(six_seconds):
    run, ref = six_seconds
    check_speed(run, ref)


def test_centre_of_mass_at_default_settings_stays_on_the_reference(six_seconds):
    run, ref = six_seconds
    check_centre_of_mass(run, ref, COM_AFTER_20_S * DURATION / 20.0)


def test_the_hardest_case_over_twenty_seconds():
    run, ref = simulate("valves", 0.55, 20.0, "reverse-friction")
    check_speed(run, ref)
    check_centre_of_mass(run, ref, COM_AFTER_20_S)


def test_the_two_references_agree_across_valve_switches():
    """LSODA (the tests') and Radau (the benchmark's) at rtol 1e-8, through two switches."""
    assert DEFAULT_RTOL <= 1e-8
    lsoda = reference_valves(0.55, 1.0, "reverse-friction", method="LSODA")
    radau = reference_valves(0.55, 1.0, "reverse-friction", method="Radau")
    assert np.abs(lsoda.com - radau.com).max() < 1e-6  # 1 um, against bounds of 0.3-1 mm
    assert np.abs(lsoda.q - radau.q).max() < 1e-5
