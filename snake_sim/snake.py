"""A simulated snake that a caller steps: the state, its integration, and what can be read off it.

`Snake` holds q, q_dot and the time and advances them under a drive; `ValveSnake` adds the valve
drive of docs/model.md, which a caller commands with valve states and pressure setpoints, as the ROS
simulation node does in a closed loop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from snake_msgs_py.contract import PA_PER_MPA, check_pressures, check_valves
from snake_sim import integrator as integ
from snake_sim import model
from snake_sim.params import N_ACTUATORS, N_SEGMENTS, RobotParams
from snake_sim.tableaus import Tableau

#: Integrator step (s). docs/simulator-accuracy.md gives its measured accuracy and cost.
DEFAULT_DT = 1e-3
#: Largest setpoint the simulated regulators accept: the ITV2050's 0.9 MPa.
DEFAULT_MAX_PRESSURE_PA = 0.9 * PA_PER_MPA


class Snake:
    """State and integration of the robot; starts straight along +x at rest, p_1 at the origin."""

    def __init__(self, params: RobotParams | None = None, dt: float = DEFAULT_DT,
                 friction: bool = True, q0: np.ndarray | None = None) -> None:
        if not (isinstance(dt, (int, float)) and 0.0 < dt <= 0.01):
            raise ValueError(f"dt = {dt!r} s: allowed is 0 < dt <= 0.01 s")
        self.params = params if params is not None else RobotParams()
        self.dt = float(dt)
        self.friction = friction
        self._par = model.pack_params(self.params)
        self.q = model.straight_state() if q0 is None else np.array(q0, dtype=float)
        self.v = np.zeros(model.NQ)
        #: The accelerations the integrator carries from step to step (the index-1 form's
        #: algebraic variable, snake_sim.integrator.rosenbrock_w_step), valid for the (q, v)
        #: in `_a_of`. They satisfy M(q) a = Q to the method's error only (a few per cent at
        #: 1 ms, more across the friction's fast sign changes): the state's own accelerations
        #: are the model's M^-1 Q.
        self.a = np.zeros(model.NQ)
        self._a_of: np.ndarray | None = None
        self.time = 0.0
        #: The integrator's method (snake_sim.tableaus), None for the model's default.
        self.tableau: Tableau | None = None

    # --- integration -----------------------------------------------------------------------
    def _integrate(self, duration: float, mode: int, dp: np.ndarray,
                   sample_every: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Advance by `duration` in steps of dt (the last one shorter if need be).

        With sample_every > 0, returns (q, v) after every `sample_every` full steps.
        """
        if not math.isfinite(duration) or duration < 0.0:
            raise ValueError(f"duration = {duration!r} s: allowed is a finite number >= 0")
        n_full = math.floor(duration / self.dt + 1e-9)
        rest = duration - n_full * self.dt
        rows = n_full // sample_every if sample_every > 0 else 0
        out_q = np.empty((rows, self.q.shape[0]))
        out_v = np.empty((rows, self.q.shape[0]))
        self._steps(self.time, self.dt, n_full, mode, dp, sample_every, out_q, out_v)
        if rest > 1e-9:
            self._steps(self.time + n_full * self.dt, rest, 1, mode, dp, 0, out_q[:0],
                        out_v[:0])
        self.time += duration
        return out_q, out_v

    def _steps(self, t0: float, h: float, n_steps: int, mode: int, dp: np.ndarray,
               sample_every: int, out_q: np.ndarray, out_v: np.ndarray) -> None:
        """n_steps integrator steps of h from t0 (the model's integrator: snake_sim.integrator)."""
        integ.integrate(self.q, self.v, self.a, self._accelerations_known(), t0, h, n_steps,
                        mode, dp, self._par, self.friction, sample_every, out_q, out_v,
                        self.tableau)
        self._accelerations_noted()

    def _accelerations_known(self) -> bool:
        """Whether `a` belongs to the state: not if q or v were set since the last step (the
        integrator then starts a from M(q)^-1 Q)."""
        return self._a_of is not None and np.array_equal(self._a_of[:model.NQ], self.q) \
            and np.array_equal(self._a_of[model.NQ:], self.v)

    def _accelerations_noted(self) -> None:
        self._a_of = np.concatenate([self.q, self.v])

    # --- what can be read off --------------------------------------------------------------
    def link_positions(self) -> np.ndarray:
        """Centroids of the nine links (9 x 2, m), tail first."""
        return np.asarray(model.link_positions(self.q, self._par))

    def link_poses(self) -> np.ndarray:
        """x, y (m) and theta (rad) of each link (9 x 3), tail first."""
        return np.column_stack([self.link_positions(), self.q[2:]])

    def link_velocities(self) -> np.ndarray:
        coef = model.lever_arms(self.params.a, self.params.b)
        H = model.link_jacobians(self.q, self._par, coef)
        return np.asarray(np.einsum("ijk,k->ij", H, self.v))

    def com(self) -> np.ndarray:
        """Centre of mass: the mean of the nine centroids (m)."""
        return np.asarray(self.link_positions().mean(axis=0))

    def com_velocity(self) -> np.ndarray:
        return np.asarray(self.link_velocities().mean(axis=0))

    def heading(self) -> float:
        """Angle (rad) of the body axis, the unit vector from p_1 to p_9."""
        p = self.link_positions()
        d = p[-1] - p[0]
        return math.atan2(d[1], d[0])

    def joint_angles(self) -> np.ndarray:
        return np.asarray(model.joint_angles(self.q))

    def joint_velocities(self) -> np.ndarray:
        return np.asarray(np.diff(self.v[2:]))

    def energy(self) -> float:
        """Kinetic plus joint-spring energy (J)."""
        coef = model.lever_arms(self.params.a, self.params.b)
        M = model.mass_matrix(self._par, model.link_jacobians(self.q, self._par, coef))
        return float(model.kinetic_energy(self.v, M) + model.spring_energy(self.q, self._par))

    def momenta(self) -> tuple[float, float, float]:
        """Linear momentum x, y (kg m/s) and angular momentum about the origin (kg m^2/s)."""
        coef = model.lever_arms(self.params.a, self.params.b)
        H = model.link_jacobians(self.q, self._par, coef)
        px, py, L = model.momenta(self.q, self.v, self._par, H)
        return float(px), float(py), float(L)


class TanhSnake(Snake):
    """The paper's open-loop drive: F_k = A tanh(epsilon sin(2 pi t / T + psi_k))."""

    def __init__(self, amplitude: float, phases: Sequence[float] | np.ndarray,
                 params: RobotParams | None = None, dt: float = DEFAULT_DT,
                 friction: bool = True, q0: np.ndarray | None = None) -> None:
        super().__init__(params, dt, friction, q0)
        if not (isinstance(amplitude, (int, float)) and math.isfinite(amplitude)
                and amplitude >= 0.0):
            raise ValueError(f"amplitude = {amplitude!r} N: allowed is a number >= 0 N")
        if len(phases) != N_ACTUATORS:
            raise ValueError(f"phases has {len(phases)} values; exactly {N_ACTUATORS} allowed")
        p = self.params
        self._dp = integ.tanh_drive_params(amplitude, p.epsilon, p.period, phases)

    def advance(self, duration: float, sample_every: int = 0) -> tuple[np.ndarray, np.ndarray]:
        return self._integrate(duration, integ.TANH, self._dp, sample_every)


class ValveSnake(Snake):
    """The valve drive of docs/model.md, commanded like the real robot.

    Each chamber's drive w_k follows +1 (valve open) or -1 (vented) with lag tau; each
    segment's regulator pressure follows its setpoint with the regulator lag; the actuator force
    is k_A * P_s * w_k. At start every valve is vented (w = -1) and every pressure zero.
    """

    def __init__(self, params: RobotParams | None = None, dt: float = DEFAULT_DT,
                 friction: bool = True, max_pressure_pa: float = DEFAULT_MAX_PRESSURE_PA,
                 q0: np.ndarray | None = None) -> None:
        super().__init__(params, dt, friction, q0)
        self.max_pressure_pa = max_pressure_pa
        self._valves: tuple[int, ...] = (0,) * N_ACTUATORS
        self._setpoints: np.ndarray = np.zeros(N_SEGMENTS)
        self._w: np.ndarray = -np.ones(N_ACTUATORS)
        self._pressure: np.ndarray = np.zeros(N_SEGMENTS)

    def command(self, valves: Sequence[int], pressures_pa: Sequence[float]) -> None:
        """Hold these valve states and setpoints (Pa) until the next command.

        A malformed command raises snake_msgs_py.contract.CommandError and changes nothing.
        """
        checked_valves = check_valves(valves)
        checked_p = check_pressures(pressures_pa, self.max_pressure_pa)
        self._valves = checked_valves
        self._setpoints = np.array(checked_p)

    def vent(self) -> None:
        """The safe state: every valve vented, every setpoint zero."""
        self.command((0,) * N_ACTUATORS, (0.0,) * N_SEGMENTS)

    def _drive_params(self) -> np.ndarray:
        p = self.params
        targets = [1.0 if s else -1.0 for s in self._valves]
        return np.array([self.time, p.chamber_lag, p.regulator_lag, p.k_A / PA_PER_MPA,
                         *targets, *self._w, *self._setpoints, *self._pressure])

    def advance(self, duration: float, sample_every: int = 0) -> tuple[np.ndarray, np.ndarray]:
        dp = self._drive_params()
        out = self._integrate(duration, integ.VALVES, dp, sample_every)
        self._w, self._pressure = integ.chamber_state(self.time, dp)
        return out

    @property
    def valves(self) -> tuple[int, ...]:
        return self._valves

    @property
    def setpoints_pa(self) -> np.ndarray:
        return np.array(self._setpoints)

    def applied_pressures_pa(self) -> np.ndarray:
        """Regulator outputs (gauge Pa), after their lag."""
        return np.array(self._pressure)

    def chamber_drive(self) -> np.ndarray:
        """w_k of the six chambers, in [-1, 1]."""
        return np.array(self._w)
