"""Axial-model snakes integrated (snake_sim.axial_snake, axial_integrator): conservation laws at
stretched states, the stiff-axial limit against the prb model, and the valve drive's counts."""

import numpy as np
import pytest

from snake_msgs_py.waveform import actuator_phases
from snake_sim import axial_model as am
from snake_sim.axial_snake import AxialTanhSnake, AxialValveSnake, valve_snake
from snake_sim.params import RobotParams
from snake_sim.simulate import run_tanh, run_valves
from snake_sim.snake import ValveSnake

DIRECTIONS = ("forward", "reverse-friction", "reverse-signals")


def _stretched_start(segments: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    n = 3 * segments
    q = np.zeros(2 + n + 2 * segments)
    q[:2] = rng.normal(0.0, 0.05, 2)
    q[2:2 + n] = rng.normal(0.0, 0.3, n)
    q[2 + n:] = rng.uniform(-3e-3, 3e-3, 2 * segments)
    return q, rng.normal(0.0, 0.05, q.size)


@pytest.mark.parametrize(("segments", "seed"), [(1, 1), (3, 2), (3, 3), (4, 4)])
def test_the_equations_conserve_momentum_without_friction(segments, seed):
    """Chamber forces, joint and axial springs and dampers are internal: at a stretched, bent,
    moving state under any drive, sum_i m p_ddot_i = 0 and the angular momentum's rate is 0,
    with q_ddot = M^-1 Q and dH/dt by finite differences."""
    q, v = _stretched_start(segments, seed)
    rng = np.random.default_rng(seed)
    par = am.pack_params(RobotParams().with_segments(segments))
    H = am.link_jacobians(q, par)
    Q, _ = am.generalized_forces(q, v, rng.normal(0, 10, 2 * segments), par, H, False, False)
    acc = np.linalg.solve(am.mass_matrix(par, H), Q)
    h = 1e-6
    Hdot = (am.link_jacobians(q + h * v, par) - am.link_jacobians(q - h * v, par)) / (2 * h)
    p_ddot = np.einsum("ijk,k->ij", H, acc) + np.einsum("ijk,k->ij", Hdot, v)
    p = am.link_positions(q, par)
    scale = 0.02 * np.abs(p_ddot).sum()
    dP = 0.02 * p_ddot.sum(axis=0)
    dL = 0.02 * np.sum(p[:, 0] * p_ddot[:, 1] - p[:, 1] * p_ddot[:, 0]) \
        + RobotParams().link_inertia * acc[2:2 + 3 * segments].sum()
    assert scale > 1.0
    assert np.abs(dP).max() < 1e-12 * scale
    assert abs(dL) < 1e-12 * scale


def _max_momentum_ratio(dt: float, seconds: float = 1.0) -> float:
    """Largest |momentum| of a driven, frictionless three-segment chain started stretched at
    rest, relative to its links' momenta."""
    q0, _ = _stretched_start(3, 7)
    snake = AxialTanhSnake(20.0, actuator_phases(33.0), RobotParams(model="axial"),
                           dt=dt, friction=False, q0=q0)
    worst, scale = 0.0, 0.0
    for _ in range(int(seconds / 0.01)):
        snake.advance(0.01)
        worst = max(worst, *map(abs, snake.momenta()))
        scale = max(scale, 0.02 * float(np.abs(snake.link_velocities()).max()))
    return worst / scale


def test_integrated_momentum_stays_near_zero_and_converges():
    """The integrator keeps momentum to its accuracy: small, and smaller as dt shrinks."""
    coarse, fine = _max_momentum_ratio(2e-4), _max_momentum_ratio(1e-4)
    assert fine < 0.01
    assert coarse / fine > 1.5


@pytest.mark.parametrize(("segments", "seed"), [(1, 4), (3, 5)])
def test_energy_never_grows_without_drive_or_friction(segments, seed):
    q0, v0 = _stretched_start(segments, seed)
    snake = AxialTanhSnake(0.0, np.zeros(2 * segments), RobotParams().with_segments(segments),
                           friction=False, q0=q0)
    snake.v = v0.copy()
    energies = [snake.energy()]
    for _ in range(300):
        snake.advance(snake.dt)
        energies.append(snake.energy())
    steps = np.diff(energies)
    assert steps.max() <= 1e-12 * energies[0]
    assert energies[-1] < 0.9 * energies[0]  # the dampers did take energy out


@pytest.mark.parametrize("direction", DIRECTIONS)
def test_stiff_axial_limit_is_the_prb_model(direction):
    """k_axial = 1e9 N/m: the stretches vanish and the speed is the prb model's within 0.5 %,
    for both drives. At half the default step, where both integrators are within 0.2 % of a
    tight solve (at the default 1 ms their step errors differ by up to 0.65 %,
    docs/model.md)."""
    prb = RobotParams()
    stiff = prb.replace(model="axial", k_axial=1e9)
    for run, level in ((run_valves, 0.55), (run_tanh, 20.0)):
        axial = run(level, 10.0, direction, stiff, 5e-4)
        paper = run(level, 10.0, direction, prb, 5e-4)
        assert axial.speed_m_s == pytest.approx(paper.speed_m_s, rel=5e-3), (run, direction)
        assert np.abs(axial.q[:, 11:]).max() < 1e-6


def test_peristalsis_stretches_and_undulation_hardly():
    """Both chambers filled together lengthen each soft joint by 2 k_A P / k_axial; in
    undulation the two chambers of a segment cancel along the axis."""
    p = RobotParams().with_segments(1)
    run = run_valves(0.55, 8.0, params=p, mode="peristaltic")
    expected = 2 * 40.0 * 0.55 / p.k_axial
    assert run.q[:, 5:].max() == pytest.approx(expected, rel=0.02)
    assert run.q[:, 5:].min() == pytest.approx(-expected, rel=0.02)  # vented chambers pull
    wave = run_valves(0.55, 8.0, params=p.replace(model="axial").with_segments(3))
    assert np.abs(wave.q[-400:, 11:]).max() < 0.2 * expected


def test_valve_snake_follows_the_model_and_checks_its_counts():
    assert type(valve_snake(RobotParams())) is ValveSnake
    three = valve_snake(RobotParams(model="axial"))
    assert isinstance(three, AxialValveSnake) and three.link_poses().shape == (9, 3)
    one = AxialValveSnake(RobotParams().with_segments(1))
    one.command((1, 1), (0.5e6,))
    with pytest.raises(ValueError, match="2 states"):
        one.command((1, 1, 0, 0, 1, 1), (0.5e6,))
    with pytest.raises(ValueError, match="1 setpoints"):
        one.command((1, 1), (0.5e6, 0.5e6))
    assert one.valves == (1, 1)
