"""The axial model's integrator against a tight-tolerance solve of its term-by-term equations
(snake_sim.axial_reference) at the axial model's default, error-controlled steps of ROS34PW3:
undulation, and peristalsis, which at fixed steps of the prb model's 1 ms is 4 to 35 % off
(docs/simulator-accuracy.md)."""

from __future__ import annotations

import pytest

from snake_sim.axial_reference import reference_tanh, reference_valves
from snake_sim.axial_snake import AXIAL_DEFAULT_DT, ControlledStep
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


@pytest.mark.parametrize(("params", "duration"), [(ONE_ACTUATOR, 12.0), (AXIAL, 6.0)],
                         ids=["one-actuator", "three-segments"])
def test_peristalsis_at_the_default_step(params, duration):
    result = run_valves(0.55, duration, "forward", params, mode="peristaltic")
    assert isinstance(result.info["dt_s"], ControlledStep)
    assert result.info["dt_s"] == AXIAL_DEFAULT_DT
    ref = reference_valves(0.55, duration, "forward", params, "peristaltic",
                           method="LSODA").speed_m_s
    assert ref > 5e-5
    assert result.speed_m_s == pytest.approx(ref, rel=0.005)
