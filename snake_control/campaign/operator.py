"""The operator's prompts before and after each trial on the robot (one line of stdin each).

Speeds and distances are signed, positive head first: in a reverse trial (the head's and the
tail's signals swapped) the robot travels tail first, and the prompts say that its distance is
then negative.
"""

from __future__ import annotations

import math
from typing import IO

from snake_control.campaign.results import TrialKey
from snake_msgs_py.directions import REVERSE

#: The largest distance the operator may type, in cm (either sign).
MAX_DISTANCE_CM = 1e4


class OperatorGoneError(Exception):
    """Standard input ended before the operator started a trial."""


def travel_hint(direction: str) -> str:
    """What the prompts add for a trial of `direction`: nothing forward (head first, positive);
    in reverse that the robot travels tail first, and that tail first is negative."""
    if direction == REVERSE:
        return ("reverse: the robot travels tail first, and tail first is negative (speeds are "
                "signed, positive head first)")
    return ""


class Operator:
    """The prompts before and after each trial on the robot."""

    def __init__(self, stdin: IO[str], stdout: IO[str]) -> None:
        self.stdin, self.stdout = stdin, stdout

    def _ask(self, prompt: str) -> str | None:
        self.stdout.write(prompt)
        self.stdout.flush()
        line = self.stdin.readline()
        return None if line == "" else line.strip()

    def ready(self, key: TrialKey, index: int, total: int) -> None:
        """Until the operator presses Enter; OperatorGoneError at the end of the input."""
        hint = travel_hint(key.direction)
        answer = self._ask(f"trial {index}/{total}, {key.describe()}"
                           + (f" ({hint})" if hint else "")
                           + ": level the sand, place the robot straight at the start, then "
                           "press Enter to start ")
        if answer is None:
            raise OperatorGoneError("standard input ended: no operator to start the next trial")

    def distance_m(self, key: TrialKey) -> float | None:
        """The distance travelled, typed in cm (signed: + head first); None if left empty."""
        tail_first = "; tail first, as in reverse, is negative" if key.direction == REVERSE \
            else ""
        while True:
            answer = self._ask(f"{key.describe()} done: distance travelled in cm (+ head first"
                               f"{tail_first}; empty: none): ")
            if not answer:
                return None
            try:
                cm = float(answer)
            except ValueError:
                cm = math.nan
            if math.isfinite(cm) and abs(cm) <= MAX_DISTANCE_CM:
                return cm / 100.0
            self.stdout.write(f"distance = {answer!r} refused: allowed is a number of cm, "
                              f"{-MAX_DISTANCE_CM:.0f} to {MAX_DISTANCE_CM:.0f}, or empty for "
                              "none\n")
