"""`integrate` steps on borrowed arrays (integrator.borrowed: no reference counts in the loop).

That must change nothing but the speed: the same numbers, bit for bit, as the same steps taken
one `rosenbrock_w_step` at a time on ordinary arrays, and the caller's q, v and a updated in place.
"""

import numpy as np
import pytest
from numba import njit

from snake_msgs_py.waveform import actuator_phases
from snake_sim import integrator as integ
from snake_sim import model
from snake_sim.fast_model import mass_coefficients
from snake_sim.params import RobotParams
from snake_sim.snake import DEFAULT_DT, TanhSnake, ValveSnake


@njit
def counted_steps(q: np.ndarray, v: np.ndarray, a: np.ndarray, t0: float, h: float,
                  n_steps: int, mode: int, dp: np.ndarray, par: np.ndarray) -> None:
    """`integrate`'s steps without `borrowed`, each array reference-counted as usual."""
    coef = model.lever_arms(par[model.A], par[model.B])
    K, C2 = mass_coefficients(coef)
    buf = integ.step_buffer()
    for n in range(n_steps):
        integ.rosenbrock_w_step(q, v, a, t0 + n * h, h, mode, dp, par, coef, K, C2, True, buf,
                                t0 + (n + 1) * h, n > 0, None)


def moving_state(drive: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, int,
                                      np.ndarray]:
    """q, v, a, t, mode and dp of a robot 1 s into its gait."""
    p = RobotParams()
    if drive == "tanh":
        tanh = TanhSnake(20.0, actuator_phases(p.shift_percent), p)
        tanh.advance(1.0)
        return tanh.q.copy(), tanh.v.copy(), tanh.a.copy(), tanh.time, integ.TANH, tanh._dp
    valves = ValveSnake(p)
    valves.command((1, 0, 0, 1, 1, 0), (5.5e5,) * 3)
    valves.advance(1.0)
    return (valves.q.copy(), valves.v.copy(), valves.a.copy(), valves.time, integ.VALVES,
            valves._drive_params())


@pytest.mark.parametrize("drive", ["tanh", "valves"])
def test_the_borrowed_loop_gives_bitwise_the_counted_loops_numbers(drive: str) -> None:
    q, v, a, t, mode, dp = moving_state(drive)
    par = model.pack_params(RobotParams())
    q_counted, v_counted, a_counted = q.copy(), v.copy(), a.copy()
    counted_steps(q_counted, v_counted, a_counted, t, DEFAULT_DT, 700, mode, dp, par)
    out = np.empty((7, model.NQ))
    out_v = np.empty_like(out)
    rows = integ.integrate(q, v, a, True, t, DEFAULT_DT, 700, mode, dp, par, True, 100, out,
                           out_v, None)
    assert rows == 7
    assert np.array_equal(q, q_counted) and np.array_equal(v, v_counted)
    assert np.array_equal(a, a_counted)
    assert np.array_equal(out[-1], q) and np.array_equal(out_v[-1], v)
    assert not np.array_equal(out[0], out[-1])  # the robot moved, so the steps did work


@njit
def write_through(a: np.ndarray) -> float:
    b = integ.borrowed(a)
    b[1:] = 7.0  # through a slice of the borrowed array
    return float(b.sum())


def test_a_borrowed_array_is_a_view_of_the_original() -> None:
    a = np.arange(4.0)
    assert write_through(a) == 21.0
    assert np.array_equal(a, [0.0, 7.0, 7.0, 7.0])
