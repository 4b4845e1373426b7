"""The accelerations the integrator carries (the index-1 form's algebraic variable, `Snake.a`).

They belong to the state: carried from call to call, so that a run split into calls is the run
in one call, and started afresh from M(q)^-1 Q when q or v were set from outside; and they are
the state's accelerations up to the method's error, which shrinks with the step.
"""

import numpy as np
import pytest

from snake_msgs_py.waveform import actuator_phases
from snake_sim import fast_model, model
from snake_sim import integrator as integ
from snake_sim.params import RobotParams
from snake_sim.snake import TanhSnake

PARAMS = RobotParams()
PHASES = actuator_phases(PARAMS.shift_percent)


def tanh_snake(dt: float = 1e-3) -> TanhSnake:
    return TanhSnake(20.0, PHASES, PARAMS, dt=dt)


def test_a_run_split_into_calls_is_the_run_in_one_call():
    whole, split, forgetful = tanh_snake(), tanh_snake(), tanh_snake()
    whole.advance(2.0)
    for _ in range(4):
        split.advance(0.5)
        forgetful._a_of = None  # as if q or v had been set: the next call starts a afresh
        forgetful.advance(0.5)
    assert np.abs(split.q - whole.q).max() < 1e-12  # the calls' times differ in the last bits
    # without the carried accelerations the calls would not join up
    assert np.abs(forgetful.q - whole.q).max() > 1e-10


def test_setting_the_state_starts_the_accelerations_afresh():
    source = tanh_snake()
    source.advance(1.3)
    moved = tanh_snake()
    moved.advance(1.0)  # its accelerations belong to another state
    moved.q[:] = source.q
    moved.v[:] = source.v
    moved.time = source.time
    new = TanhSnake(20.0, PHASES, PARAMS, q0=source.q)
    new.v[:] = source.v
    new.time = source.time
    moved.advance(0.2)
    new.advance(0.2)
    assert np.array_equal(moved.q, new.q) and np.array_equal(moved.v, new.v)


def relative_error(snake: TanhSnake) -> float:
    """|a - M^-1 Q| in the mass matrix's norm, relative to |M^-1 Q|."""
    par, coef = model.pack_params(PARAMS), model.lever_arms(PARAMS.a, PARAMS.b)
    drive = integ.drive_forces(snake.time, integ.TANH, snake._dp)
    M, Q, _ = fast_model.mass_and_forces(snake.q, snake.v, drive, par, coef, True, False)
    exact = np.linalg.solve(M, Q)
    d = snake.a - exact
    return float(np.sqrt(d @ M @ d / (exact @ M @ exact)))


@pytest.mark.parametrize("seconds", [0.5, 0.75])
def test_the_accelerations_are_the_states_to_the_methods_error(seconds):
    """A few per cent at 1 ms, and they converge as the step shrinks (measured: 1.2 and 2.8 %
    at 1 ms, 0.02 and 0.03 % at 0.125 ms; across the friction's fast sign changes, tens of per
    cent at 1 ms)."""
    errors = []
    for dt in (1e-3, 2.5e-4, 1.25e-4):
        snake = tanh_snake(dt)
        snake.advance(seconds)
        errors.append(relative_error(snake))
    assert errors[0] < 0.1
    assert errors[2] < errors[1] < errors[0] / 4
    assert errors[2] < 1e-3
