"""The simulator at its default settings against a tight-tolerance solve of the same equations.

The target (the simulator issue): every drive and direction within 0.5 % in speed (0.025 mm/s
below 5 mm/s) and 1 mm in centre of mass after 20 s of SciPy's Radau at rtol 1e-8, the valve
drive solved piece by piece between its switching times. Here over 6 s, the shortest run with a
speed (two periods of warm-up, one measured), so the centre of mass gets the 20 s bound pro
rata. The two-stage integrator this project had before fails both bounds in four of the six
cases (1.9 % and 0.7 mm for the valves, reverse-friction); benchmarks/bench_simulator.py prints
the 20 s table.
"""

from __future__ import annotations

import numpy as np
import pytest

from snake_sim.reference import DEFAULT_RTOL, reference_tanh, reference_valves
from snake_sim.simulate import DIRECTIONS, Result, run_tanh, run_valves

DURATION = 6.0
SPEED_REL, SPEED_ABS = 0.005, 2.5e-5  # 0.5 %, or 0.025 mm/s for speeds below 5 mm/s
COM_BOUND_M = 1e-3 * DURATION / 20.0  # 1 mm after 20 s, pro rata
CASES = [("tanh", 20.0, d) for d in DIRECTIONS] + [("valves", 0.55, d) for d in DIRECTIONS]


@pytest.fixture(scope="module", params=CASES, ids=[f"{c[0]}-{c[2]}" for c in CASES])
def run_and_reference(request: pytest.FixtureRequest) -> tuple[Result, Result]:
    drive, level, direction = request.param
    if drive == "tanh":
        return run_tanh(level, DURATION, direction), reference_tanh(level, DURATION, direction)
    return run_valves(level, DURATION, direction), reference_valves(level, DURATION, direction)


def test_reference_is_tight():
    assert DEFAULT_RTOL <= 1e-8


def test_speed_at_default_settings_matches_the_reference(run_and_reference):
    run, ref = run_and_reference
    allowed = SPEED_ABS if abs(ref.speed_m_s) < 5e-3 else SPEED_REL * abs(ref.speed_m_s)
    assert abs(ref.speed_m_s) > 1e-3  # a case that moves: a relative error means something
    assert abs(run.speed_m_s - ref.speed_m_s) <= allowed, (
        f"speed {run.speed_m_s * 1e3:.4f} mm/s, reference {ref.speed_m_s * 1e3:.4f} mm/s")


def test_centre_of_mass_at_default_settings_stays_on_the_reference(run_and_reference):
    run, ref = run_and_reference
    np.testing.assert_array_equal(run.t, ref.t)
    error = np.linalg.norm(run.com - ref.com, axis=1)
    travelled = np.linalg.norm(ref.com[-1] - ref.com[0])
    assert travelled > 10 * COM_BOUND_M  # the bound is small against the motion
    assert error.max() <= COM_BOUND_M, f"centre of mass {error.max() * 1e3:.3f} mm off"
