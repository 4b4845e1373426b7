"""What the simulation node's watchdog log says, and how finely: shared by the sim-node and
closed-loop tests."""

import math
import re

VENT_LOG = re.compile(r"watchdog vented .* at t = ([0-9.]+) s \(simulated; the older half of "
                       r"the last command came at t = ([0-9.]+) s\)")


LOG_RESOLUTION_S = 2e-4


def max_tick_s(rtf: float, step_s: float = 0.005, clock_rate_hz: float = 1000.0) -> float:
    """The most simulated time one tick of the sim node covers (sim.py's _max_steps): the
    watchdog is checked once a tick, so it vents within this of the timeout."""
    return math.ceil(4 * rtf / clock_rate_hz / step_s) * step_s
