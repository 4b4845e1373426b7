"""The axial model's error-controlled steps (snake_sim.axial_integrator.integrate_controlled):
a given step stays fixed, the samples land on their grid whether a run advances in one call or
piece by piece (as the ROS simulation node does), the same calls give the same bits, and the
steps are small after a valve switch and large between."""

import numpy as np

from snake_sim.axial_snake import AXIAL_DEFAULT_DT, AxialValveSnake, ControlledStep
from snake_sim.params import RobotParams
from snake_sim.simulate import SAMPLE_DT

AXIAL = RobotParams(model="axial")
WAVE = ((1, 0, 0, 1, 1, 0), (0, 1, 1, 0, 0, 1))
PRESSURES = (5.5e5,) * 3


def _gait(snake: AxialValveSnake, spans: list[float]) -> None:
    for k, span in enumerate(spans):
        snake.command(WAVE[k % 2], PRESSURES)
        snake.advance(span)


def test_the_default_is_controlled_and_a_given_step_fixed():
    controlled, fixed = AxialValveSnake(AXIAL), AxialValveSnake(AXIAL, 6.25e-4)
    assert isinstance(controlled.dt, ControlledStep) and controlled.dt == AXIAL_DEFAULT_DT
    assert controlled.tolerance is not None and fixed.tolerance is None
    for snake in (controlled, fixed):
        _gait(snake, [0.5, 0.5])
    assert controlled.controller[2] > 0 and fixed.controller[2] == 0
    # both solve the same equations: the same motion to well within the accuracy target
    assert np.abs(controlled.q - fixed.q).max() < 1e-4


def test_samples_land_on_the_grid_in_one_call_or_piece_by_piece():
    """One advance with 100 Hz samples, and one advance per sample: the same steps (the
    controller's state carries from call to call), to the last bits of the times, which the
    two sum differently."""
    whole, pieces = AxialValveSnake(AXIAL), AxialValveSnake(AXIAL)
    every = round(SAMPLE_DT / whole.dt)
    for snake in (whole, pieces):
        snake.command(WAVE[0], PRESSURES)
    rows, _ = whole.advance(0.5, sample_every=every)
    assert rows.shape == (50, whole.q.shape[0])
    for k in range(50):
        pieces.advance(SAMPLE_DT)
        np.testing.assert_allclose(pieces.q, rows[k], rtol=0.0, atol=1e-12)
    np.testing.assert_array_equal(pieces.controller[2:], whole.controller[2:])


def test_the_same_calls_give_the_same_bits():
    a, b = AxialValveSnake(AXIAL), AxialValveSnake(AXIAL)
    for snake in (a, b):
        _gait(snake, [0.33, 0.005, 0.2, 0.47])
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.v, b.v)


def test_steps_are_small_after_a_switch_and_large_between():
    snake = AxialValveSnake(AXIAL)
    _gait(snake, [1.0])
    snake.command(WAVE[1], PRESSURES)

    def steps_in(span: float) -> float:
        before = snake.controller[2] + snake.controller[3]
        snake.advance(span)
        return float(snake.controller[2] + snake.controller[3] - before)

    after_switch = steps_in(0.02)
    snake.advance(0.4)
    before_next = steps_in(0.02)
    assert after_switch > 1.5 * before_next
