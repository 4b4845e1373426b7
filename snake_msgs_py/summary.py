"""summary.csv, one row per condition of a campaign: the schema its writer and readers share.

The campaign writes it (`snake_control.campaign.results`); `snake-sim fit` reads it. Speeds are
signed along the robot's body axis, positive head first (REP 103's x forward), whatever the
direction. A campaign's two directions are its gait's:

- `forward`: the head's signals lead, the bending wave runs head to tail and pushes the robot
  head first, the way its scales slide easily: a speed > 0.
- `reverse`: the head's and the tail's signals swapped (the paper's robot, which could not turn
  its scales round), the wave runs tail to head and pushes the robot tail first, against its
  scales: a speed < 0.

The direction names are the campaign's, from snake_msgs_py.directions (the one vocabulary); the
simulator models the robot's reverse as `reverse-signals`. Nothing here imports the project
above this layer: everything above imports it.
"""

from __future__ import annotations

from snake_msgs_py.directions import FORWARD, GAIT_DIRECTIONS, REVERSE, SIM_DIRECTION_OF_GAIT

#: The columns, in the order the campaign writes them.
SUMMARY_COLUMNS: tuple[str, ...] = ("direction", "pressure_MPa", "n", "mean_speed_m_s",
                                    "std_speed_m_s", "model_speed_m_s")
#: The columns a reader needs; model_speed_m_s (the offline model's prediction) is optional.
REQUIRED_COLUMNS: tuple[str, ...] = SUMMARY_COLUMNS[:5]
#: An optional column a hand-made summary may add: each condition's trial length in s.
DURATION_COLUMN = "duration_s"
#: The trial length a reader assumes without DURATION_COLUMN: the paper's one-minute trials.
DEFAULT_DURATION_S = 60.0

#: The campaign's directions (the `direction` column's values), in the order it runs them.
DIRECTIONS: tuple[str, ...] = GAIT_DIRECTIONS
#: The simulator's direction for each: the robot's reverse swaps the signals, not the scales.
SIMULATOR_DIRECTION: dict[str, str] = SIM_DIRECTION_OF_GAIT
#: The sign of the speed of a robot that travels the way the direction's wave pushes it:
#: forward head first (+), reverse tail first (-). Plots of the paper's kind show sign * speed.
TRAVEL_SIGN: dict[str, int] = {FORWARD: 1, REVERSE: -1}
#: How each direction travels, in words (for axis labels and prompts).
TRAVEL: dict[str, str] = {FORWARD: "head first", REVERSE: "tail first"}
