"""The project's command-line conventions, shared by snake-sim and snake-track: a bad argument
is one line naming the argument and what is allowed, and the exit status is 2."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import NoReturn


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose error is the one line alone (no usage block), exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def positive(name: str, unit: str, allow_zero: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite number > 0 (>= 0 with `allow_zero`), else an error naming
    `name`, the text given and the allowed range in `unit`."""
    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            x = math.nan
        if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
            bound = ">= 0" if allow_zero else "> 0"
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: allowed is a number {bound}"
                                             f" {unit}".rstrip())
        return x
    parse.__name__ = name
    return parse
