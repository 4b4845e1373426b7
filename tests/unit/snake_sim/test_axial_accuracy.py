"""The axial model's integrator against a tight-tolerance solve of its term-by-term equations
(snake_sim.axial_reference): undulation at the default 1 ms step, and peristalsis at the
0.5 ms step these docs take for it (at 1 ms it is 4 % off: docs/simulator-accuracy.md)."""

from __future__ import annotations

import pytest

from snake_sim.axial_reference import reference_tanh, reference_valves
from snake_sim.params import RobotParams
from snake_sim.simulate import run_tanh, run_valves

AXIAL = RobotParams(model="axial")
ONE_ACTUATOR = AXIAL.with_segments(1).replace(period=4.0)


@pytest.mark.parametrize("direction", ["forward", "reverse-friction"])
def test_the_tanh_drive_at_the_default_step(direction):
    ours = run_tanh(20.0, 6.0, direction, AXIAL).speed_m_s
    ref = reference_tanh(20.0, 6.0, direction, AXIAL, method="LSODA").speed_m_s
    assert abs(ref) > 1e-3
    assert ours == pytest.approx(ref, rel=0.005)


def test_one_actuator_in_peristalsis_at_half_a_millisecond():
    ours = run_valves(0.55, 12.0, "forward", ONE_ACTUATOR, 5e-4, "peristaltic").speed_m_s
    ref = reference_valves(0.55, 12.0, "forward", ONE_ACTUATOR, "peristaltic",
                           method="LSODA").speed_m_s
    assert ref > 5e-5
    assert ours == pytest.approx(ref, rel=0.005)
