"""One run of a study, as data: what a sweep, a fit or a sensitivity study hands to an executor.

A `RunSpec` is small and picklable, so it travels to a local process or a Dask worker alike;
`run_speed` is the module-level function they call on it.
"""

from __future__ import annotations

from dataclasses import dataclass

from snake_msgs_py.directions import SIM_DIRECTIONS, check_direction
from snake_sim.params import RobotParams
from snake_sim.simulate import run_tanh, run_valves
from snake_sim.snake import DEFAULT_DT

DRIVES = ("tanh", "valves")
#: The drive level's unit: the tanh drive's amplitude A in N, the valve drive's setpoint in MPa.
LEVEL_UNITS = {"tanh": "N", "valves": "MPa"}


@dataclass(frozen=True)
class RunSpec:
    """A whole run: drive and its level (N or MPa), direction, simulated seconds, parameters."""

    drive: str
    level: float
    direction: str
    duration: float
    params: RobotParams
    dt: float = DEFAULT_DT

    def __post_init__(self) -> None:
        if self.drive not in DRIVES:
            raise ValueError(f"drive = {self.drive!r}; allowed: {', '.join(DRIVES)}")
        check_direction(self.direction, SIM_DIRECTIONS)


def run_speed(spec: RunSpec) -> float:
    """The undulation speed (m/s, positive head first) of one run."""
    if spec.drive == "valves":
        result = run_valves(spec.level, spec.duration, spec.direction, spec.params, spec.dt)
    else:
        result = run_tanh(spec.level, spec.duration, spec.direction, spec.params, spec.dt)
    return result.speed_m_s


def warm_up(params: RobotParams | None = None) -> None:
    """Compile (or load from numba's cache) both drives' code in this process: a short run each."""
    p = params or RobotParams()
    for drive, level in (("tanh", 10.0), ("valves", 0.4)):
        run_speed(RunSpec(drive, level, "forward", round(3 * p.period, 2), p))
