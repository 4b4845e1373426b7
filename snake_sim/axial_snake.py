"""Simulated snakes under the axial model: the same interface as snake_sim.snake's, for a chain
of `params.segments` segments; `valve_snake` and `tanh_snake` pick the class the parameters'
`model` names, so runs and the ROS simulation node need not know which model they step.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from snake_msgs_py.robot import N_SEGMENTS, VALVE_OPEN, VALVE_VENTED
from snake_sim import axial_integrator as ax_integ
from snake_sim import axial_model as am
from snake_sim.params import RobotParams
from snake_sim.snake import DEFAULT_DT, DEFAULT_MAX_PRESSURE_PA, Snake, TanhSnake, ValveSnake
from snake_sim.tableaus import Tableau


class ControlledStep(float):
    """A step (s) that asks an axial snake for error control: the largest step of a run whose
    steps a controller picks (axial_integrator.integrate_controlled) to `POSITION_TOLERANCE`
    and `VELOCITY_TOLERANCE`, landing on every sample and piece end. A float still, so that
    the runs (snake_sim.simulate) sample and record it as any step; a plain float is a fixed
    step."""

    __slots__ = ()


#: The axial model's default step: error-controlled, up to 2.5 ms. Fixed steps at the prb model's
#: 1 ms put peristalsis 4 to 35 % off a tight solve; the stretches' fast transients after a
#: valve switch need small steps, the motion between them does not
#: (docs/simulator-accuracy.md, "The axial model").
AXIAL_DEFAULT_DT = ControlledStep(2.5e-3)
#: The controller's absolute tolerances (axial_integrator.error_norm) at the default step: on
#: the positions (m; an angle's error times the links' mean half length) and on the velocities
#: (m/s), the latter well below the friction's v_s (1 mm/s), whose steep slope a loose one
#: lets ring (docs/simulator-accuracy.md, "The axial model").
POSITION_TOLERANCE = 1e-5
VELOCITY_TOLERANCE = 1e-4
#: The first step a controlled snake tries (s).
FIRST_STEP = 1e-4


def error_weights(params: RobotParams) -> np.ndarray:
    """1 / the absolute tolerance of each coordinate and velocity (axial_integrator.error_norm),
    from `POSITION_TOLERANCE` and `VELOCITY_TOLERANCE`."""
    segs = params.segments
    nq = am.n_coordinates(segs)
    lever = np.ones(nq)
    lever[2:2 + 3 * segs] = 0.5 * (params.a + params.b)
    return np.concatenate([lever / POSITION_TOLERANCE, lever / VELOCITY_TOLERANCE])


def default_dt(params: RobotParams) -> float:
    """The integrator step a run of `params.model` takes unless told otherwise (s)."""
    return AXIAL_DEFAULT_DT if params.model == "axial" else DEFAULT_DT


class AxialSnake(Snake):
    """State and integration of an axial-model chain; starts straight along +x, unstretched,
    at rest, p_1 at the origin. q = [x, y, theta (3S), e (2S)] (snake_sim.axial_model)."""

    def __init__(self, params: RobotParams | None = None, dt: float | None = None,
                 friction: bool = True, q0: np.ndarray | None = None) -> None:
        dt = AXIAL_DEFAULT_DT if dt is None else dt
        if not (isinstance(dt, (int, float)) and 0.0 < dt <= 0.01):
            raise ValueError(f"dt = {dt!r} s: allowed is 0 < dt <= 0.01 s")
        self.params = params if params is not None else RobotParams(model="axial")
        #: The step (s): fixed, or the largest of a controlled run (a `ControlledStep`).
        self.dt = ControlledStep(dt) if isinstance(dt, ControlledStep) else float(dt)
        #: The controller's weights (1 / each absolute tolerance), None for fixed steps.
        self.tolerance = (error_weights(self.params) if isinstance(dt, ControlledStep)
                          else None)
        #: The controller's state (axial_integrator.integrate_controlled): the next step, the
        #: last error, the steps accepted and rejected.
        self.controller = np.array([FIRST_STEP, 1.0, 0.0, 0.0])
        self.friction = friction
        self.segments = self.params.segments
        self._par = am.pack_params(self.params)
        self.q = am.straight_state(self.segments) if q0 is None else np.array(q0, dtype=float)
        if self.q.shape != (am.n_coordinates(self.segments),):
            raise ValueError(f"q0 has shape {self.q.shape}; a chain of {self.segments} "
                             f"segment(s) has {am.n_coordinates(self.segments)} coordinates")
        self.v = np.zeros_like(self.q)
        self.time = 0.0
        self.tableau: Tableau | None = None

    def _steps(self, t0: float, h: float, n_steps: int, mode: int, dp: np.ndarray,
               sample_every: int, out_q: np.ndarray, out_v: np.ndarray) -> None:
        """n_steps steps of h, or (controlled) the same span in the controller's steps, with
        the samples at the same times; the step it would try next carries on to the next
        call."""
        if self.tolerance is not None:
            if self.tableau is not None and self.tableau is not ax_integ.TABLEAU:
                raise ValueError("an error-controlled step takes the axial model's method "
                                 "(ROS34PW3) only: give a fixed step (dt) for another")
            ax_integ.integrate_controlled(self.q, self.v, t0, n_steps * h, self.dt,
                                          sample_every * h, mode, dp, self._par,
                                          self.friction, self.tolerance, out_q, out_v,
                                          self.controller)
            return
        ax_integ.integrate(self.q, self.v, t0, h, n_steps, mode, dp, self._par, self.friction,
                           sample_every, out_q, out_v, self.tableau)

    @property
    def n_links(self) -> int:
        return 3 * self.segments

    def link_positions(self) -> np.ndarray:
        """Centroids of the links (3S x 2, m), tail first."""
        return np.asarray(am.link_positions(self.q, self._par))

    def link_poses(self) -> np.ndarray:
        return np.column_stack([self.link_positions(), self.q[2:2 + self.n_links]])

    def link_velocities(self) -> np.ndarray:
        H = am.link_jacobians(self.q, self._par)
        return np.asarray(np.einsum("ijk,k->ij", H, self.v))

    def joint_angles(self) -> np.ndarray:
        return np.asarray(np.diff(self.q[2:2 + self.n_links]))

    def joint_velocities(self) -> np.ndarray:
        return np.asarray(np.diff(self.v[2:2 + self.n_links]))

    def stretches(self) -> np.ndarray:
        """Axial stretch e of each soft joint (2S, m), tail first."""
        return np.array(self.q[2 + self.n_links:])

    def energy(self) -> float:
        """Kinetic plus joint-spring plus axial-spring energy (J)."""
        return float(am.energy(self.q, self.v, self._par))

    def momenta(self) -> tuple[float, float, float]:
        px, py, L = am.momenta(self.q, self.v, self._par)
        return float(px), float(py), float(L)


class AxialTanhSnake(AxialSnake):
    """The paper's open-loop tanh drive on an axial-model chain (2S phases)."""

    def __init__(self, amplitude: float, phases: Sequence[float] | np.ndarray,
                 params: RobotParams | None = None, dt: float | None = None,
                 friction: bool = True, q0: np.ndarray | None = None) -> None:
        super().__init__(params, dt, friction, q0)
        if not (isinstance(amplitude, (int, float)) and math.isfinite(amplitude)
                and amplitude >= 0.0):
            raise ValueError(f"amplitude = {amplitude!r} N: allowed is a number >= 0 N")
        if len(phases) != 2 * self.segments:
            raise ValueError(f"phases has {len(phases)} values; exactly {2 * self.segments} "
                             "allowed")
        p = self.params
        self._dp = np.array([amplitude, p.epsilon, p.period, *phases], dtype=float)

    def advance(self, duration: float, sample_every: int = 0) -> tuple[np.ndarray, np.ndarray]:
        return self._integrate(duration, ax_integ.TANH, self._dp, sample_every)


class AxialValveSnake(AxialSnake, ValveSnake):
    """The valve drive of docs/model.md on an axial-model chain: 2S valves, S regulators.

    A three-segment chain takes commands as the contract checks them (the ROS simulation
    node's); another length is an offline chain, checked for its own counts.
    """

    def __init__(self, params: RobotParams | None = None, dt: float | None = None,
                 friction: bool = True, max_pressure_pa: float = DEFAULT_MAX_PRESSURE_PA,
                 q0: np.ndarray | None = None) -> None:
        AxialSnake.__init__(self, params, dt, friction, q0)
        self.max_pressure_pa = max_pressure_pa
        self._valves = (VALVE_VENTED,) * (2 * self.segments)
        self._setpoints = np.zeros(self.segments)
        self._w = -np.ones(2 * self.segments)
        self._pressure = np.zeros(self.segments)

    def command(self, valves: Sequence[int], pressures_pa: Sequence[float]) -> None:
        if self.segments == N_SEGMENTS:
            ValveSnake.command(self, valves, pressures_pa)
            return
        if len(valves) != 2 * self.segments or any(s not in (VALVE_VENTED, VALVE_OPEN)
                                                   for s in valves):
            raise ValueError(f"valves = {list(valves)!r}: allowed is {2 * self.segments} "
                             f"states, each {VALVE_VENTED} or {VALVE_OPEN}")
        if len(pressures_pa) != self.segments or any(
                not (0.0 <= p <= self.max_pressure_pa) for p in pressures_pa):
            raise ValueError(f"pressures = {list(pressures_pa)!r} Pa: allowed is "
                             f"{self.segments} setpoints, each 0 to {self.max_pressure_pa:g} Pa")
        self._valves = tuple(int(s) for s in valves)
        self._setpoints = np.array(pressures_pa, dtype=float)

    def vent(self) -> None:
        self.command((VALVE_VENTED,) * (2 * self.segments), (0.0,) * self.segments)

    def advance(self, duration: float, sample_every: int = 0) -> tuple[np.ndarray, np.ndarray]:
        dp = self._drive_params()
        out = self._integrate(duration, ax_integ.VALVES, dp, sample_every)
        self._w, self._pressure = ax_integ.chamber_state(self.time, dp, self.segments)
        return out


def valve_snake(params: RobotParams, dt: float | None = None, friction: bool = True,
                max_pressure_pa: float = DEFAULT_MAX_PRESSURE_PA) -> ValveSnake:
    """The valve-driven snake of the model `params.model` names; dt None: `default_dt`."""
    dt = default_dt(params) if dt is None else dt
    if params.model == "axial":
        return AxialValveSnake(params, dt, friction, max_pressure_pa)
    return ValveSnake(params, dt, friction, max_pressure_pa)


def tanh_snake(amplitude: float, phases: Sequence[float] | np.ndarray, params: RobotParams,
               dt: float | None = None, friction: bool = True) -> TanhSnake | AxialTanhSnake:
    """The tanh-driven snake of the model `params.model` names; dt None: `default_dt`."""
    dt = default_dt(params) if dt is None else dt
    if params.model == "axial":
        return AxialTanhSnake(amplitude, phases, params, dt, friction)
    return TanhSnake(amplitude, phases, params, dt, friction)
