"""Measurements made by the model at parameters the fit is not told, with trial-to-trial noise."""

import numpy as np

from snake_msgs_py.summary import SIMULATOR_DIRECTION
from snake_sim.fit_data import Condition
from snake_sim.params import RobotParams, with_study_values
from snake_sim.runs import RunSpec, run_speed

#: The base the fits start from: Table 1 with the robot's reverse travelling tail first
#: (mu_n 1.0, mu_tf 0.49: docs/studies.md); the fitted variables start at Table 1's k_A 40, k_w x1.
TAIL_FIRST = RobotParams(mu_n=1.0, mu_tf=0.49)
#: The model behind the measurements, undisclosed to the fit.
TRUE = {"k_A": 55.0, "k_w_scale": 1.7}
#: One trial's spread about the model's speed (m/s).
NOISE_M_S = 3e-4
DURATION_S = 8.0


def noisy_conditions(pressures: tuple[float, ...], seed: int = 7,
                     trials: int = 3) -> list[Condition]:
    """Each direction at each pressure: the mean of `trials` trials of the true speed plus
    Gaussian noise, and the trials' spread (the noise's, as a long campaign would estimate it)."""
    true = with_study_values(TAIL_FIRST, TRUE)
    rng = np.random.default_rng(seed)
    out = []
    for measured, simulated in SIMULATOR_DIRECTION.items():
        for p in pressures:
            speeds = run_speed(RunSpec("valves", p, simulated, DURATION_S, true)) + rng.normal(
                0.0, NOISE_M_S, trials)
            out.append(Condition(measured, p, trials, float(speeds.mean()), NOISE_M_S,
                                 DURATION_S))
    return out


def summary_rows(conditions: list[Condition]) -> list[list[object]]:
    """The conditions as rows of a summary.csv with a duration_s column."""
    return [[c.direction, c.pressure_MPa, c.n, repr(c.mean_speed_m_s), repr(c.std_speed_m_s),
             c.duration_s] for c in conditions]
