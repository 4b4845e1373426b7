"""The one vocabulary of directions: the gait's, the campaign's and the simulator's.

The robot has two directions of travel, the gait's `direction` parameter (and a campaign's
`directions`, which set it): `forward`, the wave running from head to tail, so the robot moves
head first (positive speed), and `reverse`, head and tail signals swapped, so the wave runs from
tail to head (the paper's reverse undulation on the robot; it travels tail first, negative).

The simulator has three (`snake-sim --direction`): `forward`; `reverse-signals`, the robot's
`reverse`; and `reverse-friction`, the paper's *simulated* reverse undulation, forward signals
with the scales' two friction coefficients swapped, which has no counterpart on the robot.
"""

from __future__ import annotations

FORWARD = "forward"
REVERSE = "reverse"
REVERSE_SIGNALS = "reverse-signals"
REVERSE_FRICTION = "reverse-friction"

#: The gait's directions, which are also the campaign's measured directions.
GAIT_DIRECTIONS: tuple[str, ...] = (FORWARD, REVERSE)
#: The simulator's directions.
SIM_DIRECTIONS: tuple[str, ...] = (FORWARD, REVERSE_FRICTION, REVERSE_SIGNALS)
#: The simulator's direction that reproduces each of the gait's (a measured condition's model).
SIM_DIRECTION_OF_GAIT: dict[str, str] = {FORWARD: FORWARD, REVERSE: REVERSE_SIGNALS}


def gait_direction_of(sim_direction: str) -> str:
    """The gait direction whose signals a simulator direction runs (`reverse-friction` runs the
    forward signals); ValueError naming the allowed values for anything else."""
    check_direction(sim_direction, SIM_DIRECTIONS)
    return REVERSE if sim_direction == REVERSE_SIGNALS else FORWARD


def check_direction(direction: object, allowed: tuple[str, ...], key: str = "direction") -> str:
    """`direction` if it is one of `allowed`; else ValueError naming the key, value and choices."""
    if not isinstance(direction, str) or direction not in allowed:
        raise ValueError(f"{key} = {direction!r}; allowed: {', '.join(allowed)}")
    return direction
