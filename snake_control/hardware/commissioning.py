"""The commissioning routine's plan and verdicts: which valve or regulator, for how long, and
whether the monitors read back what was commanded. No ROS (snake_control.nodes.valve_check runs
it through the bridge's topics).

After wiring a robot, each valve is opened alone, in the contract's order, with its segment's
regulator at the test pressure (so the right chamber visibly inflates), then each regulator is
stepped alone to the test pressure with every valve vented, and its monitor must read it back
within max(10 %, 0.02 MPa) (snake_control.hardware.pressure_monitor's band) while the other two
read zero: a swapped or unplugged regulator or monitor wire fails by name.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from snake_control.hardware.pressure_monitor import tolerance_pa
from snake_msgs_py.contract import PA_PER_MPA
from snake_msgs_py.robot import (
    N_SEGMENTS,
    N_VALVES,
    REGULATOR_NAMES,
    VALVE_NAMES,
    VALVE_OPEN,
    VALVE_VENTED,
)


@dataclass(frozen=True)
class Step:
    """One command held for `duration_s`: a valve alone (kind "valve") or a regulator alone."""

    kind: str                 # "valve" or "regulator"
    index: int                # valve index 0..5 or regulator index 0..2
    name: str                 # VALVE_NAMES[index] or REGULATOR_NAMES[index]
    valves: tuple[int, ...]
    pressures_pa: tuple[float, ...]
    duration_s: float

    def describe(self) -> str:
        """What is commanded, in one line."""
        total = N_VALVES if self.kind == "valve" else N_SEGMENTS
        regs = ", ".join(f"{n} at {p / PA_PER_MPA:.3f} MPa"
                         for n, p in zip(REGULATOR_NAMES, self.pressures_pa, strict=True) if p)
        if self.kind == "valve":
            return (f"valve {self.index + 1}/{total} {self.name}: open alone, "
                    f"{regs or 'no regulator on'}, for {self.duration_s:g} s")
        return (f"regulator {self.index + 1}/{total} {self.name}: {regs}, every valve vented, "
                f"for {self.duration_s:g} s")


def segment_of_valve(valve: int) -> int:
    """The regulator (segment index) that feeds valve `valve` (contract order)."""
    return valve // 2


def plan(test_pa: float, valve_time_s: float, regulator_time_s: float) -> list[Step]:
    """Every valve alone (its regulator at `test_pa`), then every regulator alone."""
    steps = []
    for k, name in enumerate(VALVE_NAMES):
        valves = tuple(VALVE_OPEN if j == k else VALVE_VENTED for j in range(N_VALVES))
        pressures = tuple(test_pa if s == segment_of_valve(k) else 0.0 for s in range(N_SEGMENTS))
        steps.append(Step("valve", k, name, valves, pressures, valve_time_s))
    for s, name in enumerate(REGULATOR_NAMES):
        pressures = tuple(test_pa if j == s else 0.0 for j in range(N_SEGMENTS))
        steps.append(Step("regulator", s, name, (VALVE_VENTED,) * N_VALVES, pressures,
                          regulator_time_s))
    return steps


@dataclass(frozen=True)
class Verdict:
    """Whether one regulator passed, and the line that says so."""

    regulator: str
    passed: bool
    line: str


def judge_regulator(index: int, test_pa: float, measured_pa: Sequence[float]) -> Verdict:
    """Regulator `index` commanded to `test_pa`, the others to 0: do the readings agree?"""
    name = REGULATOR_NAMES[index]
    problems = []
    own = measured_pa[index]
    if abs(own - test_pa) > tolerance_pa(test_pa):
        problems.append(f"its monitor reads {own / PA_PER_MPA:.3f} MPa for "
                        f"{test_pa / PA_PER_MPA:.3f} MPa (allowed +-"
                        f"{tolerance_pa(test_pa) / PA_PER_MPA:.3f})")
    for j, other in enumerate(REGULATOR_NAMES):
        if j != index and abs(measured_pa[j]) > tolerance_pa(0.0):
            problems.append(f"{other} reads {measured_pa[j] / PA_PER_MPA:.3f} MPa though "
                            "commanded 0 (swapped wiring?)")
    readings = ", ".join(f"{n} {p / PA_PER_MPA:.3f}"
                         for n, p in zip(REGULATOR_NAMES, measured_pa, strict=True))
    if problems:
        return Verdict(name, False, f"FAIL {name}: " + "; ".join(problems)
                       + f" (readings MPa: {readings})")
    others = ", ".join(f"{measured_pa[j] / PA_PER_MPA:.3f}"
                       for j in range(N_SEGMENTS) if j != index)
    return Verdict(name, True, f"PASS {name}: reads {own / PA_PER_MPA:.3f} MPa for "
                               f"{test_pa / PA_PER_MPA:.3f} MPa, the others {others} MPa")
