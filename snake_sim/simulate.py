"""Whole runs of the model: the paper's tanh drive and the valve drive, sampled at 100 Hz.

Directions (snake_msgs_py.directions.SIM_DIRECTIONS): `forward` (the scales' friction,
mu_tf < mu_tb), `reverse-friction` (the paper's simulated reverse undulation: mu_tf and mu_tb
swapped) and `reverse-signals` (the physical robot's reverse undulation: head and tail signals
swapped).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from snake_msgs_py.contract import PA_PER_MPA
from snake_msgs_py.directions import (
    REVERSE_FRICTION,
    SIM_DIRECTIONS,
    check_direction,
    gait_direction_of,
)
from snake_msgs_py.waveform import MODES, actuator_phases, edge_times, valve_pattern
from snake_sim import axial_model, model, tableaus
from snake_sim import integrator as integ
from snake_sim.axial_snake import ControlledStep, default_dt, tanh_snake, valve_snake
from snake_sim.metrics import undulation_speed
from snake_sim.params import RobotParams
from snake_sim.snake import ValveSnake

SAMPLE_DT = 0.01  # s: 100 Hz


@dataclass
class Result:
    """A sampled run: t (n,), q (n, number of coordinates), and what follows from them."""

    t: np.ndarray
    q: np.ndarray
    params: RobotParams
    info: dict[str, object] = field(default_factory=dict)

    @property
    def n_links(self) -> int:
        return 3 * self.params.segments

    @property
    def angles(self) -> np.ndarray:
        """(n, links): every link's absolute angle theta (rad), tail first."""
        return np.asarray(self.q[:, 2:2 + self.n_links])

    @property
    def link_positions(self) -> np.ndarray:
        """(n, links, 2) centroids."""
        if self.params.model == "axial":
            par = axial_model.pack_params(self.params)
            return np.stack([axial_model.link_positions(q, par) for q in self.q])
        par = model.pack_params(self.params)
        return np.stack([model.link_positions(q, par) for q in self.q])

    @property
    def link_poses(self) -> np.ndarray:
        """(n, links, 3): x, y (m) and theta (rad) of each link, tail first."""
        return np.concatenate([self.link_positions, self.angles[:, :, None]], axis=2)

    @property
    def com(self) -> np.ndarray:
        return np.asarray(self.link_positions.mean(axis=1))

    @property
    def joint_angles(self) -> np.ndarray:
        return np.asarray(np.diff(self.angles, axis=1))

    @property
    def speed_m_s(self) -> float:
        """Undulation speed of docs/model.md: signed, positive head first."""
        p = self.link_positions
        return undulation_speed(self.t, p.mean(axis=1), p[:, 0], p[:, -1], self.params.period)

    def summary(self) -> dict[str, object]:
        com = self.com
        return {
            **self.info,
            "duration_s": float(self.t[-1]),
            "speed_m_s": self.speed_m_s,
            "com_initial": [float(x) for x in com[0]],
            "com_final": [float(x) for x in com[-1]],
            "displacement_m": float(np.linalg.norm(com[-1] - com[0])),
            "max_joint_angle_rad": float(np.abs(self.joint_angles).max()),
        }


def _check_duration(duration: float) -> None:
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration = {duration!r} s: allowed is a number > 0 s")


def _params_for(params: RobotParams, direction: str) -> RobotParams:
    return params.with_reversed_friction() if direction == REVERSE_FRICTION else params


def check_mode(mode: str) -> None:
    if mode not in MODES:
        raise ValueError(f"mode = {mode!r}: allowed is one of {', '.join(MODES)}")


def run_tanh(amplitude: float, duration: float, direction: str = "forward",
             params: RobotParams | None = None, dt: float | None = None,
             tableau: str | None = None) -> Result:
    """The paper's simulation: tanh drive of amplitude A (N) for `duration` seconds.

    `tableau` names another integration method (snake_sim.tableaus) than the default."""
    check_direction(direction, SIM_DIRECTIONS)
    _check_duration(duration)
    p = _params_for(params or RobotParams(), direction)
    dt = default_dt(p) if dt is None else dt
    every = _sample_every(dt)
    phases = actuator_phases(p.shift_percent, gait_direction_of(direction), p.segments)
    snake = tanh_snake(amplitude, phases, p, dt)
    if tableau is not None:
        snake.tableau = tableaus.tableau(tableau)
    n = _samples(duration)
    q = np.empty((n + 1, snake.q.shape[0]))
    q[0] = snake.q
    q[1:], _ = snake.advance(n * SAMPLE_DT, sample_every=every)
    info = {"drive": "tanh", "amplitude_N": float(amplitude), "direction": direction, "dt_s": dt,
            "dt_controlled": isinstance(dt, ControlledStep), **_model_info(p)}
    return Result(np.arange(n + 1) * SAMPLE_DT, q, p, info)


def run_valves(pressure_mpa: float, duration: float, direction: str = "forward",
               params: RobotParams | None = None, dt: float | None = None,
               mode: str = "undulation", tableau: str | None = None) -> Result:
    """The valve drive: the gait's square waves, every regulator set to `pressure_mpa`.

    The valves switch exactly at the gait's edges; regulators start at zero and chambers vented.
    `mode` is the gait's: `undulation` (a segment's chambers in antiphase) or `peristaltic`
    (both together, the paper's section 3.2). `tableau` as for `run_tanh`.
    """
    check_direction(direction, SIM_DIRECTIONS)
    check_mode(mode)
    _check_duration(duration)
    p = _params_for(params or RobotParams(), direction)
    dt = default_dt(p) if dt is None else dt
    snake = valve_snake(p, dt)
    if tableau is not None:
        snake.tableau = tableaus.tableau(tableau)
    if not (isinstance(pressure_mpa, (int, float)) and pressure_mpa >= 0.0
            and pressure_mpa * PA_PER_MPA <= snake.max_pressure_pa):
        raise ValueError(f"pressure = {pressure_mpa!r} MPa: allowed is 0 to "
                         f"{snake.max_pressure_pa / PA_PER_MPA:g} MPa")
    order = gait_direction_of(direction)
    setpoints = (pressure_mpa * PA_PER_MPA,) * p.segments
    n = _samples(duration)
    every = _sample_every(dt)
    q = np.empty((n + 1, snake.q.shape[0]))
    q[0] = snake.q
    # smooth pieces between the switches: each is one advance() under one command
    t_end = n * SAMPLE_DT
    edges = edge_times(0.0, t_end, p.period, p.shift_percent, order, p.segments)
    bounds = [0.0, *[float(e) for e in edges if e < t_end - 1e-9], t_end]
    # the pattern just after each switch
    patterns = [valve_pattern(b0 + 1e-9, p.period, p.shift_percent, order, mode, p.segments)
                for b0 in bounds[:-1]]
    if (type(snake) is ValveSnake and snake.tableau is None
            and all(_on_sample_grid(b) for b in bounds)):
        _valve_pieces_compiled(snake, bounds, patterns, setpoints, every, q)
    else:
        valve_pieces(snake, bounds, patterns, setpoints, every, q)
    info = {"drive": "valves", "pressure_MPa": float(pressure_mpa), "direction": direction,
            "mode": mode, "dt_s": dt, "dt_controlled": isinstance(dt, ControlledStep),
            **_model_info(p)}
    return Result(np.arange(n + 1) * SAMPLE_DT, q, p, info)


def valve_pieces(snake: ValveSnake, bounds: list[float], patterns: list[tuple[int, ...]],
                 setpoints: tuple[float, ...], every: int, q: np.ndarray) -> None:
    """Advance `snake` through the pieces between `bounds` under `patterns`, one command and
    advance() a piece, its 100 Hz samples into q (row i at time i * SAMPLE_DT)."""
    for (b0, b1), pattern in zip(itertools.pairwise(bounds), patterns, strict=True):
        snake.command(pattern, setpoints)
        first, last = _sample_index(b0) + 1, _sample_index(b1)
        if _on_sample_grid(b0) and _on_sample_grid(b1):
            q[first:last + 1], _ = snake.advance(b1 - b0, sample_every=every)
        elif first <= last:
            # to the first sample, then every sample in one call (not one call per sample:
            # each call costs tens of microseconds of Python), then on to the switch
            snake.advance(max(first * SAMPLE_DT - snake.time, 0.0))
            snake.time = first * SAMPLE_DT
            q[first] = snake.q
            if last > first:
                q[first + 1:last + 1], _ = snake.advance((last - first) * SAMPLE_DT,
                                                         sample_every=every)
            snake.time = last * SAMPLE_DT
            snake.advance(max(b1 - snake.time, 0.0))
        else:
            snake.advance(max(b1 - snake.time, 0.0))
        snake.time = b1


def _valve_pieces_compiled(snake: ValveSnake, bounds: list[float],
                           patterns: list[tuple[int, ...]], setpoints: tuple[float, ...],
                           every: int, q: np.ndarray) -> None:
    """`valve_pieces` for the prb model with every switch on the sample grid (the default
    gait's case), in one compiled call: the same steps and numbers, without the Python of a
    command and an advance() a piece (tests/unit/snake_sim/test_valve_drive.py checks both
    agree bitwise)."""
    snake.command(patterns[0], setpoints)  # checks the setpoints once
    p = snake.params
    targets = np.array([[1.0 if s else -1.0 for s in pattern] for pattern in patterns])
    lags = np.array([p.chamber_lag, p.regulator_lag, p.k_A / PA_PER_MPA])
    w, pressure = snake.chamber_drive(), snake.applied_pressures_pa()
    first_rows = np.array([_sample_index(b0) + 1 for b0 in bounds[:-1]])
    out_v = np.empty_like(q)
    integ.integrate_valve_pieces(snake.q, snake.v, snake.a, snake._accelerations_known(),
                                 snake.dt, np.array(bounds), targets,
                                 np.array(snake.setpoints_pa), lags, w, pressure, snake._par,
                                 snake.friction, every, first_rows, q, out_v)
    snake._accelerations_noted()
    snake.command(patterns[-1], setpoints)
    snake.time = bounds[-1]
    snake._w, snake._pressure = w, pressure


def _model_info(p: RobotParams) -> dict[str, object]:
    return {"model": p.model, "segments": p.segments, "period_s": p.period}


def _sample_index(t: float) -> int:
    """The last sample at or before t."""
    return math.floor(t / SAMPLE_DT + 1e-9)


def _on_sample_grid(t: float) -> bool:
    return abs(t - round(t / SAMPLE_DT) * SAMPLE_DT) < 1e-9


def _samples(duration: float) -> int:
    n = round(duration / SAMPLE_DT)
    if n < 1 or abs(n * SAMPLE_DT - duration) > 1e-9:
        raise ValueError(f"duration = {duration!r} s: allowed is a multiple of {SAMPLE_DT} s")
    return n


def _sample_every(dt: float) -> int:
    every = round(SAMPLE_DT / dt)
    if every < 1 or abs(every * dt - SAMPLE_DT) > 1e-12:
        raise ValueError(f"dt = {dt!r} s: allowed is a step that divides {SAMPLE_DT} s "
                         "(the 100 Hz output)")
    return every
