"""The steppable valve drive: commands, lags, the safe state, and stepping in pieces."""

import itertools
import math

import numpy as np
import pytest

from snake_msgs_py.contract import CommandError
from snake_msgs_py.directions import gait_direction_of
from snake_msgs_py.waveform import edge_times, valve_pattern
from snake_sim import integrator
from snake_sim.params import RobotParams
from snake_sim.simulate import run_valves
from snake_sim.snake import ValveSnake

OPEN_TAIL_LEFT = (1, 0, 0, 0, 0, 0)


def test_chambers_and_regulators_follow_with_their_lags():
    snake = ValveSnake()
    snake.command(OPEN_TAIL_LEFT, (5e5, 0.0, 2e5))
    snake.advance(0.1)  # one chamber lag tau, half a regulator lag
    w = snake.chamber_drive()
    assert w[0] == pytest.approx(1 - 2 * math.exp(-1), rel=1e-12)
    assert np.allclose(w[1:], -1.0)
    expected = np.array([5e5, 0.0, 2e5]) * (1 - math.exp(-0.5))
    np.testing.assert_allclose(snake.applied_pressures_pa(), expected, rtol=1e-12)


def test_open_left_chamber_bends_its_segment_to_the_right():
    snake = ValveSnake()
    snake.command(OPEN_TAIL_LEFT, (5.5e5,) * 3)
    snake.advance(1.0)
    phi = snake.joint_angles()
    assert phi[0] < -0.1 and phi[1] < -0.1  # joints inside the tail segment turn clockwise


@pytest.mark.parametrize(("valves", "pressures", "match"), [
    ((1, 0, 0), (5e5,) * 3, "valve_states has 3 values"),
    ((1, 0, 2, 0, 0, 0), (5e5,) * 3, "valve middle_left = 2"),
    (OPEN_TAIL_LEFT, (5e5, float("nan"), 5e5), "middle_regulator = nan"),
    (OPEN_TAIL_LEFT, (5e5, 5e5, 2e6), r"head_regulator = 2000000.0 Pa; allowed: 0 to 900000"),
    (OPEN_TAIL_LEFT, (-1.0, 5e5, 5e5), "tail_regulator = -1.0"),
])
def test_malformed_commands_are_refused_and_change_nothing(valves, pressures, match):
    snake = ValveSnake()
    snake.command((0, 1, 0, 1, 0, 1), (4e5,) * 3)
    with pytest.raises(CommandError, match=match):
        snake.command(valves, pressures)
    assert snake.valves == (0, 1, 0, 1, 0, 1)
    np.testing.assert_array_equal(snake.setpoints_pa, (4e5,) * 3)


def test_vent_takes_pressure_and_drive_away():
    snake = ValveSnake()
    snake.command((1, 0, 1, 0, 1, 0), (6e5,) * 3)
    snake.advance(1.0)
    snake.vent()
    snake.advance(2.0)  # ten regulator lags
    assert snake.applied_pressures_pa().max() < 6e5 * math.exp(-9)
    assert np.allclose(snake.chamber_drive(), -1.0)


def test_stepping_in_pieces_equals_one_advance():
    whole, pieces = ValveSnake(), ValveSnake()
    for s in (whole, pieces):
        s.command((1, 0, 0, 1, 1, 0), (5.5e5,) * 3)
    whole.advance(1.0)
    for _ in range(100):
        pieces.advance(0.01)
    np.testing.assert_allclose(pieces.q, whole.q, atol=1e-10)
    np.testing.assert_allclose(pieces.chamber_drive(), whole.chamber_drive(), atol=1e-12)


def test_valve_run_moves_at_the_speed_model_md_describes():
    """docs/model.md: 0.40-0.65 MPa gives 16-26 N and about 1-2 cm/s, head first."""
    speeds, bends = [], []
    for pressure in (0.40, 0.65):
        result = run_valves(pressure, 20.0)
        assert 0.005 < result.speed_m_s < 0.03
        assert 0.5 < np.abs(result.joint_angles).max() < 1.2
        speeds.append(result.speed_m_s)
        bends.append(np.abs(result.joint_angles).max())
    # more pressure, more bending, faster: the force grows with the pressure (A = k_A P)
    assert speeds[1] > 1.5 * speeds[0] and bends[1] > bends[0] + 0.1, (speeds, bends)


def test_a_valve_run_with_switches_off_the_sample_grid_samples_the_snake_at_every_row():
    """With a period whose switches fall between the 100 Hz samples, run_valves still lands on
    every switch and records the snake at every sample: the same states as a ValveSnake
    commanded at the switches and advanced sample by sample."""
    p = RobotParams(period=2.0037)
    run = run_valves(0.55, 3.0, params=p)
    edges = [float(e) for e in edge_times(0.0, 3.0, p.period, p.shift_percent)]
    assert any(abs(e * 100 - round(e * 100)) > 1e-3 for e in edges)  # off the grid
    snake = ValveSnake(p)
    expected = [snake.q.copy()]
    switches = [e for e in edges if e < 3.0 - 1e-9]
    for row in range(1, len(run.t)):
        t_row = row * 0.01
        while switches and switches[0] <= t_row + 1e-9:  # up to each switch, then command
            b = switches.pop(0)
            snake.command(valve_pattern(snake.time + 1e-9, p.period, p.shift_percent),
                          (5.5e5,) * 3)
            snake.advance(b - snake.time)
            snake.time = b
        snake.command(valve_pattern(snake.time + 1e-9, p.period, p.shift_percent),
                      (5.5e5,) * 3)
        snake.advance(t_row - snake.time)
        snake.time = t_row
        expected.append(snake.q.copy())
    np.testing.assert_allclose(run.q, np.array(expected), rtol=0, atol=1e-9)


@pytest.mark.parametrize(("direction", "mode"), [("forward", "undulation"),
                                                 ("reverse-signals", "undulation"),
                                                 ("forward", "peristaltic")])
def test_a_valve_run_in_one_compiled_call_is_the_snake_advanced_piece_by_piece(
        direction, mode, monkeypatch):
    """run_valves takes the default gait's pieces (switches on the sample grid) in one
    compiled call; a ValveSnake commanded at each switch and advanced to the next, as the ROS
    simulation node drives it, gives the same states bitwise."""
    calls = []
    compiled = integrator.integrate_valve_pieces

    def counted(*args):
        calls.append(1)
        compiled(*args)

    monkeypatch.setattr(integrator, "integrate_valve_pieces", counted)
    p = RobotParams()
    run = run_valves(0.55, 3.0, direction, params=p, mode=mode)
    assert calls == [1]
    order = gait_direction_of(direction)
    edges = [float(e) for e in edge_times(0.0, 3.0, p.period, p.shift_percent, order)]
    bounds = [0.0, *[e for e in edges if e < 3.0 - 1e-9], 3.0]
    assert len(bounds) > 4
    snake = ValveSnake(p)
    expected = [snake.q.copy()]
    for b0, b1 in itertools.pairwise(bounds):
        snake.command(valve_pattern(b0 + 1e-9, p.period, p.shift_percent, order, mode),
                      (5.5e5,) * 3)
        samples, _ = snake.advance(b1 - b0, sample_every=10)
        expected.extend(samples)
        snake.time = b1
    assert np.array_equal(run.q, np.array(expected))
