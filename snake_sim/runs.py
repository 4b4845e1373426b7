"""One run of a study, as data: what a sweep, a fit or a sensitivity study hands to an executor.

A `RunSpec` is small and picklable, so it travels to a local process or a Dask worker alike;
`run_speed` is the module-level function they call on it.
"""

from __future__ import annotations

from dataclasses import dataclass

from snake_msgs_py.directions import SIM_DIRECTIONS, check_direction
from snake_msgs_py.waveform import MODES
from snake_sim.params import RobotParams
from snake_sim.simulate import check_mode, run_tanh, run_valves

DRIVES = ("tanh", "valves")
#: The drive level's unit: the tanh drive's amplitude A in N, the valve drive's setpoint in MPa.
LEVEL_UNITS = {"tanh": "N", "valves": "MPa"}
#: The gait mode every drive has; the valve drive also runs the others of MODES.
UNDULATION = MODES[0]


@dataclass(frozen=True)
class RunSpec:
    """A whole run: drive and its level (N or MPa), direction, simulated seconds, parameters,
    step (None: the model's default, snake_sim.axial_snake.default_dt), and the gait's mode
    (the valve drive's; the tanh drive only undulates)."""

    drive: str
    level: float
    direction: str
    duration: float
    params: RobotParams
    dt: float | None = None
    mode: str = UNDULATION

    def __post_init__(self) -> None:
        if self.drive not in DRIVES:
            raise ValueError(f"drive = {self.drive!r}; allowed: {', '.join(DRIVES)}")
        check_direction(self.direction, SIM_DIRECTIONS)
        check_mode(self.mode)
        if self.drive == "tanh" and self.mode != UNDULATION:
            raise ValueError(f"mode = {self.mode!r}: the tanh drive (the paper's eq. 13) "
                             f"only undulates; allowed with it is {UNDULATION!r}")


def run_speed(spec: RunSpec) -> float:
    """The undulation speed (m/s, positive head first) of one run."""
    if spec.drive == "valves":
        result = run_valves(spec.level, spec.duration, spec.direction, spec.params, spec.dt,
                            spec.mode)
    else:
        result = run_tanh(spec.level, spec.duration, spec.direction, spec.params, spec.dt)
    return result.speed_m_s


def warm_up(params: RobotParams | None = None) -> None:
    """Compile (or load from numba's cache) both drives' code in this process: a short run each."""
    p = params or RobotParams()
    for drive, level in (("tanh", 10.0), ("valves", 0.4)):
        run_speed(RunSpec(drive, level, "forward", round(3 * p.period, 2), p))
